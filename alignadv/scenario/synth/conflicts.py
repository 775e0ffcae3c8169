"""Standing obstacles an agent brakes for: red lights, stop signs, lane ends, and yielding at conflicts.

Each is a point on the agent's route; IDM treats the nearest one as a stopped leader. Signals:
stop for red if the stop needs at most `B_RED`, for yellow if at most `B_YELLOW` (else run the
yellow, a decision that sticks). Stop signs: a full stop of each driver's `stop_hold` seconds
(`agents.STOP_SIGN_WAIT_S`), then gap acceptance.
Conflict zones (where junction lanes cross or merge, `tables.py`): an agent waits before its zone
while a conflicting agent is inside it, or while one that has priority (higher route rank; equal rank:
first to arrive; or one that can no longer stop) would arrive before this agent has cleared the zone
plus its critical-gap margin. This is gap acceptance at merges and junctions. Vectorised over the
agent pairs whose routes conflict (a sparse product, `agent_pairs`); it never draws random numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.signals import WALK_MIN_REMAINING_S
from alignadv.scenario.synth.state import TrafficState
from alignadv.scenario.synth.tables import RouteTables
from alignadv.scenario.types import LightState

F = NDArray[np.float64]
I = NDArray[np.int64]  # noqa: E741

B_RED: float = 5.0
"""m/s^2: a driver stops for a red light if that needs at most this (a firm but normal stop)."""
B_YELLOW: float = 2.8
"""m/s^2: ... and for yellow if at most this; otherwise they clear the junction on yellow."""
B_COMMIT: float = 4.0
"""m/s^2: an agent that would need more than this to stop before a conflict zone has committed."""
HORIZON_S: float = 9.0
"""Seconds: agents arriving at a conflict zone later than this are ignored."""


def t_go(dist: F, v: F, a: F) -> F:
    """Seconds to cover dist (m, <= 0 gives 0) from speed v (m/s) accelerating at a (m/s^2, > 0)."""
    d = np.maximum(dist, 0.0)
    return (np.sqrt(v * v + 2.0 * a * d) - v) / a


def signal_obstacles(st: TrafficState, tab: RouteTables, idx: I, states: NDArray[np.int8], green_left: F) -> F:
    """Station (m) of a signal stop line agents idx must stop at, else +inf; updates the sticky flags."""
    r = st.route[idx]
    head = tab.signal[r]
    has = head >= 0
    if len(states) == 0 or not has.any():
        st.stopping[idx] = False
        return np.full(len(idx), np.inf)
    stop_u = tab.stop_u[r]
    front = st.u[idx] + 0.5 * st.pop.length[idx]
    with np.errstate(invalid="ignore"):
        before = has & (front < stop_u + 0.5)
    light = np.where(has, states[np.maximum(head, 0)], int(LightState.GO))
    dist = np.maximum(stop_u - front, 0.05)
    need = st.v[idx] ** 2 / (2.0 * dist)
    walker = tab.pedestrian[r]
    green = light == int(LightState.GO)
    crossing_s = (tab.u1[r] - 2.0 * np.nan_to_num(tab.stop_u[r])) / np.maximum(st.v0[idx], 0.5)
    need_green = np.maximum(WALK_MIN_REMAINING_S, 0.9 * crossing_s)
    ped_wait = walker & ~(green & (green_left[np.maximum(head, 0)] >= need_green))
    yellow = light == int(LightState.CAUTION)
    st.go_through[idx] = np.where(
        green | ~before, False, st.go_through[idx] | (yellow & (need > B_YELLOW) & ~st.stopping[idx])
    )
    veh_stop = ~green & ~st.go_through[idx] & (st.stopping[idx] | (need <= np.where(yellow, B_YELLOW, B_RED)))
    stop = before & np.where(walker, ped_wait & (front < stop_u), veh_stop)
    st.stopping[idx] = stop
    return np.where(stop, stop_u, np.inf)


def stop_sign_obstacles(st: TrafficState, tab: RouteTables, idx: I, dt: float) -> F:
    """Station (m) of a stop-sign line agents idx must still stop at, else +inf."""
    r = st.route[idx]
    front = st.u[idx] + 0.5 * st.pop.length[idx]
    with np.errstate(invalid="ignore"):
        pending = tab.stop_sign[r] & ~st.released[idx] & (front < tab.stop_u[r] + 0.5)
        at_line = pending & (st.v[idx] < 0.3) & (tab.stop_u[r] - front < 3.0)
    st.stop_wait[idx] = np.where(at_line, st.stop_wait[idx] + dt, 0.0)
    st.released[idx] |= st.stop_wait[idx] >= st.pop.stop_hold[idx]
    return np.where(pending & ~st.released[idx], tab.stop_u[r], np.inf)


def agent_pairs(route_pairs: I, route: I, num_routes: int) -> tuple[I, I]:
    """All (i, j) positions of agents with route[i] = p and route[j] = q for some row (p, q) of
    route_pairs (int[C, 2]); route: int[A]. A sparse cartesian product, no [A, A] matrix."""
    order = np.argsort(route, kind="stable")
    count = np.bincount(route, minlength=num_routes)
    start = np.concatenate([[0], np.cumsum(count)])
    p, q = route_pairs[:, 0], route_pairs[:, 1]
    sizes = count[p] * count[q]
    keep = sizes > 0
    p, q, sizes = p[keep], q[keep], sizes[keep]
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    which = np.repeat(np.arange(len(p)), sizes)
    k = np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    nq = count[q][which]
    return order[start[p][which] + k // nq], order[start[q][which] + k % nq]


def _pairs(tab: RouteTables, st: TrafficState, idx: I) -> dict[str, NDArray[Any]] | None:
    """Quantities of the ordered agent pairs (i, j) whose routes have a conflict zone, arrays [P].

    i is the agent deciding, j the other; positions "i"/"j" index into idx. None if no pair.
    """
    r = st.route[idx]
    ii, jj = agent_pairs(tab.conflicts, r, len(tab.u0))
    if len(ii) == 0:
        return None
    half = 0.5 * st.pop.length[idx]
    front, rear = st.u[idx] + half, st.u[idx] - half
    v = st.v[idx]
    a_eff = np.maximum(st.pop.a[idx] * (1.0 - np.clip(v / np.maximum(st.v0[idx], 0.1), 0.0, 1.0) ** 4), 0.05)
    zin_i = tab.zone_in[r[ii], r[jj]]
    return {
        "i": ii, "j": jj, "zin_i": zin_i,
        "d_in_i": zin_i - front[ii], "d_out_i": tab.zone_out[r[ii], r[jj]] - rear[ii],
        "d_in_j": tab.zone_in[r[jj], r[ii]] - front[jj], "d_out_j": tab.zone_out[r[jj], r[ii]] - rear[jj],
        "v_i": v[ii], "v_j": v[jj], "a_i": a_eff[ii], "a_j": a_eff[jj],
        "rank_i": tab.rank[r[ii]], "rank_j": tab.rank[r[jj]],
        "walk_i": tab.pedestrian[r[ii]], "walk_j": tab.pedestrian[r[jj]],
    }  # fmt: skip


def yield_obstacles(st: TrafficState, tab: RouteTables, idx: I, blocked: NDArray[np.bool_]) -> F:
    """Station (m) of the conflict-zone entry each agent idx must wait before, else +inf.

    blocked: bool[A], agents held by a red light or an unserved stop sign (they arrive at no zone).
    """
    out = np.full(len(idx), np.inf)
    p = _pairs(tab, st, idx) if len(idx) > 1 else None
    if p is None:
        st.yielding[idx] = False
        return out
    i, j = p["i"], p["j"]
    before_i, before_j = p["d_in_i"] > 0.0, p["d_in_j"] > 0.0
    inside_j = ~before_j & (p["d_out_j"] > 0.0)
    # a pedestrian can always stop (0.2 m at walking speed): only vehicles ever commit
    commit_i = before_i & (p["d_in_i"] < p["v_i"] ** 2 / (2.0 * B_COMMIT)) & ~p["walk_i"]
    commit_j = before_j & (p["d_in_j"] < p["v_j"] ** 2 / (2.0 * B_COMMIT)) & ~p["walk_j"]
    t_in_i, t_out_i = t_go(p["d_in_i"], p["v_i"], p["a_i"]), t_go(p["d_out_i"], p["v_i"], p["a_i"])
    t_in_j, t_out_j = t_go(p["d_in_j"], p["v_j"], p["a_j"]), t_go(p["d_out_j"], p["v_j"], p["a_j"])
    gap = st.gap_s[idx][i]
    live_j = before_j & ~(blocked | st.yielding[idx])[j] & (t_in_j < HORIZON_S)
    overlap = (t_in_j < t_out_i + gap) & (t_in_i < t_out_j + gap)
    ri, rj = p["rank_i"], p["rank_j"]
    j_first = (rj > ri) | ((rj == ri) & ((t_in_j < t_in_i) | ((t_in_j == t_in_i) & (j < i))))
    waits = before_i & (inside_j | (live_j & overlap & ~commit_i & (commit_j | j_first)))
    np.minimum.at(out, i[waits], p["zin_i"][waits])
    st.yielding[idx] = np.isfinite(out)
    return out
