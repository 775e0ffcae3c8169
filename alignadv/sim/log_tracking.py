"""A tracking controller that drives the bicycle model along the logged SDC trajectory.

It shows the ego model can follow real driving (issue 4's validation) and gives the expert a
baseline "drive the log" policy. Batched over B; it reads only the batch's ego log and the state.

Longitudinal (inverse dynamics of the speed update): the acceleration that puts the ego, after
one step, at the along-track position of the next logged point, blended with a speed-tracking
term, clipped to the vehicle limits and inverted to a throttle/brake action. Lateral (pure
pursuit): the curvature of the circle through the logged point `lookahead` metres ahead
(max(min_lookahead, speed × lookahead_time)), inverted to a steering action through the bicycle
model. Measured tracking error on the 17 real ScenarioNet files is recorded in
`tests/unit/sim/test_replay.py` (bounds asserted there) and in results/sim/. It must never read
the background agents or the reference line (it follows the raw log, valid frames held).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import VehicleLimits
from alignadv.sim.dynamics import steering_for_curvature, throttle_for_acceleration
from alignadv.sim.state import SimState

F32 = np.float32


@dataclass(frozen=True)
class TrackingController:
    """Log-following policy: `controller(batch, state) -> action float32[B, 2]`.

    lookahead_time: s, pure-pursuit lookahead per m/s of speed.
    min_lookahead:  m, shortest lookahead distance.
    window:         frames searched ahead for the lookahead point.
    blend:          weight of the position (inverse-dynamics) term vs the speed term, in [0, 1].
    """

    limits: VehicleLimits = field(default_factory=VehicleLimits)
    lookahead_time: float = 0.6
    min_lookahead: float = 2.5
    window: int = 30
    blend: float = 0.5
    dt: float = 0.1

    def _log(self, batch: ScenarioBatch, rows: NDArray[np.int32], frame: NDArray[np.integer]) -> NDArray[np.float32]:
        """Logged SDC positions (held over invalid frames) at `frame` (clipped to the log), [..., 2]."""
        last = batch.last_frame[rows].reshape(rows.shape + (1,) * (frame.ndim - rows.ndim))
        f = np.minimum(frame, last)
        r = rows.reshape(f.shape[:1] + (1,) * (f.ndim - 1))
        return batch.ego_position[r, batch.ego_fill[r, f]]

    def acceleration(self, batch: ScenarioBatch, state: SimState, cs: NDArray[np.float32]) -> NDArray[np.float32]:
        """m/s² that lands the ego on the next logged point (along track), blended with speed tracking."""
        rows, dt = state.row, F32(self.dt)
        target = self._log(batch, rows, state.t + 1)
        ahead = np.sum((target - state.ego_xy) * cs, axis=-1)
        a_pos = 2.0 * (ahead - state.speed * dt) / (dt * dt)
        nxt = self._log(batch, rows, state.t + 2)
        v_ref = np.hypot(*(nxt - target).T) / dt
        a_speed = (v_ref - state.speed) / dt
        a = self.blend * a_pos + (1.0 - self.blend) * a_speed
        return np.clip(a, -self.limits.max_deceleration, self.limits.max_acceleration).astype(F32)

    def curvature(self, batch: ScenarioBatch, state: SimState, cs: NDArray[np.float32]) -> NDArray[np.float32]:
        """1/m, pure pursuit towards the logged point `lookahead` metres ahead of the ego."""
        frames = state.t[:, None] + 1 + np.arange(self.window)[None, :]
        pts = self._log(batch, state.row, frames)  # [B, W, 2]
        rel = pts - state.ego_xy[:, None, :]
        dist = np.hypot(rel[..., 0], rel[..., 1])
        look = np.maximum(F32(self.min_lookahead), state.speed * F32(self.lookahead_time))
        far = dist >= look[:, None]
        pick = np.where(far.any(axis=1), np.argmax(far, axis=1), self.window - 1)
        i = np.arange(len(pick))
        x = rel[i, pick, 0] * cs[:, 0] + rel[i, pick, 1] * cs[:, 1]
        y = rel[i, pick, 1] * cs[:, 0] - rel[i, pick, 0] * cs[:, 1]
        d2 = x * x + y * y
        return np.where(d2 > 0.25, 2.0 * y / np.maximum(d2, 1e-6), 0.0).astype(F32)

    def __call__(self, batch: ScenarioBatch, state: SimState) -> NDArray[np.float32]:
        cs = np.stack([np.cos(state.heading), np.sin(state.heading)], axis=-1).astype(F32)
        accel = self.acceleration(batch, state, cs)
        kappa = self.curvature(batch, state, cs)
        return np.stack(
            [steering_for_curvature(kappa, self.limits), throttle_for_acceleration(accel, state.speed, self.limits)],
            axis=-1,
        ).astype(F32)


def tracking_errors(batch: ScenarioBatch, final: SimState) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(mean, max) distance in metres between the recorded ego trace and the valid logged SDC positions, per row.

    `final` must come from a rollout with `record_trace=True`; frames after the episode ended are ignored.
    """
    if final.trace is None:
        raise ValueError("rollout with record_trace=True to measure tracking errors")
    rows = final.row
    xy = final.trace[..., :2]
    log = batch.ego_position[rows]
    ok = batch.ego_valid[rows] & np.isfinite(xy[..., 0])
    err = np.where(ok, np.hypot(*(xy - log).transpose(2, 0, 1)), np.nan)
    with np.errstate(invalid="ignore"):
        return np.nanmean(err, axis=1), np.nanmax(err, axis=1)
