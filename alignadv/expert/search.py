"""The search expert: a library of motion plans, all rolled out in the batched simulator (beyond the paper).

A single rule-based driver under-reports solvability (it may brake where swerving or speeding up
would succeed), so the ensemble verdict asks a second expert that searches instead of following
rules: sampling-based planning over a small library of P = |accels| × |offsets| plans. Plan
(a, d) holds the longitudinal acceleration a (m/s²) for `search_hold` s and then tracks the log's
pace along the route (v_pace, as the rule expert), while following the reference path shifted
laterally by d metres (pure pursuit to the shifted look-ahead point). Every (row, plan) pair is a
row of one simulator batch (`ScenarioBatch.take`), so all plans of all rows step together; the
row's verdict is the best plan's (solvable first, then no collision, then the highest RC). The
experts see the same privileged logs; this one uses them only through the simulator's outcome.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.expert.config import ExpertConfig, verdict_sim
from alignadv.expert.context import ExpertContext, route_points
from alignadv.sim import decoupled
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import reset
from alignadv.sim.decoupled import take_state
from alignadv.sim.dynamics import steering_for_curvature, throttle_for_acceleration
from alignadv.sim.state import SimState

F32 = np.float32


def plan_library(config: ExpertConfig) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """(acceleration m/s² [P], lateral offset m [P]) of every plan, offsets varying fastest."""
    a, d = np.meshgrid(np.asarray(config.search_accels, F32), np.asarray(config.search_offsets, F32), indexing="ij")
    return a.reshape(-1), d.reshape(-1)


class PlanFollower:
    """Policy executing plan `plan[e]` in environment e: `follower(state) -> action float32[E, 2]`."""

    def __init__(
        self, batch: ScenarioBatch, context: ExpertContext, plan: NDArray[np.intp], config: ExpertConfig, sim: SimConfig
    ) -> None:
        self.batch, self.context, self.config, self.sim = batch, context, config, sim
        accel, offset = plan_library(config)
        self.accel, self.offset = accel[plan], offset[plan]

    def __call__(self, state: SimState) -> NDArray[np.float32]:
        c, lim, rows = self.config, self.sim.vehicle, state.row
        lead = round(c.pace_lead / self.sim.dt)
        future = np.minimum(state.t + lead, self.batch.last_frame[rows])
        v_pace = np.maximum(self.context.log_long[rows, future] - state.route_long, 0.0) / F32(c.pace_lead)
        track = np.clip(c.long_kp * (np.minimum(v_pace, c.v_max) - state.speed), -c.max_brake, lim.max_acceleration)
        holding = state.steps * self.sim.dt < c.search_hold
        accel = np.where(holding, self.accel, track).astype(F32)
        look = np.maximum(F32(c.min_lookahead), state.speed * F32(c.lookahead_time))
        pts, heading = route_points(self.batch.route, rows, (state.route_long + look)[:, None])
        right = np.stack([np.sin(heading[:, 0]), -np.cos(heading[:, 0])], axis=-1)
        rel = pts[:, 0] + self.offset[:, None] * right - state.ego_xy
        cs, sn = np.cos(state.heading), np.sin(state.heading)
        x, y = rel[:, 0] * cs + rel[:, 1] * sn, rel[:, 1] * cs - rel[:, 0] * sn
        kappa = (2.0 * y / np.maximum(x * x + y * y, 1.0)).astype(F32)
        return np.stack(
            [steering_for_curvature(kappa, lim), throttle_for_acceleration(accel, state.speed, lim)], axis=-1
        ).astype(F32)


def search_runner(batch: ScenarioBatch, context: ExpertContext, config: ExpertConfig, sim: SimConfig) -> SimState:
    """Roll out every plan on every row; the final SimState of each row's best plan (module docstring)."""
    sim = verdict_sim(sim)
    p = len(plan_library(config)[0])
    b = batch.size
    rows = np.repeat(np.arange(b), p)
    plan = np.tile(np.arange(p), b)
    follower = PlanFollower(batch, context, plan, config, sim)
    state = reset(batch, sim, rows=rows)
    final = decoupled.rollout(batch, follower, sim, state=state)  # the follower reads only the ego's state
    solvable = ~final.crash & (final.rc >= F32(config.eta_rc))
    score = solvable * 4.0 + (~final.crash) * 2.0 + final.rc  # lexicographic: solvable, no crash, RC
    best = np.argmax(score.reshape(b, p), axis=1) + np.arange(b) * p
    out = take_state(final, best)
    return out
