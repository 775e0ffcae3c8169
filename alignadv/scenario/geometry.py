"""Oriented-box geometry for data checks: corners and a vectorised separating-axis overlap test.

Used by `quality.py` to find overlapping agent boxes in logs (synthesised logs must have none).
Boxes are (centre, heading, length, width) in metres / radians, in any common frame. Two convex
rectangles are disjoint iff one of their four edge normals separates their projections (SAT).
Pure NumPy over leading batch dimensions; never loops over boxes, never does I/O. The simulator
issue brings its own collision geometry; this module stays small.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def box_corners(
    center: NDArray[Any], heading: NDArray[Any], length: NDArray[Any], width: NDArray[Any]
) -> NDArray[np.float64]:
    """Corners float64[..., 4, 2] (front-left, rear-left, rear-right, front-right) of boxes [...]."""
    c, s = np.cos(heading), np.sin(heading)
    hl, hw = 0.5 * np.asarray(length, dtype=np.float64), 0.5 * np.asarray(width, dtype=np.float64)
    fwd = np.stack([c * hl, s * hl], axis=-1)  # [..., 2]
    side = np.stack([-s * hw, c * hw], axis=-1)
    ctr = np.asarray(center, dtype=np.float64)
    return np.stack([ctr + fwd + side, ctr - fwd + side, ctr - fwd - side, ctr + fwd - side], axis=-2)


def boxes_overlap(
    center_a: NDArray[Any], heading_a: NDArray[Any], size_a: NDArray[Any],
    center_b: NDArray[Any], heading_b: NDArray[Any], size_b: NDArray[Any], margin: float = 0.0,
) -> NDArray[np.bool_]:  # fmt: skip
    """Whether box a overlaps box b, bool[...] over matching leading dimensions.

    center: [..., 2] metres; heading: [...] radians; size: [..., 2] (length, width) metres.
    margin: metres by which the projections must overlap to count (> 0 ignores grazing contact).
    Touching boxes (zero-measure contact) do not overlap for margin >= 0.
    """
    ca = box_corners(center_a, heading_a, size_a[..., 0], size_a[..., 1])  # [..., 4, 2]
    cb = box_corners(center_b, heading_b, size_b[..., 0], size_b[..., 1])
    axes = np.stack(
        [np.cos(heading_a), np.sin(heading_a), -np.sin(heading_a), np.cos(heading_a),
         np.cos(heading_b), np.sin(heading_b), -np.sin(heading_b), np.cos(heading_b)], axis=-1,
    ).reshape(*np.shape(heading_a), 4, 2)  # fmt: skip
    pa = np.einsum("...kd,...ad->...ak", ca, axes)  # [..., 4 axes, 4 corners]
    pb = np.einsum("...kd,...ad->...ak", cb, axes)
    separated = (pa.max(axis=-1) - margin <= pb.min(axis=-1)) | (pb.max(axis=-1) - margin <= pa.min(axis=-1))
    return ~separated.any(axis=-1)
