"""The simulator's batched geometry queries: ego-vs-agent overlap and TTC, segments, polylines.

The box maths itself (corners, the separating-axis test, all-pairs overlap) is the leaf
`alignadv.geometry`, shared with the data checks, synthesis and the experts; it is re-exported
here for existing callers.

Everything is vectorised NumPy over leading batch dimensions ([B], [B, N]); no Python loop runs
over boxes or segments. Boxes follow `alignadv.geometry` (centre xy, heading, length, width; strict
overlap). Pair tests first discard pairs whose bounding circles (radius = half diagonal) are apart,
then run the exact test on the rest only.

Time to collision (TTC), the definition used everywhere in the project: both boxes keep their
current velocity vector and heading (pure translation); TTC is the first time t ≥ 0 at which they
overlap, computed exactly with a swept separating-axis test (per axis, the projection intervals
move linearly in t, so the overlap times are an interval; the boxes overlap on the intersection of
the four intervals). 0 when they overlap now, inf when they never do within `horizon` seconds.

This module knows nothing about scenarios or MetaDrive; it must never allocate per-element Python
objects or loop over agents.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.geometry import (
    F32,
    box_corners,
    boxes_overlap,
    half_diagonal,
    pairwise_overlaps,
    sat_overlap,
)

__all__ = [  # the box maths is defined once in alignadv.geometry and re-exported for existing callers
    "F32",
    "box_corners",
    "box_segment_distance",
    "boxes_overlap",
    "circle_may_collide",
    "distance_to_segments",
    "ego_overlaps",
    "ego_ttc",
    "half_diagonal",
    "pairwise_overlaps",
    "point_segment_distance",
    "polyline_segments",
    "project_on_polyline",
    "project_on_segments",
    "sat_overlap",
    "segments_as_boxes",
    "swept_sat_ttc",
]

Array = NDArray[np.float32]


def _candidate_cs(
    b: NDArray[np.intp], m: NDArray[np.intp], heading: Array | None, cs: Array | None
) -> tuple[Array, Array]:
    """cos/sin of the candidate boxes: from precomputed `cs` [B, M, 2] or computed from `heading` [B, M]."""
    if cs is not None:
        return cs[b, m, 0], cs[b, m, 1]
    if heading is None:
        raise ValueError("pass heading or cs")
    h = heading[b, m]
    return np.cos(h), np.sin(h)


def ego_overlaps(
    ego_xy: Array,
    ego_cs: Array,
    ego_half: Array,
    xy: Array,
    half: Array,
    mask: NDArray[np.bool_],
    *,
    heading: Array | None = None,
    cs: Array | None = None,
) -> NDArray[np.bool_]:
    """Ego box [B] against boxes [B, M]: bool[B, M], circle-prefiltered, False where not `mask`.

    ego_xy float32[B, 2]; ego_cs (cos, sin) of the ego heading [B, 2]; ego_half (half length, half
    width) [B, 2]; xy [B, M, 2]; half [B, M, 2]; mask bool[B, M]; the boxes' orientation as
    `heading` [B, M] rad or precomputed `cs` [B, M, 2] (cos/sin are only taken for candidates).
    """
    dx = xy[..., 0] - ego_xy[:, None, 0]
    dy = xy[..., 1] - ego_xy[:, None, 1]
    reach = np.hypot(ego_half[:, 0], ego_half[:, 1])[:, None] + np.hypot(half[..., 0], half[..., 1])
    cand = mask & (dx * dx + dy * dy < reach * reach)
    out = np.zeros(mask.shape, dtype=bool)
    b, m = np.nonzero(cand)
    if len(b):
        c2, s2 = _candidate_cs(b, m, heading, cs)
        out[b, m] = sat_overlap(
            dx[b, m],
            dy[b, m],
            ego_cs[b, 0],
            ego_cs[b, 1],
            ego_half[b, 0],
            ego_half[b, 1],
            c2,
            s2,
            half[b, m, 0],
            half[b, m, 1],
        )
    return out


# --------------------------------------------------------------------------------------------
# time to collision


def swept_sat_ttc(
    dx: Array,
    dy: Array,
    wx: Array,
    wy: Array,
    c1: Array,
    s1: Array,
    hl1: Array,
    hw1: Array,
    c2: Array,
    s2: Array,
    hl2: Array,
    hw2: Array,
    horizon: float,
) -> Array:
    """Exact first-overlap time of two translating boxes (module docstring), float32, inf if none.

    (dx, dy): centre2 − centre1 now; (wx, wy): velocity2 − velocity1, m/s.
    """
    ac = np.abs(c1 * c2 + s1 * s2)
    as_ = np.abs(c1 * s2 - s1 * c2)
    axes = (
        (c1, s1, hl1 + hl2 * ac + hw2 * as_),
        (-s1, c1, hw1 + hl2 * as_ + hw2 * ac),
        (c2, s2, hl2 + hl1 * ac + hw1 * as_),
        (-s2, c2, hw2 + hl1 * as_ + hw1 * ac),
    )
    enter = np.full(np.shape(dx), -np.inf, dtype=F32)
    leave = np.full(np.shape(dx), np.inf, dtype=F32)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for ax, ay, reach in axes:
            dist = dx * ax + dy * ay
            rate = wx * ax + wy * ay
            still = np.abs(rate) < 1e-9
            t1 = (-reach - dist) / rate
            t2 = (reach - dist) / rate
            lo = np.where(still, np.where(np.abs(dist) < reach, -np.inf, np.inf), np.minimum(t1, t2))
            hi = np.where(still, np.where(np.abs(dist) < reach, np.inf, -np.inf), np.maximum(t1, t2))
            enter = np.maximum(enter, lo)
            leave = np.minimum(leave, hi)
    hit = (enter < leave) & (leave > 0) & (enter <= horizon)
    return np.where(hit, np.maximum(enter, 0.0), np.inf).astype(F32)


def circle_may_collide(dx: Array, dy: Array, wx: Array, wy: Array, reach: Array, horizon: float) -> NDArray[np.bool_]:
    """Bounding circles (radius sum `reach`) touch within [0, horizon] s under constant relative velocity."""
    c = dx * dx + dy * dy - reach * reach
    b = dx * wx + dy * wy  # half of the linear coefficient
    a = wx * wx + wy * wy
    disc = b * b - a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t_enter = (-b - np.sqrt(np.maximum(disc, 0.0))) / a
    return (c <= 0) | ((b < 0) & (disc >= 0) & (t_enter <= horizon))


def ego_ttc(
    ego_xy: Array,
    ego_cs: Array,
    ego_half: Array,
    ego_vel: Array,
    xy: Array,
    half: Array,
    vel: Array,
    mask: NDArray[np.bool_],
    horizon: float,
    *,
    heading: Array | None = None,
    cs: Array | None = None,
) -> Array:
    """Box TTC (module docstring) of the ego [B] against boxes [B, M]: float32[B, M] s, inf where none.

    ego_vel float32[B, 2] and vel [B, M, 2] are world-frame velocities, m/s; other arguments as
    `ego_overlaps`. Pairs whose bounding circles cannot meet within `horizon` are skipped.
    """
    dx = xy[..., 0] - ego_xy[:, None, 0]
    dy = xy[..., 1] - ego_xy[:, None, 1]
    wx = vel[..., 0] - ego_vel[:, None, 0]
    wy = vel[..., 1] - ego_vel[:, None, 1]
    reach = np.hypot(ego_half[:, 0], ego_half[:, 1])[:, None] + np.hypot(half[..., 0], half[..., 1])
    cand = mask & circle_may_collide(dx, dy, wx, wy, reach, horizon)
    out = np.full(mask.shape, np.inf, dtype=F32)
    b, m = np.nonzero(cand)
    if len(b):
        c2, s2 = _candidate_cs(b, m, heading, cs)
        out[b, m] = swept_sat_ttc(
            dx[b, m],
            dy[b, m],
            wx[b, m],
            wy[b, m],
            ego_cs[b, 0],
            ego_cs[b, 1],
            ego_half[b, 0],
            ego_half[b, 1],
            c2,
            s2,
            half[b, m, 0],
            half[b, m, 1],
            horizon,
        )
    return out


# --------------------------------------------------------------------------------------------
# segments and polylines


def segments_as_boxes(seg: Array, half_width: float) -> tuple[Array, Array, Array]:
    """Segments float32[..., 2, 2] as thin boxes: (centre [..., 2], (cos, sin) [..., 2], half (l, w) [..., 2])."""
    a, b = seg[..., 0, :], seg[..., 1, :]
    d = b - a
    length = np.hypot(d[..., 0], d[..., 1])
    safe = np.where(length > 0, length, 1.0)
    cs = np.where((length > 0)[..., None], d / safe[..., None], np.array([1.0, 0.0], dtype=F32))
    half = np.stack([length * 0.5, np.full_like(length, half_width)], axis=-1)
    return ((a + b) * 0.5).astype(F32), cs.astype(F32), half.astype(F32)


def point_segment_distance(points: Array, seg: Array) -> Array:
    """Distance from points float32[..., 2] to segments float32[..., 2, 2] (broadcast), metres."""
    a, b = seg[..., 0, :], seg[..., 1, :]
    d = b - a
    p = points - a
    den = np.sum(d * d, axis=-1)
    t = np.clip(np.sum(p * d, axis=-1) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    q = p - t[..., None] * d
    return np.hypot(q[..., 0], q[..., 1])


def distance_to_segments(points: Array, seg: Array, mask: NDArray[np.bool_]) -> Array:
    """Minimum distance from each point [B, 2] to its row of segments [B, S, 2, 2]: float32[B], inf if none."""
    dist = point_segment_distance(points[:, None, :], seg)
    return np.min(np.where(mask, dist, np.inf), axis=1, initial=np.inf).astype(F32)


def box_segment_distance(center: Array, heading: Array, size: Array, seg: Array) -> Array:
    """Distance between boxes and segments (broadcast [...]), 0 when they intersect, metres.

    For disjoint convex sets in the plane the minimum is attained at a vertex of one of them, so
    it is the smaller of (segment endpoints to the box edges) and (box corners to the segment).
    """
    corners = box_corners(center, heading, size[..., 0], size[..., 1])  # [..., 4, 2]
    edges = np.stack([corners, np.roll(corners, -1, axis=-2)], axis=-2)  # [..., 4, 2, 2]
    d_corner = point_segment_distance(corners, seg[..., None, :, :]).min(axis=-1)
    d_end = point_segment_distance(seg[..., :, None, :], edges[..., None, :, :, :])  # [..., 2, 4]
    dist = np.minimum(d_corner, d_end.min(axis=(-1, -2)))
    c, s = np.cos(heading), np.sin(heading)
    seg_center, seg_cs, seg_half = segments_as_boxes(seg, 0.0)
    rel = seg_center - center
    touch = sat_overlap(
        rel[..., 0],
        rel[..., 1],
        c,
        s,
        size[..., 0] * 0.5,
        size[..., 1] * 0.5,
        seg_cs[..., 0],
        seg_cs[..., 1],
        seg_half[..., 0],
        seg_half[..., 1] + 1e-6,
    )
    return np.where(touch, 0.0, dist).astype(F32)


def project_on_segments(
    points: Array, seg_start: Array, seg_dir: Array, seg_len: Array, seg_cum: Array, seg_mask: NDArray[np.bool_]
) -> tuple[Array, Array, NDArray[np.intp]]:
    """MetaDrive's `InterpolatingLine.local_coordinates`, batched: (s, d, segment index), each [B].

    The segment is the one nearest to the point (clamped point-to-segment distance, the first on
    ties); s = arclength at its start + the *unclamped* projection on it (so s < 0 before the start
    and s > length past the end: the end segments extend), d = signed offset, positive to the left.
    points float32[B, 2]; seg_start [B, S, 2]; seg_dir unit [B, S, 2]; seg_len, seg_cum [B, S] metres.
    """
    dx = points[:, None, 0] - seg_start[..., 0]
    dy = points[:, None, 1] - seg_start[..., 1]
    along = dx * seg_dir[..., 0] + dy * seg_dir[..., 1]
    lat = dy * seg_dir[..., 0] - dx * seg_dir[..., 1]
    over = along - np.clip(along, 0.0, seg_len)
    dist2 = np.where(seg_mask, lat * lat + over * over, np.inf)
    idx = np.argmin(dist2, axis=1)
    rows = np.arange(len(points))
    return (seg_cum[rows, idx] + along[rows, idx]).astype(F32), lat[rows, idx].astype(F32), idx


def polyline_segments(
    polyline: Array, counts: NDArray[np.integer]
) -> tuple[Array, Array, Array, Array, NDArray[np.bool_]]:
    """Padded polylines [B, R, 2] with `counts` points -> (start, unit dir, length, cum at start, mask), [B, R-1]."""
    start = polyline[:, :-1]
    d = polyline[:, 1:] - start
    length = np.hypot(d[..., 0], d[..., 1])
    mask = (np.arange(polyline.shape[1] - 1)[None, :] < (np.asarray(counts)[:, None] - 1)) & (length > 0)
    safe = np.where(length > 0, length, 1.0)
    unit = np.where(mask[..., None], d / safe[..., None], np.array([1.0, 0.0], dtype=F32))
    length = np.where(mask, length, 0.0)
    cum = np.concatenate([np.zeros_like(length[:, :1]), np.cumsum(length, axis=1)[:, :-1]], axis=1)
    return start.astype(F32), unit.astype(F32), length.astype(F32), cum.astype(F32), mask


def project_on_polyline(
    points: Array, polyline: Array, cumlen: Array | None = None, counts: NDArray[np.integer] | None = None
) -> tuple[Array, Array, Array]:
    """Project points [B, 2] on padded polylines [B, R, 2]: (s arclength m, d signed lateral m, segment heading rad).

    Semantics of `project_on_segments` (nearest segment, unclamped projection). `cumlen` is accepted
    for API symmetry (it is recomputed from the points); `counts` [B] default: all R points.
    """
    polyline = np.asarray(polyline, F32)
    counts = np.full(len(polyline), polyline.shape[1]) if counts is None else np.asarray(counts)
    start, unit, length, cum, mask = polyline_segments(polyline, counts)
    none = ~mask.any(axis=1)
    if none.any():  # a single point or a zero-length line: a unit segment along +x (MetaDrive's static case)
        mask[none, 0], length[none, 0] = True, 0.0
    s, d, idx = project_on_segments(np.asarray(points, F32), start, unit, length, cum, mask)
    heading = np.arctan2(unit[np.arange(len(idx)), idx, 1], unit[np.arange(len(idx)), idx, 0]).astype(F32)
    return s, d, heading
