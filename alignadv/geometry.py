"""Shared planar maths, the leaf every layer builds on: angle wrap, oriented boxes, bicycle relations.

One definition of each formula that the data checks (`scenario.quality`), synthesis
(`scenario.synth`), the simulator (`sim.geometry`, `sim.dynamics`) and the experts use, so they
cannot drift apart:

- `wrap_angle`: radians to [-pi, pi).
- Oriented boxes (centre xy, heading, length, width; metres/radians, the `Agents` convention):
  `box_corners`, `half_diagonal`, the separating-axis test `sat_overlap` / `boxes_overlap` and the
  all-pairs `pairwise_overlaps` (bounding-circle prefilter, then the exact test). Overlap is strict:
  boxes touching with a separation of exactly 0 do not overlap.
- The kinematic bicycle referenced at the box centre (MetaDrive reports the chassis centre):
  slip tan β = (lr / L) tan δ, path curvature κ = cos β tan δ / L (`bicycle_curvature`), and the
  inverse mappings a controller needs: `steering_for_curvature` (κ -> normalised steering) and
  `throttle_for_acceleration` (m/s² -> normalised throttle_brake).

Everything is vectorised NumPy over broadcast leading dimensions and keeps the caller's float
dtype (float32 in the simulator, float64 in checks). The compiled float64 copies inside the numba
expert kernel (`alignadv/expert/rule_kernel.py`: `_wrap`, `_sat`) are held equal to these functions by
tests/unit/test_geometry_copies.py.

This module is a leaf: it imports nothing from `alignadv` (an import-linter contract checks it),
does no I/O, knows nothing about scenarios, simulator state or MetaDrive, and never loops in Python
over boxes or agents.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

F32 = np.float32


# --------------------------------------------------------------------------------------------
# angles


def wrap_angle(angle: NDArray[Any] | float) -> Any:
    """Wrap radians to [-pi, pi) (same dtype as `angle`; a Python float gives a float64 scalar)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


# --------------------------------------------------------------------------------------------
# oriented boxes


def box_corners(center: NDArray[Any], heading: NDArray[Any], length: NDArray[Any], width: NDArray[Any]) -> Any:
    """Corners of oriented boxes, float32[..., 4, 2], metres, counter-clockwise.

    center: float[..., 2]; heading: float[...] rad; length, width: float[...] metres.
    Order: front-left, rear-left, rear-right, front-right.
    """
    c, s = np.cos(heading), np.sin(heading)
    hl, hw = np.asarray(length) * 0.5, np.asarray(width) * 0.5
    fx, fy = c * hl, s * hl  # half-length along heading
    lx, ly = -s * hw, c * hw  # half-width to the left
    signs = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]], dtype=F32)
    dx = signs[:, 0] * fx[..., None] + signs[:, 1] * lx[..., None]
    dy = signs[:, 0] * fy[..., None] + signs[:, 1] * ly[..., None]
    return (np.asarray(center)[..., None, :] + np.stack([dx, dy], axis=-1)).astype(F32)


def half_diagonal(length: NDArray[Any], width: NDArray[Any]) -> Any:
    """Bounding-circle radius of a box, float32, metres."""
    return (0.5 * np.hypot(length, width)).astype(F32)


def sat_overlap(
    dx: NDArray[Any],
    dy: NDArray[Any],
    c1: NDArray[Any],
    s1: NDArray[Any],
    hl1: NDArray[Any],
    hw1: NDArray[Any],
    c2: NDArray[Any],
    s2: NDArray[Any],
    hl2: NDArray[Any],
    hw2: NDArray[Any],
) -> NDArray[np.bool_]:
    """Separating-axis overlap of box 1 and box 2 (broadcasting arrays), strict.

    (dx, dy) = centre2 − centre1, metres; (c, s) = cos/sin of each heading; hl/hw half length/width.
    """
    ac = np.abs(c1 * c2 + s1 * s2)  # |cos(θ2 − θ1)|
    as_ = np.abs(c1 * s2 - s1 * c2)  # |sin(θ2 − θ1)|
    sep = np.abs(dx * c1 + dy * s1) >= hl1 + hl2 * ac + hw2 * as_
    sep |= np.abs(dy * c1 - dx * s1) >= hw1 + hl2 * as_ + hw2 * ac
    sep |= np.abs(dx * c2 + dy * s2) >= hl2 + hl1 * ac + hw1 * as_
    sep |= np.abs(dy * c2 - dx * s2) >= hw2 + hl1 * as_ + hw1 * ac
    return ~sep


