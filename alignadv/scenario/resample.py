"""Resample logged tracks and traffic-light states onto the 10 Hz grid the whole project runs at.

Every shipped ScenarioNet file is already 10 Hz (time step 0.1 s); this is for sources that are not
(a 2 Hz annotation stream, a 20 Hz recording). The target grid starts at the first source time stamp
and steps by `DT` = 0.1 s up to the last source time stamp. The rule, per target time t:

* t coincides with a source frame (within 1e-6 s): that frame is copied unchanged.
* otherwise, with source frames i, i + 1 around t and alpha = (t - ts[i]) / (ts[i+1] - ts[i]):
  positions and velocities are interpolated linearly; headings are unwrapped along time, interpolated
  linearly and wrapped back to [-pi, pi); the frame is valid only if both frames i and i + 1 are
  valid (values at invalid frames are set to 0); a traffic-light state is frame i's (the previous
  source frame's) value, never an interpolation of codes.

This module is pure NumPy: it must never read files or know about ScenarioNet keys.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import DT, wrap_angle

_SAME_TIME_S = 1e-6
"""Two time stamps closer than this (seconds) are the same frame."""


@dataclass(frozen=True)
class Resampled:
    """Tracks and light states on the 10 Hz grid (T' frames).

    ts:          float64[T'], seconds, ts[0] = source ts[0], step DT.
    position:    float64[N, T', 2], metres.
    heading:     float64[N, T'], radians in [-pi, pi).
    velocity:    float64[N, T', 2], m/s.
    valid:       bool[N, T'].
    light_state: int8[S, T'], LightState codes.
    source_index: int64[T'], the source frame at or before each target time (frame i above).
    """

    ts: NDArray[np.float64]
    position: NDArray[np.float64]
    heading: NDArray[np.float64]
    velocity: NDArray[np.float64]
    valid: NDArray[np.bool_]
    light_state: NDArray[np.int8]
    source_index: NDArray[np.int64]


def target_grid(ts: NDArray[np.floating]) -> NDArray[np.float64]:
    """The 10 Hz time stamps covering the source time stamps `ts` (float[T], seconds, increasing)."""
    ts = np.asarray(ts, dtype=np.float64)
    count = int(np.floor((ts[-1] - ts[0]) / DT + _SAME_TIME_S)) + 1
    return ts[0] + DT * np.arange(count, dtype=np.float64)


def resample_to_10hz(
    ts: NDArray[np.floating],
    position: NDArray[np.floating],
    heading: NDArray[np.floating],
    velocity: NDArray[np.floating],
    valid: NDArray[np.bool_],
    light_state: NDArray[np.integer] | None = None,
) -> Resampled:
    """Resample N tracks over T source frames (and S light-state rows) to 10 Hz; see the module rule.

    ts: float[T] seconds, strictly increasing; position float[N, T, 2] m; heading float[N, T] rad;
    velocity float[N, T, 2] m/s; valid bool[N, T]; light_state int[S, T] or None.
    """
    ts = np.asarray(ts, dtype=np.float64)
    if ts.ndim != 1 or len(ts) < 1 or np.any(np.diff(ts) <= 0):
        raise ValueError("ts must be a non-empty, strictly increasing 1-D array")
    grid = target_grid(ts)
    left = np.clip(np.searchsorted(ts, grid + _SAME_TIME_S, side="right") - 1, 0, len(ts) - 1)
    right = np.minimum(left + 1, len(ts) - 1)
    exact = np.abs(ts[left] - grid) <= _SAME_TIME_S
    span = np.where(right > left, ts[right] - ts[left], 1.0)
    alpha = np.where(exact, 0.0, (grid - ts[left]) / span)

    valid = np.asarray(valid, dtype=bool)
    new_valid = valid[:, left] & (exact | valid[:, right])

    def lerp(x: NDArray[np.float64]) -> NDArray[np.float64]:
        a = alpha.reshape((1, -1) + (1,) * (x.ndim - 2))
        return x[:, left] * (1.0 - a) + x[:, right] * a

    unwrapped = np.unwrap(np.asarray(heading, dtype=np.float64), axis=1)
    out_pos = lerp(np.asarray(position, dtype=np.float64))
    out_vel = lerp(np.asarray(velocity, dtype=np.float64))
    out_head = wrap_angle(lerp(unwrapped))
    out_pos[~new_valid] = 0.0
    out_vel[~new_valid] = 0.0
    out_head[~new_valid] = 0.0
    states = np.zeros((0, len(ts)), dtype=np.int8) if light_state is None else np.asarray(light_state)
    return Resampled(
        ts=grid,
        position=out_pos,
        heading=out_head,
        velocity=out_vel,
        valid=new_valid,
        light_state=states[:, left].astype(np.int8),
        source_index=left.astype(np.int64),
    )
