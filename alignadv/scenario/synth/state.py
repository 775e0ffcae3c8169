"""Mutable per-agent arrays of one running traffic simulation (capacity N agents, never reused).

Agent k keeps its slot for its whole life: it is inactive before it spawns and after it leaves at
its route's end, so a slot is exactly one recorded track. Longitudinal state is the route station
`u` (metres) and speed `v` (m/s); a lane change adds a lateral offset `d` (metres, left positive)
relative to the destination lane that decays to 0 over `lc_dist` metres. Holds data only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.agents import Population

F = NDArray[np.float64]
B = NDArray[np.bool_]
I = NDArray[np.int64]  # noqa: E741


@dataclass
class TrafficState:
    """All arrays have length N (capacity).

    active: bool, in the simulation now; route: int, route index; u: metres; v: m/s;
    v0: desired speed m/s; pop: sizes and behaviour (agents.Population);
    lc_on: lane change in progress; lc_from: origin route; lc_u0: station where it began (m);
    lc_dist: metres over which it completes; lc_d0: initial lateral offset (m); lc_cool: seconds
    until the next change is allowed; stop_wait: seconds stood at a stop sign; released: the stop
    sign was served; stopping: decided to stop for the signal; go_through: decided to run a yellow;
    yielding: yielded at a conflict zone in the last step; gap_s: critical-gap margin (s);
    accel: this step's acceleration (m/s^2); jac: this step's station Jacobian du/ds;
    lc_time: seconds a lane change of this driver takes; cooldown: seconds it waits after one.
    """

    active: B
    route: I
    u: F
    v: F
    v0: F
    pop: Population
    lc_on: B
    lc_from: I
    lc_u0: F
    lc_dist: F
    lc_d0: F
    lc_cool: F
    stop_wait: F
    released: B
    stopping: B
    go_through: B
    yielding: B
    gap_s: F
    accel: F
    jac: F
    lc_time: F
    cooldown: F

    @staticmethod
    def allocate(pop: Population, lc_time: F, cooldown: F, gap_s: F) -> TrafficState:
        n = len(pop.kind)
        zeros, false = np.zeros(n), np.zeros(n, dtype=bool)
        return TrafficState(
            active=false.copy(), route=np.zeros(n, dtype=np.int64), u=zeros.copy(), v=zeros.copy(),
            v0=zeros.copy(), pop=pop, lc_on=false.copy(), lc_from=np.full(n, -1, dtype=np.int64),
            lc_u0=zeros.copy(), lc_dist=np.ones(n), lc_d0=zeros.copy(), lc_cool=zeros.copy(),
            stop_wait=zeros.copy(), released=false.copy(), stopping=false.copy(), go_through=false.copy(),
            yielding=false.copy(), gap_s=gap_s.copy(), accel=zeros.copy(), jac=np.ones(n),
            lc_time=lc_time.copy(), cooldown=cooldown.copy(),
        )  # fmt: skip

    def lateral(self, idx: I) -> tuple[F, F]:
        """Lateral offset d (m) and its derivative along the lane dd/du (dimensionless) for agents idx.

        d(tau) = d0 (1 - q(tau)) with the quintic q = 10 tau^3 - 15 tau^4 + 6 tau^5 (zero lateral
        speed and acceleration at both ends), tau = (u - lc_u0) / lc_dist.
        """
        on = self.lc_on[idx]
        tau = np.clip((self.u[idx] - self.lc_u0[idx]) / self.lc_dist[idx], 0.0, 1.0)
        q = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
        dq = 30.0 * tau**2 * (1.0 - tau) ** 2
        d = np.where(on, self.lc_d0[idx] * (1.0 - q), 0.0)
        slope = np.where(on, -self.lc_d0[idx] * dq / self.lc_dist[idx], 0.0)
        return d, slope
