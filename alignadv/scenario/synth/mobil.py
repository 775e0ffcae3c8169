"""MOBIL lane changes (Kesting, Treiber & Helbing 2007), vectorised over candidate agents.

A vehicle changes lane when the new follower need not brake harder than `B_SAFE` (safety) and its
own acceleration gain plus `politeness` times its followers' gains beats `A_THRESHOLD` (incentive);
on an acceleration lane that runs out the change is mandatory (only safety is checked). The change
itself is a lateral quintic over a distance of `LC_TIME_S` seconds of travel (`state.py`). No Python
loop over agents and no randomness: each driver's manoeuvre time and cooldown are drawn up front.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.agents import CAR, TRUCK
from alignadv.scenario.synth.following import Neighbours, OccupancyIndex
from alignadv.scenario.synth.idm import idm_accel
from alignadv.scenario.synth.state import TrafficState
from alignadv.scenario.synth.tables import RouteTables

F = NDArray[np.float64]
I = NDArray[np.int64]  # noqa: E741

B_SAFE: float = 3.0
"""m/s^2: the largest deceleration a lane change may impose on the new follower (MOBIL b_safe)."""
A_THRESHOLD: float = 0.25
"""m/s^2: acceleration advantage needed to change lane at all (suppresses dithering)."""
KEEP_RIGHT_BIAS: float = 0.15
"""m/s^2: extra advantage needed to move left / granted to move right (keep-right habit)."""
MIN_GAP_M: float = 2.0
"""Metres: bumper gap that must be free ahead and behind in the target lane."""
MIN_SPEED: float = 4.0
"""m/s: discretionary changes only above this (nobody weaves in a queue)."""
LC_TIME_S: tuple[float, float] = (3.5, 5.5)
"""Seconds a lane change takes (range drawn per manoeuvre), observed 3-6 s on highways."""
LC_MIN_DIST_M: float = 30.0
"""Metres: shortest lateral manoeuvre (keeps heading deviation below ~0.2 rad at low speed)."""
COOLDOWN_S: tuple[float, float] = (4.0, 10.0)
"""Seconds after a change before the next one may start."""


def _acc(st: TrafficState, ag: I, gap: F, dv: F) -> F:
    p = st.pop
    return idm_accel(st.v[ag], st.v0[ag], gap, dv, p.a[ag], p.b[ag], p.headway[ag], p.s0[ag])


def _side(
    st: TrafficState, tab: RouteTables, cand: I, side: int, index: OccupancyIndex, own: Neighbours, pos: I
) -> tuple[F, ...]:
    """(score, safe, mandatory) for moving candidates cand to lane `side` (0 left, 1 right)."""
    r = st.route[cand]
    dst = tab.lc_dst[r, side]
    u, v = st.u[cand], st.v[cand]
    with np.errstate(invalid="ignore"):
        room = tab.lc_hi[r, side] - np.maximum(LC_MIN_DIST_M, v * LC_TIME_S[0])
        ok = (dst >= 0) & (u >= tab.lc_lo[r, side]) & ((u <= room) | tab.lc_mandatory[r, side])
    nb = index.search(np.maximum(dst, 0), u, st.pop.length[cand], st.jac[cand])
    a_new = _acc(st, cand, nb.lead_gap, v - nb.lead_v)
    a_now = st.accel[cand]
    f = nb.back_agent
    fs = np.maximum(f, 0)
    a_f_new = np.where(f >= 0, _acc(st, fs, nb.back_gap, st.v[fs] - v), 0.0)
    a_f_old = np.where(f >= 0, st.accel[fs], 0.0)
    o = own.back_agent[pos]
    os_ = np.maximum(o, 0)
    gap_o = own.back_gap[pos] + st.pop.length[cand] + own.lead_gap[pos]
    a_o_new = np.where(o >= 0, _acc(st, os_, gap_o, st.v[os_] - own.lead_v[pos]), 0.0)
    a_o_old = np.where(o >= 0, st.accel[os_], 0.0)
    safe = ok & (a_f_new >= -B_SAFE) & (nb.back_gap > MIN_GAP_M) & (nb.lead_gap > MIN_GAP_M)
    gain = a_new - a_now + st.pop.politeness[cand] * (a_f_new - a_f_old + a_o_new - a_o_old)
    bias = KEEP_RIGHT_BIAS if side == 0 else -KEEP_RIGHT_BIAS
    mandatory = ok & tab.lc_mandatory[r, side]
    score = np.where(mandatory, 100.0 + gain, gain - A_THRESHOLD - bias)
    return score, safe, mandatory


def lane_changes(st: TrafficState, tab: RouteTables, idx: I, index: OccupancyIndex, own: Neighbours) -> None:
    """Decide and start lane changes for active agents idx (own: their own-lane Neighbours)."""
    kind = st.pop.kind[idx]
    base = (kind == CAR) | (kind == TRUCK)
    eligible = base & ~st.lc_on[idx] & (st.lc_cool[idx] <= 0.0)
    eligible &= (st.v[idx] >= MIN_SPEED) | tab.lc_mandatory[st.route[idx]].any(axis=1) & (st.v[idx] >= 2.0)
    pos = np.flatnonzero(eligible)
    if len(pos) == 0:
        return
    cand = idx[pos]
    left = _side(st, tab, cand, 0, index, own, pos)
    right = _side(st, tab, cand, 1, index, own, pos)
    s_left = np.where(left[1], left[0], -np.inf)
    s_right = np.where(right[1], right[0], -np.inf)
    go_left = (s_left > 0.0) & (s_left >= s_right)
    go_right = (s_right > 0.0) & ~go_left
    for side, go in ((0, go_left), (1, go_right)):
        ag = cand[go]
        if len(ag) == 0:
            continue
        src = st.route[ag]
        st.lc_on[ag], st.lc_from[ag], st.route[ag] = True, src, tab.lc_dst[src, side]
        st.lc_d0[ag], st.lc_u0[ag] = tab.lc_d0[src, side], st.u[ag]
        st.lc_dist[ag] = np.maximum(LC_MIN_DIST_M, st.v[ag] * st.lc_time[ag])
        st.lc_cool[ag] = st.lc_dist[ag] / np.maximum(st.v[ag], 1.0) + st.cooldown[ag]
