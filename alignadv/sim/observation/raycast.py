"""Vectorised 2-D ray casting for the lidar, side detector and lane-line detector (float32, NumPy).

A detector casts K beams from the ego centre; beam k points at `heading + start_angle + 2*pi*k/K`
(counter-clockwise, as MetaDrive's `DistanceDetector._get_lidar_range` + `get_laser_end`), and
reads the hit distance divided by the range (1.0 = nothing within range), MetaDrive's
`getHitFraction`. Targets are oriented boxes and discs (agents) or line segments (road lines).

Speed comes from never testing every beam against every target: targets beyond the range are
dropped first, then each remaining target is tested only against the beams inside the angular
interval it subtends (a car 20 m away covers 3-4 of 120 beams). The (target, beam) pairs form one
flat ragged array and the per-beam minimum is a single `np.minimum.at`, so cost grows with the
number of *hits possible*, not with B * K * targets. This module knows nothing of scenarios.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

TWO_PI = np.float32(2.0 * np.pi)
_EPS = np.float32(1e-9)
_BIG = np.float32(1e30)
"""'No hit' distance. Selections are arithmetic (x + miss * _BIG, np.maximum), not np.where, which
costs ~30x a multiply per element in NumPy 2.x for these array sizes."""


def beam_angles(num_beams: int, start_angle: float) -> NDArray[np.float32]:
    """Beam angles relative to the ego heading, float32[K], radians (MetaDrive's `lidar_range`)."""
    return (np.arange(num_beams, dtype=np.float64) * (2.0 * np.pi / num_beams) + start_angle).astype(np.float32)


def _expand_pairs(
    k_lo: NDArray[np.int64], count: NDArray[np.int64], num_beams: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Ragged (target, beam) pairs: target i meets beams k_lo[i] .. k_lo[i] + count[i] - 1 (mod K)."""
    count = np.minimum(np.maximum(count, 0), num_beams)
    ends = np.cumsum(count)
    target = np.repeat(np.arange(len(count)), count)
    offset = np.arange(int(ends[-1]) if len(ends) else 0) - np.repeat(ends - count, count)
    beam = (k_lo[target] + offset) % num_beams
    return target, beam


def _beam_range(lo: NDArray[Any], width: NDArray[Any]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Beams whose angle lies in [lo, lo + width] (beam units, padded by 0.01 beam; exact tests follow)."""
    k_lo = np.ceil(lo - 0.01).astype(np.int64)
    return k_lo, np.floor(lo + width + 0.01).astype(np.int64) - k_lo + 1


def _finish(
    out: NDArray[np.float32], flat_index: NDArray[np.int64], t: NDArray[np.float32], max_dist: float
) -> NDArray[np.float32]:
    """Per-beam minimum of the pair distances, as a fraction of the range."""
    if len(flat_index):
        np.minimum.at(out.reshape(-1), flat_index, t)
    out *= np.float32(1.0 / max_dist)
    return np.minimum(out, np.float32(1.0), out=out)


def _ray_box(ox: NDArray[np.float32], oy: NDArray[np.float32], dx: NDArray[np.float32], dy: NDArray[np.float32],
             hl: NDArray[np.float32], hw: NDArray[np.float32] | np.float32) -> NDArray[np.float32]:  # fmt: skip
    """Slab test in the box frame: ray from (ox, oy) along unit (dx, dy) into [-hl, hl] x [-hw, hw].

    Returns the entry distance (m; 0 from inside) or _BIG on a miss.
    """
    inv_x = np.float32(1.0) / (dx + (np.abs(dx) < _EPS) * _EPS)  # never 0: no warnings to silence
    inv_y = np.float32(1.0) / (dy + (np.abs(dy) < _EPS) * _EPS)
    tx1, tx2 = (-hl - ox) * inv_x, (hl - ox) * inv_x
    ty1, ty2 = (-hw - oy) * inv_y, (hw - oy) * inv_y
    t_near = np.maximum(np.minimum(tx1, tx2), np.minimum(ty1, ty2))
    t_far = np.minimum(np.maximum(tx1, tx2), np.maximum(ty1, ty2))
    t_near = np.maximum(t_near, np.float32(0.0))
    return np.maximum(t_near, (t_far < t_near) * _BIG)


def _ray_disc(ox: NDArray[np.float32], oy: NDArray[np.float32], dx: NDArray[np.float32], dy: NDArray[np.float32],
              r: NDArray[np.float32]) -> NDArray[np.float32]:  # fmt: skip
    """Ray from (ox, oy) (disc-centred frame) along unit (dx, dy) into the disc of radius r: distance or _BIG."""
    proj = -(dx * ox + dy * oy)
    c = ox * ox + oy * oy - r * r
    disc = proj * proj - c
    t = np.maximum(proj - np.sqrt(np.maximum(disc, np.float32(0.0))), np.float32(0.0))  # 0 from inside (c <= 0)
    miss = (c > 0.0) & ((disc < 0.0) | (proj < 0.0))
    return np.maximum(t, miss * _BIG)


def cast_agents(
    origin: NDArray[np.float32],
    heading: NDArray[np.float32],
    num_beams: int,
    max_dist: float,
    center: NDArray[np.float32],
    yaw: NDArray[np.float32],
    half_length: NDArray[np.float32],
    half_width: NDArray[np.float32],
    is_disc: NDArray[np.bool_],
    mask: NDArray[np.bool_],
    start_angle: float = 0.0,
    reach: NDArray[np.float32] | None = None,
) -> NDArray[np.float32]:
    """Cast beams against oriented boxes and discs.

    origin:      float32[B, 2], metres, ray origin (ego centre), world frame.
    heading:     float32[B], radians, ego heading.
    center:      float32[B, N, 2], metres, target centres.
    yaw:         float32[B, N], radians, box headings (ignored for discs).
    half_length: float32[B, N], metres, half extent along the box heading (the radius for discs).
    half_width:  float32[B, N], metres, half extent across it.
    is_disc:     bool[B, N], target is a disc of radius `half_length` (MetaDrive's pedestrians, cones).
    mask:        bool[B, N], target exists this frame.
    reach:       float32[B, N], optional precomputed bounding radius (half diagonal, or the radius).
    Returns float32[B, K], hit distance / max_dist in [0, 1]; 0 when the origin is inside a target.
    """
    bsz, n = mask.shape
    out = np.full((bsz, num_beams), max_dist, dtype=np.float32)
    rel_x = center[..., 0] - origin[:, None, 0]
    rel_y = center[..., 1] - origin[:, None, 1]
    if reach is None:
        reach = np.where(is_disc, half_length, np.hypot(half_length, half_width))
    lim = reach + np.float32(max_dist)
    fi = np.flatnonzero(mask & (rel_x * rel_x + rel_y * rel_y < lim * lim))  # flat [B * N] candidates
    if len(fi) == 0:
        return _finish(out, fi, out[:0, 0], max_dist)
    bi = fi // n
    rx, ry, r, w = rel_x.reshape(-1)[fi], rel_y.reshape(-1)[fi], reach.reshape(-1)[fi], yaw.reshape(-1)[fi]
    ref = heading[bi] + np.float32(start_angle)
    cw, sw = np.cos(w), np.sin(w)  # ego origin in each target's frame: -R(-yaw) rel
    ox, oy = -(cw * rx + sw * ry), sw * rx - cw * ry
    hl, hw, disc = half_length.reshape(-1)[fi], half_width.reshape(-1)[fi], is_disc.reshape(-1)[fi]
    dist = np.sqrt(rx * rx + ry * ry)
    unit = np.float32(num_beams) / TWO_PI
    bearing = np.arctan2(ry, rx) - ref
    # half the subtended angle; pi (all beams) when the ego is within the target's bounding circle
    span = np.arcsin(np.minimum(r / np.maximum(dist, _EPS), np.float32(1.0))) + (dist <= r) * np.float32(np.pi / 2)
    k_lo, count = _beam_range((bearing - span) * unit, 2.0 * span * unit)
    tgt, beam = _expand_pairs(k_lo, count, num_beams)
    phi = (ref - w)[tgt] + beam.astype(np.float32) / unit  # beam direction in the target's frame
    dx, dy = np.cos(phi), np.sin(phi)
    ox, oy, hl, disc = ox[tgt], oy[tgt], hl[tgt], disc[tgt]
    t = _ray_box(ox, oy, dx, dy, hl, hw[tgt])
    d = np.flatnonzero(disc)
    if len(d):
        t[d] = _ray_disc(ox[d], oy[d], dx[d], dy[d], hl[d])
    return _finish(out, bi[tgt] * num_beams + beam, t, max_dist)


@dataclass(frozen=True, eq=False)
class SegmentSet:
    """Static line segments of M batch rows, S slots each, with what every query needs precomputed.

    mid_x, mid_y: float32[M, S] metres, midpoints; half: float32[M, S] half length (m); yaw, cos, sin:
    float32[M, S] direction; mask: bool[M, S] (padding False). Queries read them through flat
    [M * S] views (`flat = row * S + slot`), one cheap 1-D gather per field.
    """

    mid_x: NDArray[np.float32]
    mid_y: NDArray[np.float32]
    half: NDArray[np.float32]
    yaw: NDArray[np.float32]
    cos: NDArray[np.float32]
    sin: NDArray[np.float32]
    mask: NDArray[np.bool_]

    @classmethod
    def build(cls, seg: NDArray[np.float32], mask: NDArray[np.bool_]) -> SegmentSet:
        """From segments float32[M, S, 2, 2] ((start, end) pairs) and their mask bool[M, S]."""
        seg = np.asarray(seg, dtype=np.float32)
        vec = seg[..., 1, :] - seg[..., 0, :]
        mid = seg[..., 0, :] + np.float32(0.5) * vec
        yaw = np.arctan2(vec[..., 1], vec[..., 0]).astype(np.float32)
        return cls(
            mid_x=np.ascontiguousarray(mid[..., 0]), mid_y=np.ascontiguousarray(mid[..., 1]),
            half=np.float32(0.5) * np.hypot(vec[..., 0], vec[..., 1]), yaw=yaw, cos=np.cos(yaw), sin=np.sin(yaw),
            mask=np.ascontiguousarray(mask, dtype=bool),
        )  # fmt: skip

    @property
    def slots(self) -> int:
        """S, the padded number of segments per row."""
        return int(self.mask.shape[1])

    def concat(self, other: SegmentSet) -> SegmentSet:
        """Both sets side by side (same M)."""
        return SegmentSet(
            *(np.concatenate([getattr(self, f), getattr(other, f)], axis=1) for f in self.__dataclass_fields__)
        )


def cast_segments(
    origin: NDArray[np.float32],
    heading: NDArray[np.float32],
    num_beams: int,
    max_dist: float,
    segs: SegmentSet,
    rows: NDArray[np.integer] | None = None,
    start_angle: float = 0.0,
    half_width: float = 0.0,
    candidates: tuple[NDArray[np.int64], NDArray[np.integer]] | None = None,
) -> NDArray[np.float32]:
    """Cast beams against line segments, each a box `2 * half_width` wide (MetaDrive's line pieces).

    origin float32[B, 2] and heading [B] of the B egos; segs: the segment set, ego b uses row
    rows[b] (default b); half_width m, 0 tests the bare segments; candidates: optional (ego index,
    flat segment index row * S + slot) pairs that include every segment within reach
    (`obs_cells.CellIndex.query`), else every segment of the row is tried. Returns float32[B, K],
    hit distance / max_dist in [0, 1].
    """
    bsz = origin.shape[0]
    rows = np.arange(bsz) if rows is None else np.asarray(rows)
    out = np.full((bsz, num_beams), max_dist, dtype=np.float32)
    ego: NDArray[np.integer]
    flat: NDArray[np.integer]
    if candidates is None:
        ego = np.repeat(np.arange(bsz), segs.slots)
        flat = (rows[:, None] * segs.slots + np.arange(segs.slots)[None, :]).reshape(-1)
    else:
        ego, flat = candidates
    mx = segs.mid_x.reshape(-1)[flat] - origin[ego, 0]
    my = segs.mid_y.reshape(-1)[flat] - origin[ego, 1]
    half = segs.half.reshape(-1)[flat]
    lim = half + np.float32(half_width + max_dist)
    keep = np.flatnonzero(segs.mask.reshape(-1)[flat] & (mx * mx + my * my < lim * lim))
    if len(keep) == 0:
        return _finish(out, keep, out[:0, 0], max_dist)
    bi, fi, mx, my, half = ego[keep], flat[keep], mx[keep], my[keep], half[keep]
    cw, sw = segs.cos.reshape(-1)[fi], segs.sin.reshape(-1)[fi]
    ox, oy = -(cw * mx + sw * my), sw * mx - cw * my  # the ego in each segment's frame
    ref = heading[bi] + np.float32(start_angle)
    ax, ay = mx - cw * half, my - sw * half  # segment ends relative to the ego
    bx, by = mx + cw * half, my + sw * half
    unit = np.float32(num_beams) / TWO_PI
    a1 = np.arctan2(ay, ax) - ref
    sweep = (np.arctan2(by, bx) - ref - a1 + np.pi) % TWO_PI - np.pi  # the short arc between the ends
    lo = a1 + np.minimum(sweep, np.float32(0.0))
    width = np.abs(sweep)
    if half_width > 0.0:  # the box sides reach half_width beyond the line: widen, all beams if inside
        r_min = np.sqrt(np.minimum(ax * ax + ay * ay, bx * bx + by * by))
        pad = np.float32(half_width) / np.maximum(r_min, np.float32(half_width))
        inside = (np.abs(oy) <= 2.0 * half_width) & (np.abs(ox) <= half + half_width)
        lo, width = lo - pad, np.maximum(width + 2.0 * pad, inside * TWO_PI)
    k_lo, count = _beam_range(lo * unit, width * unit)
    tgt, beam = _expand_pairs(k_lo, count, num_beams)
    phi = (ref - segs.yaw.reshape(-1)[fi])[tgt] + beam.astype(np.float32) / unit
    dx, dy = np.cos(phi), np.sin(phi)
    if half_width > 0.0:
        t = _ray_box(ox[tgt], oy[tgt], dx, dy, half[tgt], np.float32(half_width))
    else:
        t = _ray_line(ox[tgt], oy[tgt], dx, dy, half[tgt])
    return _finish(out, bi[tgt] * num_beams + beam, t, max_dist)


def _ray_line(ox: NDArray[np.float32], oy: NDArray[np.float32], dx: NDArray[np.float32], dy: NDArray[np.float32],
              half: NDArray[np.float32]) -> NDArray[np.float32]:  # fmt: skip
    """Ray from (ox, oy) along (dx, dy) to the segment [-half, half] x {0} (its own frame): distance or _BIG."""
    flat = np.abs(dy) <= _EPS
    t = -oy / (dy + flat)
    x = ox + t * dx
    ok = ~flat & (t >= 0.0) & (np.abs(x) <= half * np.float32(1.0 + 1e-5) + np.float32(1e-5))
    return (t * ok + (~ok) * _BIG).astype(np.float32, copy=False)