def boxes_overlap(
    center1: NDArray[Any],
    heading1: NDArray[Any],
    size1: NDArray[Any],
    center2: NDArray[Any],
    heading2: NDArray[Any],
    size2: NDArray[Any],
) -> NDArray[np.bool_]:
    """Exact overlap of broadcast box pairs (any float dtype); size = (length, width) [..., 2]. No prefilter."""
    d = np.asarray(center2) - np.asarray(center1)
    size1, size2 = np.asarray(size1), np.asarray(size2)
    return sat_overlap(
        d[..., 0],
        d[..., 1],
        np.cos(heading1),
        np.sin(heading1),
        size1[..., 0] * 0.5,
        size1[..., 1] * 0.5,
        np.cos(heading2),
        np.sin(heading2),
        size2[..., 0] * 0.5,
        size2[..., 1] * 0.5,
    )


def pairwise_overlaps(
    xy: NDArray[Any], heading: NDArray[Any], size: NDArray[Any], valid: NDArray[np.bool_] | None = None
) -> NDArray[np.bool_]:
    """All pairs of N boxes (data checks): bool[..., N, N], symmetric, False on the diagonal.

    xy float32[..., N, 2]; heading [..., N]; size (length, width) [..., N, 2]; valid bool[..., N].
    Pairs whose bounding circles are apart are discarded before the exact test.
    """
    xy, heading, size = np.asarray(xy, F32), np.asarray(heading, F32), np.asarray(size, F32)
    n = xy.shape[-2]
    valid = np.ones(xy.shape[:-1], dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    d = xy[..., None, :, :] - xy[..., :, None, :]
    r = half_diagonal(size[..., 0], size[..., 1])
    reach = r[..., :, None] + r[..., None, :]
    cand = valid[..., :, None] & valid[..., None, :] & ~np.eye(n, dtype=bool)
    cand &= (d[..., 0] ** 2 + d[..., 1] ** 2) < reach * reach
    out = np.zeros(cand.shape, dtype=bool)
    idx = np.nonzero(cand)
    if len(idx[0]):
        lead, i, j = idx[:-2], idx[-2], idx[-1]
        out[idx] = boxes_overlap(
            xy[(*lead, i)], heading[(*lead, i)], size[(*lead, i)], xy[(*lead, j)], heading[(*lead, j)], size[(*lead, j)]
        )
    return out


# --------------------------------------------------------------------------------------------
# kinematic bicycle (centre-referenced) and its inverse


def bicycle_curvature(delta: NDArray[Any], wheelbase: float, rear_to_center: float) -> tuple[Any, Any]:
    """(κ 1/m, tan β) of front-wheel angle δ rad: tan β = (lr / L) tan δ, κ = cos β tan δ / L."""
    tan_d = np.tan(delta)
    tan_b = (rear_to_center / wheelbase) * tan_d
    return tan_d / (wheelbase * np.sqrt(1.0 + tan_b * tan_b)), tan_b


def steering_for_curvature(kappa: NDArray[Any], wheelbase: float, rear_to_center: float, max_steering: float) -> Any:
    """Normalised steering in [-1, 1] whose bicycle curvature is `kappa` 1/m (inverse of `bicycle_curvature`).

    lr·κ is clipped to ±0.99 (a tighter turn than the bicycle can drive), the result to [-1, 1]
    (`max_steering` rad is the front-wheel angle at steering 1).
    """
    lr_k = np.clip(rear_to_center * np.asarray(kappa), -0.99, 0.99)
    tan_d = kappa * wheelbase / np.sqrt(1.0 - lr_k * lr_k)
    return np.clip(np.arctan(tan_d) / max_steering, -1.0, 1.0)


def throttle_for_acceleration(accel: NDArray[Any], max_acceleration: float, brake_gain: float) -> Any:
    """Normalised throttle_brake in [-1, 1] that produces `accel` m/s² (clipped to what is reachable).

    Throttle > 0 accelerates at throttle · `max_acceleration`; throttle < 0 brakes at
    −throttle · `brake_gain` m/s². Exactly 0 would coast, so the result is at least 1e-6 for
    accel >= 0 and at most −1e-7 below.
    """
    a = np.asarray(accel)
    up = np.clip(a / max_acceleration, 1e-6, 1.0)
    down = np.clip(a / brake_gain, -1.0, -1e-7)
    return np.where(a >= 0, up, down)
