"""Test oracle: the rule expert vectorised in NumPy over rows (the formulation before rule_kernel.py).

Same formulas as `alignadv.expert.rule_kernel.decide`, written as whole-array operations over [B, N, H],
without any prefilter (every eligible agent is box-tested at every check), so it is slow and exact;
tests compare the compiled kernel against it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.expert.config import ExpertConfig
from alignadv.expert.context import ExpertContext, route_points
from alignadv.expert.rule import _Memory
from alignadv.scenario.types import AgentType, wrap_angle
from alignadv.sim.batch import ScenarioBatch, agents_at
from alignadv.sim.config import SimConfig
from alignadv.sim.dynamics import steering_for_curvature, throttle_for_acceleration
from alignadv.sim.state import SimState
from tests.unit.expert.numpy_forecast import NO_HIT, Threats, arc_forecast, detect_threats

F32 = np.float32


def flow_speed(speeds: NDArray[np.float32], mask: NDArray[np.bool_], q: float) -> NDArray[np.float32]:
    """Per-row q-th percentile (linear interpolation, as np.percentile) of `speeds` [B, N] where `mask`; NaN if none."""
    vals = np.sort(np.where(mask, speeds, np.inf), axis=1)
    count = mask.sum(axis=1)
    pos = (q / 100.0) * np.maximum(count - 1, 0)
    lo = np.floor(pos).astype(np.intp)
    hi = np.minimum(lo + 1, np.maximum(count - 1, 0))
    i = np.arange(len(vals))
    frac = (pos - lo).astype(F32)
    out = vals[i, lo] * (1 - frac) + np.where(frac > 0, vals[i, hi], 0.0) * frac
    return np.where(count > 0, out, np.nan).astype(F32)


def turn_ahead(route_xy: NDArray[np.float32], cos_limit: float) -> NDArray[np.bool_]:
    """bool[B]: consecutive waypoint directions of route_xy [B, M, 2] have a dot product below `cos_limit`."""
    d = np.diff(route_xy, axis=1)
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-6)
    dots = np.sum(d[:, 1:] * d[:, :-1], axis=-1)
    return np.any(dots < cos_limit, axis=1)


class RuleExpert:
    """π_expert bound to one batch: `expert(state) -> action float32[B, 2]` (a simulator Policy).

    Exposes the last step's decision for tests and rendering: `last_target` (m/s), `last_mode`
    (int8[B]: 0 cruise, 1 brake threat, 2 evasive acceleration, 3 red light).
    """

    def __init__(
        self,
        batch: ScenarioBatch,
        context: ExpertContext,
        config: ExpertConfig | None = None,
        sim_config: SimConfig | None = None,
    ) -> None:
        self.batch, self.context = batch, context
        self.config = config or ExpertConfig()
        self.sim = sim_config or SimConfig()
        self.memory: _Memory | None = None
        self.last_target = np.zeros(0, F32)
        self.last_mode = np.zeros(0, np.int8)

    # ---------------------------------------------------------------- reference speed
    def reference_speed(self, state: SimState) -> NDArray[np.float32]:
        """v_ref = max(v_dyn, v_pace) capped by v_max and the intersection limit, m/s [B]."""
        c, batch, rows = self.config, self.batch, state.row
        frame = agents_at(batch, rows, state.t, state.identity_rows)
        speeds = np.hypot(frame.vx, frame.vy)
        near = np.hypot(frame.x - state.ego_xy[:, None, 0], frame.y - state.ego_xy[:, None, 1]) < c.perception_radius
        v_dyn = flow_speed(speeds, near & frame.valid & (frame.type == AgentType.VEHICLE), c.flow_percentile)
        lead = round(c.pace_lead / self.sim.dt)
        future = np.minimum(state.t + lead, batch.last_frame[rows])
        v_pace = np.maximum(self.context.log_long[rows, future] - state.route_long, 0.0) / F32(c.pace_lead)
        v_ref = np.fmax(v_dyn, v_pace)
        s = state.route_long[:, None] + np.arange(0.0, c.curve_lookahead + 1e-3, c.curve_spacing, dtype=F32)[None]
        pts, _ = route_points(batch.route, rows, s)
        v_ref = np.where(turn_ahead(pts, c.curve_cos), np.minimum(v_ref, c.intersection_speed), v_ref)
        return np.minimum(v_ref, F32(c.v_max)).astype(F32)

    def red_light_limit(self, state: SimState, stopping: NDArray[np.bool_] | None = None) -> NDArray[np.float32]:
        """m/s [B]: sqrt(2 a_stop d) to a red stop point on the route ahead (inf when none applies).

        stopping bool[B]: already braking for a red light (then the dilemma-zone test is skipped).
        """
        c, rows = self.config, state.row
        half_len = F32(0.5 * self.sim.vehicle.metadrive_length)
        gap = self.context.light_long[rows] - state.route_long[:, None] - half_len - F32(c.stop_margin)  # [B, S]
        red = self.context.light_red[rows, state.t]
        braking = state.speed[:, None] ** 2 / (2.0 * np.maximum(gap, 1e-3))
        feasible = braking <= c.max_stop_deceleration
        if stopping is not None:
            feasible = feasible | stopping[:, None]
        active = red & (gap > -F32(c.stop_margin)) & (gap < c.light_lookahead) & feasible
        limit = np.sqrt(2.0 * c.stop_deceleration * np.maximum(gap, 0.0))
        return np.where(active, limit, np.inf).min(axis=1).astype(F32)

    # ---------------------------------------------------------------- threats
    def threats(self, state: SimState, kappa: NDArray[np.float32]) -> tuple[Threats, NDArray[np.float32]]:
        """Threats of the keep-speed (profile 0) and full-throttle (profile 1) forecasts; ego half extent [2] m."""
        c, lim = self.config, self.sim.vehicle
        half = np.array([lim.metadrive_length, lim.metadrive_width], F32) * 0.5 + F32(c.box_margin)
        checks = np.arange(1, c.horizon // c.check_stride + 1, dtype=F32) * F32(c.check_stride * self.sim.dt)
        accel = np.array([0.0, lim.max_acceleration], F32)
        future = arc_forecast(state.ego_xy, state.heading, state.speed, kappa, accel, checks, lim)
        pairs = np.nonzero(state.eligible)  # every eligible pair: exact, no prefilter
        return detect_threats(self.batch, state.row, state.t, future, half, pairs, c), half

    def classify(self, state: SimState, threats: Threats, half: NDArray[np.float32]) -> tuple[NDArray, NDArray]:
        """(brake bool[B], evade bool[B]) from the relative position and longitudinal relative velocity."""
        c, rows = self.config, state.row
        hit = threats.first[:, 0] != NO_HIT
        soon = hit & ((threats.first[:, 0] + 1) * c.check_stride * self.sim.dt <= c.emergency_time)
        slot = np.maximum(threats.agent[:, 0], 0)
        frame = agents_at(self.batch, rows, state.t, state.identity_rows)
        i = np.arange(len(rows))
        cs = np.stack([np.cos(state.heading), np.sin(state.heading)], axis=-1)
        rel = frame.xy[i, slot] - state.ego_xy
        x_rel = np.sum(rel * cs, axis=-1)
        ahead = np.minimum(state.t + c.check_stride, self.batch.last_frame[rows])
        moved = self.batch.agent_xy[rows, ahead, slot] - frame.xy[i, slot]  # privileged: its next 0.2 s
        v_agent = moved / F32(c.check_stride * self.sim.dt)
        v_rel = np.sum(v_agent * cs, axis=-1) - state.speed  # > 0: the agent gains on the ego
        rear = frame.valid[i, slot] & (x_rel < -half[0]) & (v_rel > c.rear_closing_speed)
        # the path ahead is clear when full throttle meets nobody, or only the same rear agent
        clear = (threats.first[:, 1] == NO_HIT) | (threats.agent[:, 1] == threats.agent[:, 0])
        return soon & ~rear, soon & rear & clear

    # ---------------------------------------------------------------- control
    def __call__(self, state: SimState) -> NDArray[np.float32]:
        c, lim, dt = self.config, self.sim.vehicle, F32(self.sim.dt)
        b = len(state.row)
        if self.memory is None or len(self.memory.speed_int) != b:
            self.memory = _Memory(np.zeros(b, F32), np.zeros(b, F32), np.zeros(b, F32), np.zeros(b, bool))
        m, fresh = self.memory, state.steps == 0
        m.speed_int[fresh], m.heading_int[fresh], m.last_alpha[fresh], m.stopping[fresh] = 0.0, 0.0, 0.0, False
        tan_d = np.tan(state.steering * F32(lim.max_steering))
        tan_b = F32(lim.rear_to_center / lim.wheelbase) * tan_d
        kappa = (tan_d / (F32(lim.wheelbase) * np.sqrt(1.0 + tan_b * tan_b))).astype(F32)
        threats, half = self.threats(state, kappa)
        brake, evade = self.classify(state, threats, half)
        red = self.red_light_limit(state, m.stopping)
        m.stopping[:] = np.isfinite(red)
        target = np.minimum(self.reference_speed(state), red)
        target = np.where(evade, F32(c.v_max), np.where(brake, 0.0, target)).astype(F32)
        mode = np.where(evade, 2, np.where(brake, 1, np.where(np.isfinite(red), 3, 0))).astype(np.int8)
        self.last_target, self.last_mode = target, mode
        accel = self._longitudinal(state, target, m, dt)
        steer = self._lateral(state, m, dt)
        return np.stack([steer, throttle_for_acceleration(accel, state.speed, lim)], axis=-1).astype(F32)

    def _longitudinal(self, state: SimState, target: NDArray, m: _Memory, dt: np.float32) -> NDArray[np.float32]:
        """PID on the speed error -> acceleration m/s² [B] (full brake hold at a zero target)."""
        c = self.config
        err = target - state.speed
        m.speed_int[:] = np.clip(m.speed_int + err * dt, -c.long_integral_limit, c.long_integral_limit)
        accel = c.long_kp * err + c.long_ki * m.speed_int
        accel = np.where(target <= 0.05, np.minimum(accel, -1.0), accel)
        return np.clip(accel, -c.max_brake, self.sim.vehicle.max_acceleration).astype(F32)

    def _lateral(self, state: SimState, m: _Memory, dt: np.float32) -> NDArray[np.float32]:
        """PID on the heading error α to the look-ahead point -> steering action [B] in [-1, 1]."""
        c, lim = self.config, self.sim.vehicle
        look = np.maximum(F32(c.min_lookahead), state.speed * F32(c.lookahead_time))
        pts, _ = route_points(self.batch.route, state.row, (state.route_long + look)[:, None])
        rel = pts[:, 0] - state.ego_xy
        dist = np.maximum(np.hypot(rel[:, 0], rel[:, 1]), 1.0)
        alpha = wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - state.heading).astype(F32)
        m.heading_int[:] = np.clip(m.heading_int + alpha * dt, -c.lat_integral_limit, c.lat_integral_limit)
        d_alpha = np.where(state.steps == 0, 0.0, (alpha - m.last_alpha) / dt)
        m.last_alpha[:] = alpha
        kappa = c.lat_kp * 2.0 * np.sin(alpha) / dist
        steer = steering_for_curvature(kappa.astype(F32), lim)
        correction = (c.lat_ki * m.heading_int + c.lat_kd * d_alpha) / F32(lim.max_steering)
        return np.clip(steer + correction, -1.0, 1.0).astype(F32)
