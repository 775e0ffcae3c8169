"""Test oracle: forecast-based threat detection of the rule expert, vectorised in NumPy (see numpy_rule.py).

The ego's own future comes from the kinematic bicycle at its current steering (a constant-curvature
arc, closed form in time) under a few longitudinal profiles at once (keep speed, full throttle);
the background agents' future is privileged: their logged (or adversarial) states over the horizon
H. Every given (ego profile, agent, forecast frame) triple gets an exact oriented-box
(separating-axis) test. The earliest
overlap per row and profile names the threatening agent. No Python loop runs over rows, agents or
forecast steps; this module never changes a state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.expert.config import ExpertConfig
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import VehicleLimits
from alignadv.sim.geometry import sat_overlap

F32 = np.float32
NO_HIT = np.iinfo(np.int32).max


def arc_forecast(
    xy: NDArray[np.float32],
    heading: NDArray[np.float32],
    speed: NDArray[np.float32],
    kappa: NDArray[np.float32],
    accel: NDArray[np.float32],
    tau: NDArray[np.float32],
    limits: VehicleLimits,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Bicycle forecast at constant curvature: centre float32[B, P, H, 2] m and heading [B, P, H] rad.

    xy [B, 2], heading/speed/kappa [B]; accel [P] m/s² per profile; tau [H] s after now. The speed
    stays in [0, max(v_max, v)] (it stops when braking, saturates when accelerating).
    """
    v = speed[:, None, None]
    a = accel[None, :, None]
    t = tau[None, None, :]
    v_cap = np.maximum(F32(limits.max_speed), v)
    t_sat = np.where(a > 0, (v_cap - v) / np.maximum(a, 1e-6), np.where(a < 0, v / np.maximum(-a, 1e-6), np.inf))
    t1 = np.minimum(t, t_sat)
    dist = v * t1 + 0.5 * a * t1 * t1 + np.where(a > 0, v_cap * (t - t1), 0.0)
    dpsi = kappa[:, None, None] * dist
    chord = dist * np.sinc(dpsi / (2.0 * np.pi))
    direction = heading[:, None, None] + 0.5 * dpsi
    out = xy[:, None, None, :] + np.stack([chord * np.cos(direction), chord * np.sin(direction)], axis=-1)
    return out.astype(F32), (heading[:, None, None] + dpsi).astype(F32)


@dataclass(frozen=True)
class Threats:
    """Earliest predicted overlap per row and ego profile.

    first: int32[B, P], index of the first forecast check with an overlap (NO_HIT when none).
    agent: int32[B, P], batch agent slot of that overlap (−1 when none).
    """

    first: NDArray[np.int32]
    agent: NDArray[np.int32]


def detect_threats(
    batch: ScenarioBatch,
    rows: NDArray[np.int32],
    t: NDArray[np.int32],
    ego_future: tuple[NDArray[np.float32], NDArray[np.float32]],
    ego_half: NDArray[np.float32],
    pairs: tuple[NDArray[np.intp], NDArray[np.intp]],
    config: ExpertConfig,
) -> Threats:
    """First overlap of each ego profile with any agent; ego_future = arc_forecast output at the check times.

    ego_half float32[2] m (margin included). Agents are taken at frames t + (c + 1) · stride for check c,
    valid there (an agent that is not logged at a frame is not tested there).
    """
    fut_xy, fut_heading = ego_future
    b, p, h = fut_heading.shape
    env, slot = pairs
    first = np.full((b, p), np.iinfo(np.int64).max, dtype=np.int64)
    if len(env):
        steps = (np.arange(h) + 1) * config.check_stride
        frames = np.minimum(t[env, None] + steps[None, :], batch.last_frame[rows[env], None])  # [Q, H]
        r = rows[env, None]
        s = slot[:, None]
        a_xy = batch.agent_xy[r, frames, s]  # [Q, H, 2]
        a_h = batch.agent_heading[r, frames, s]
        ok = batch.agent_valid[r, frames, s] & ((t[env, None] + steps[None, :]) <= batch.last_frame[rows[env], None])
        half = batch.agent_half[rows[env], slot]  # [Q, 2]
        e_xy, e_h = fut_xy[env], fut_heading[env]  # [Q, P, H, 2], [Q, P, H]
        d = a_xy[:, None] - e_xy
        hit = (
            sat_overlap(
                d[..., 0],
                d[..., 1],
                np.cos(e_h),
                np.sin(e_h),
                np.asarray(ego_half[0]),
                np.asarray(ego_half[1]),
                np.cos(a_h)[:, None],
                np.sin(a_h)[:, None],
                half[:, None, None, 0],
                half[:, None, None, 1],
            )
            & ok[:, None]
        )
        any_hit = hit.any(axis=-1)
        k = np.where(any_hit, np.argmax(hit, axis=-1), NO_HIT).astype(np.int64)  # [Q, P]
        n = batch.agent_xy.shape[2]
        key = np.where(any_hit, k * n + slot[:, None], np.iinfo(np.int64).max)
        flat = np.full(b * p, np.iinfo(np.int64).max, dtype=np.int64)
        np.minimum.at(flat, (env[:, None] * p + np.arange(p)[None, :]).reshape(-1), key.reshape(-1))
        first = flat.reshape(b, p)
    hit_any = first != np.iinfo(np.int64).max
    n = batch.agent_xy.shape[2]
    return Threats(
        first=np.where(hit_any, first // max(n, 1), NO_HIT).astype(np.int32),
        agent=np.where(hit_any, first % max(n, 1), -1).astype(np.int32),
    )
