"""The microscopic traffic simulation behind every synthesised log (procedural data, DESIGN.md).

At 10 Hz, vectorised over agents: leader search across shared lanes (`following.py`), IDM car
following towards a desired speed capped by curvature (`idm.py`), standing obstacles for signals,
stop signs, lane ends and gap acceptance at conflict zones (`conflicts.py`), MOBIL lane changes
every `MOBIL_EVERY` steps (`mobil.py`), ballistic integration, arrivals and departures. The SDC is
an agent like any other, driven by the same models along its route, so its log is a plausible human
drive. The run is deterministic given its `Layout` (every random draw happens before), and a batch of
scenarios (`batch.py`: block-diagonal tables) evolves exactly as each would alone. It records
stations; it never writes files or builds Scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth import conflicts, following, mobil
from alignadv.scenario.synth.idm import idm_accel
from alignadv.scenario.synth.spawn import Layout
from alignadv.scenario.synth.state import TrafficState
from alignadv.scenario.synth.tables import B_CURVE, RouteTables
from alignadv.scenario.types import DT

B_MAX: float = 7.5
"""m/s^2: hardest braking the simulated drivers apply (emergency braking on dry asphalt ~8-9 m/s^2;
kept inside the data-quality bound of -8 m/s^2)."""
CAP_GAIN: float = 1.0
"""1/s: extra deceleration per m/s above the curve-speed cap (drivers close a 1 m/s excess in ~1 s)."""
SPAWN_CLEARANCE_M: float = 1.0
"""Metres of free space (beyond both half lengths) an arrival needs around its entry point."""
MOBIL_EVERY: int = 5
"""Steps (0.5 s) between lane-change decisions (drivers do not re-decide at 10 Hz)."""

F = NDArray[np.float64]
I = NDArray[np.int64]  # noqa: E741


@dataclass(frozen=True)
class SimLog:
    """Recorded frames of one run, as route stations (N slots, T frames, canonical frame).

    active: bool[N, T]; route: int64[N, T] (-1 where inactive); u: float64[N, T] metres; v: float64[N, T] m/s;
    lc_on: bool[N, T], lc_u0 / lc_dist / lc_d0: float64[N, T] lane-change state (`state.py`);
    lights: int8[S, T] LightState per signal head. `poses` turns it into world coordinates.
    """

    active: NDArray[np.bool_]
    route: I
    u: F
    v: F
    lc_on: NDArray[np.bool_]
    lc_u0: F
    lc_dist: F
    lc_d0: F
    lights: NDArray[np.int8]

    def take(self, slots: slice, heads: slice) -> SimLog:
        """The rows of one scenario of a batch (its slot and signal-head ranges)."""
        return SimLog(
            self.active[slots], self.route[slots], self.u[slots], self.v[slots], self.lc_on[slots],
            self.lc_u0[slots], self.lc_dist[slots], self.lc_d0[slots], self.lights[heads],
        )  # fmt: skip


def poses(log: SimLog, tab: RouteTables, wander: F | None = None) -> tuple[F, F, F]:
    """World position float64[N, T, 2] (m), heading [N, T] (rad), velocity [N, T, 2] (m/s); 0 where inactive.

    The lateral offset is the lane-change quintic (`state.py`) plus, if `wander` (float[N, 3]: amplitude
    m, wavelength m, phase rad) is given, a lane-keeping weave A sin(2 pi u / lambda + phase) - purely
    kinematic, it never feeds back into the simulation.
    """
    n, frames = log.active.shape
    ii, tt = np.nonzero(log.active)
    r, u, v = log.route[ii, tt], log.u[ii, tt], log.v[ii, tt]
    xy, hd, jac, _ = tab.locate(r, u)
    tau = np.clip((u - log.lc_u0[ii, tt]) / log.lc_dist[ii, tt], 0.0, 1.0)
    on, d0 = log.lc_on[ii, tt], log.lc_d0[ii, tt]
    d = np.where(on, d0 * (1.0 - tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)), 0.0)
    slope = np.where(on, -d0 * 30.0 * tau**2 * (1.0 - tau) ** 2 / log.lc_dist[ii, tt], 0.0)  # dd/du
    if wander is not None:
        amp, k = wander[ii, 0], 2.0 * np.pi / wander[ii, 1]
        d = d + amp * np.sin(k * u + wander[ii, 2])
        slope = slope + amp * k * np.cos(k * u + wander[ii, 2])
    normal = np.stack([-np.sin(hd), np.cos(hd)], axis=1)
    tangent = np.stack([np.cos(hd), np.sin(hd)], axis=1)
    pos, heading, vel = np.zeros((n, frames, 2)), np.zeros((n, frames)), np.zeros((n, frames, 2))
    pos[ii, tt] = xy + normal * d[:, None]
    heading[ii, tt] = hd + np.arctan(slope * jac)
    vel[ii, tt] = tangent * v[:, None] + normal * (slope * v * jac)[:, None]  # dd/dt = dd/du du/dt
    return pos, heading, vel


class Simulation:
    """A run over `tab` from `lay`; `run(lights, green_left, warmup_steps)` returns the SimLog.

    lights: int8[S, steps] signal states; green_left: float64[S, steps] seconds of green left.
    """

    def __init__(self, tab: RouteTables, lay: Layout) -> None:
        self.tab, self.lay = tab, lay
        st = TrafficState.allocate(lay.pop, lay.lc_time, lay.cooldown, lay.gap_s)
        m = lay.initial
        st.active[m], st.route[m], st.u[m] = True, lay.route, lay.u
        st.v0[:] = lay.v0
        _, _, _, vcap = tab.locate(lay.route, lay.u)
        st.v[m] = np.minimum(np.minimum(lay.v, lay.v0[m]), vcap * lay.pop.curve[m])
        self.st = st
        self.next_slot = lay.pool_start.copy()
        self.next_arrival = lay.first_arrival.copy()
        self.time = 0.0
        self.step_count = 0

    def _index(self, idx: I) -> following.OccupancyIndex:
        lateral, _ = self.st.lateral(idx)
        return following.OccupancyIndex.build(self.tab, following.occupants(self.st, idx, lateral))

    def _obstacles(self, idx: I, lights: NDArray[np.int8], green_left: F) -> F:
        """Nearest standing obstacle station (m) per active agent: signals, stop signs, lane ends, yields."""
        st, tab = self.st, self.tab
        sig = conflicts.signal_obstacles(st, tab, idx, lights, green_left)
        sign = conflicts.stop_sign_obstacles(st, tab, idx, DT)
        end = tab.end_u[st.route[idx]]
        blocked = np.isfinite(sig) | np.isfinite(sign)
        yld = conflicts.yield_obstacles(st, tab, idx, blocked)
        return np.fmin(np.fmin(sig, sign), np.fmin(np.where(np.isnan(end), np.inf, end), yld))

    def _accelerations(
        self, idx: I, lights: NDArray[np.int8], green_left: F
    ) -> tuple[F, following.OccupancyIndex, following.Neighbours]:
        """Clipped IDM accelerations (m/s^2) of active agents idx, the step's index and their neighbours."""
        st, tab, pop = self.st, self.tab, self.st.pop
        _, _, jac, vcap = tab.locate(st.route[idx], st.u[idx])
        st.jac[idx] = jac
        index = self._index(idx)
        own = index.search(st.route[idx], st.u[idx], pop.length[idx], jac)
        gap, lead_v = own.lead_gap.copy(), own.lead_v.copy()
        lc = np.flatnonzero(st.lc_on[idx])
        if len(lc):  # a lane changer also keeps its distance in the lane it leaves
            a = idx[lc]
            old = index.search(st.lc_from[a], st.u[a], pop.length[a], jac[lc])
            closer = old.lead_gap < gap[lc]
            gap[lc], lead_v[lc] = np.where(closer, old.lead_gap, gap[lc]), np.where(closer, old.lead_v, lead_v[lc])
        noise = self.lay.v0_noise[idx, min(self.step_count, self.lay.v0_noise.shape[1] - 1)]
        cap = vcap * pop.curve[idx]
        v, v0 = st.v[idx], np.minimum(st.v0[idx] * (1.0 + noise), cap)
        args = (pop.a[idx], pop.b[idx], pop.headway[idx], pop.s0[idx])
        acc = idm_accel(v, v0, gap, v - lead_v, *args)
        obstacle = self._obstacles(idx, lights, green_left)
        obs_gap = (obstacle - st.u[idx] - 0.5 * pop.length[idx]) / jac
        acc = np.minimum(acc, idm_accel(v, v0, np.where(np.isfinite(obstacle), obs_gap, np.inf), v, *args))
        # the curve-speed profile falls at B_CURVE; above it, brake back onto it (a speed controller)
        acc = np.minimum(acc, np.where(v > cap, -(B_CURVE * pop.curve[idx] ** 2 + CAP_GAIN * (v - cap)), np.inf))
        return np.clip(acc, -B_MAX, pop.a[idx]), index, own

    def _integrate(self, idx: I, acc: F) -> None:
        st = self.st
        v = st.v[idx]
        v_new = np.maximum(v + acc * DT, 0.0)
        stops = (v_new <= 0.0) & (acc < 0.0)
        dist = np.where(stops, v * v / (2.0 * np.maximum(-acc, 1e-6)), 0.5 * (v + v_new) * DT)
        st.u[idx] += dist * st.jac[idx]
        st.v[idx] = v_new
        st.accel[idx] = acc
        st.lc_cool[idx] -= DT
        done = st.lc_on[idx] & (st.u[idx] - st.lc_u0[idx] >= st.lc_dist[idx])
        st.lc_on[idx[done]] = False
        gone = st.u[idx] + 0.5 * st.pop.length[idx] >= self.tab.u1[st.route[idx]]
        st.active[idx[gone]] = False

    def _spawn(self) -> None:
        """Due arrivals enter when their entry is free, else retry in 0.5 s (all due sources at once)."""
        lay, st, tab = self.lay, self.st, self.tab
        due = np.flatnonzero((self.next_arrival <= self.time + 1e-9) & (self.next_slot < lay.pool_end))
        if len(due) == 0:
            return
        slot = self.next_slot[due]
        r = lay.slot_route[slot]
        u = tab.u0[r] + 0.5 * st.pop.length[slot]
        _, _, jac, vcap = tab.locate(r, u)
        nb = self._index(np.flatnonzero(st.active)).search(r, u, st.pop.length[slot], jac)
        v = np.minimum(np.minimum(st.v0[slot], vcap), np.where(np.isfinite(nb.lead_gap), nb.lead_v + 1.0, np.inf))
        free = (nb.lead_gap >= st.pop.s0[slot] + v * st.pop.headway[slot]) & self._clear_around(r, u, slot)
        # two sources entering one route in the same step: only the first of them goes
        first = np.ones(len(due), dtype=bool)
        _, once = np.unique(r, return_index=True)
        first[:] = False
        first[once] = True
        go = free & first
        ok = slot[go]
        st.active[ok], st.route[ok], st.u[ok], st.v[ok] = True, r[go], u[go], np.maximum(v[go], 0.0)
        self.next_slot[due[go]] += 1
        self.next_arrival[due[go]] = self.time + lay.interarrival[ok]
        self.next_arrival[due[~go]] = self.time + 0.5

    def _clear_around(self, r: I, u: F, slot: I) -> NDArray[np.bool_]:
        """Spawn points (routes r, stations u) with no active agent's box nearby in world coordinates
        (an entry can lie in another route's conflict zone, e.g. a corner of two crosswalks)."""
        st = self.st
        idx = np.flatnonzero(st.active)
        if len(idx) == 0:
            return np.ones(len(r), dtype=bool)
        here, _, _, _ = self.tab.locate(r, u)
        there, _, _, _ = self.tab.locate(st.route[idx], st.u[idx])
        dist = np.linalg.norm(here[:, None] - there[None], axis=2)
        dist[self.tab.group[r][:, None] != self.tab.group[st.route[idx]][None, :]] = np.inf  # other scenarios
        reach = 0.5 * (st.pop.length[slot][:, None] + st.pop.length[idx][None]) + SPAWN_CLEARANCE_M
        return (dist > reach).all(axis=1)

    def step(self, lights: NDArray[np.int8], green_left: F) -> None:
        """Advance every active agent by DT given this step's light states int8[S] and green left [S] (s)."""
        idx = np.flatnonzero(self.st.active)
        if len(idx):
            acc, index, own = self._accelerations(idx, lights, green_left)
            self.st.accel[idx] = acc
            if self.step_count % MOBIL_EVERY == 0 and self.tab.lc_dst.max() >= 0:
                mobil.lane_changes(self.st, self.tab, idx, index, own)
            self._integrate(idx, acc)
        self.time += DT
        self.step_count += 1
        self._spawn()

    def run(self, lights: NDArray[np.int8], green_left: F, warmup_steps: int) -> SimLog:
        """Simulate warmup_steps unrecorded steps, then record one frame per remaining step."""
        total = lights.shape[1]
        frames = total - warmup_steps
        n = len(self.st.u)
        rec = {k: np.zeros((n, frames), dtype=d) for k, d in (("active", bool), ("route", np.int64), ("u", float),
               ("v", float), ("lc_on", bool), ("lc_u0", float), ("lc_dist", float), ("lc_d0", float))}  # fmt: skip
        for k in range(total):
            if k >= warmup_steps:
                for name, arr in rec.items():
                    arr[:, k - warmup_steps] = getattr(self.st, name)
                rec["route"][~self.st.active, k - warmup_steps] = -1
            if k < total - 1:
                self.step(lights[:, k], green_left[:, k])
        return SimLog(**rec, lights=lights[:, warmup_steps:])
