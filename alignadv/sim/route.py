"""Route completion exactly as MetaDrive 0.4.3 ScenarioEnv computes it (η_rc's raw material).

ScenarioEnv's reference trajectory is the SDC's logged xy over all frames, cut at the first jump
> 100 m (`Scenario.route` already is that), wrapped in a `PointLane`. That lane does not use every
logged point: `InterpolatingLine._get_properties` walks the points and starts a new segment at the
first point more than 1 m from the current segment start (or at the last point), skipping
zero-length ones; a path with no segment at all (a static ego) becomes one 0.1 m segment along +x.
`metadrive_reference_line` reproduces that decimation, so our length equals MetaDrive's.

Localisation (`TrajectoryNavigation.update_localization` -> `local_coordinates`): the segment is
the nearest one (clamped distance; first on ties), long = arclength at its start + the unclamped
projection (so the end segments extend: long < 0 before the start, > length past the end), lat =
signed offset, positive to the RIGHT of the direction of travel (MetaDrive's `lateral_direction`
is the right-hand normal). rc_raw = long / length, unclipped, as ScenarioEnv reports it; it is
never inf or NaN: every segment is at least 1e-6 m long by construction (so is the line, as in
MetaDrive, whose values we therefore reproduce even for a ~static ego: scene-0553 gives rc_raw in
the tens), and a path shorter than `min_route_length` = 2 m is a success anyway. The metric value is
rc = clip(rc_raw, 0, 1). The reference heading at `long` (`heading_theta_at`) is the heading of
the first segment whose end arclength exceeds long (the last one past the end).

`Route` stacks B such lines, padded, with precomputed segment arrays; functions here are batched
over rows. The nearest-segment search of `localize` runs in a compiled loop over each row's real
segments (`route_kernel.localize_rows`, bit-for-bit `geometry.project_on_segments`, its oracle in tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.sim import route_kernel

F32 = np.float32
DECIMATION_M = 1.0
"""PointLane starts a new segment at the first point farther than this from the segment start (m)."""
STATIC_SEGMENT_M = 0.1
"""Length of MetaDrive's fake segment (along +x) for a path without any segment (m)."""
CHECKPOINT_SPACING_M = 2.0
"""TrajectoryNavigation.DISCRETE_LEN: navigation checkpoints every 2 m along the line."""
ROW_SPAN_M = float(2**16)
"""Row offset (m) that makes the per-row arclengths one sorted float64 array (routes are < 65 km)."""
MIN_LENGTH_GUARD_M = 1e-6
"""Divisor floor for rc_raw (m); MetaDrive's own shortest segment, so it never changes a value."""


def metadrive_reference_line(route_xy: NDArray[np.floating]) -> NDArray[np.float64]:
    """Vertices float64[K >= 2, 2] of MetaDrive's PointLane built from a logged path float[P, 2].

    Consecutive vertices are the segments of `InterpolatingLine._get_properties` (module docstring).
    """
    pts = [(float(x), float(y)) for x, y in np.asarray(route_xy, dtype=np.float64).reshape(-1, 2)]
    verts: list[tuple[float, float]] = []
    i, n = 0, len(pts)
    while i < n - 1:
        x0, y0 = pts[i]
        j = i + 1
        while j < n - 1 and math.hypot(x0 - pts[j][0], y0 - pts[j][1]) <= DECIMATION_M:
            j += 1
        if math.hypot(x0 - pts[j][0], y0 - pts[j][1]) >= 1e-6:
            if not verts:
                verts.append(pts[i])
            verts.append(pts[j])
        i = j
    if not verts:
        x0, y0 = pts[0] if pts else (0.0, 0.0)
        verts = [(x0, y0), (x0 + STATIC_SEGMENT_M, y0)]
    return np.asarray(verts, dtype=np.float64)


def point_at(
    vertices: NDArray[np.float64], longitudinal: NDArray[np.floating], lateral: float = 0.0
) -> NDArray[np.float64]:
    """MetaDrive `InterpolatingLine.get_point` on one line: float64[M, 2] for `longitudinal` float[M] m.

    The segment is the first whose end arclength + 0.1 m reaches `longitudinal` (else the last);
    the point extrapolates linearly along it.
    """
    seg = np.diff(vertices, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    end = np.cumsum(length)
    s = np.asarray(longitudinal, dtype=np.float64)
    idx = np.minimum(np.searchsorted(end + 0.1, s, side="left"), len(length) - 1)
    unit = seg[idx] / length[idx, None]
    left = np.stack([-unit[:, 1], unit[:, 0]], axis=1)
    return vertices[idx] + (s - (end[idx] - length[idx]))[:, None] * unit + lateral * left


def checkpoints(vertices: NDArray[np.float64]) -> NDArray[np.float64]:
    """TrajectoryNavigation.discretize_reference_trajectory: points every 2 m, then the end, float64[C, 2]."""
    length = float(np.hypot(*np.diff(vertices, axis=0).T).sum())
    num = int(length / CHECKPOINT_SPACING_M)
    s = np.append(np.arange(num) * CHECKPOINT_SPACING_M, length)
    return point_at(vertices, s)


@dataclass(frozen=True, eq=False)
class Route:
    """B reference lines (MetaDrive PointLanes), padded to R vertices / R − 1 segments.

    points:      float32[B, R, 2], metres, the line's vertices; padding repeats the last vertex.
    count:       int32[B], vertices per row (>= 2).
    cumlen:      float32[B, R], arclength at each vertex, metres (padding: the length).
    length:      float32[B], MetaDrive's `reference_trajectory.length`, metres (>= 0.1).
    seg_start:   float32[B, R-1, 2] segment starts; seg_dir unit directions; seg_len [B, R-1] m;
    seg_cum:     float32[B, R-1] arclength at each segment start; seg_heading [B, R-1] rad;
    seg_mask:    bool[B, R-1], real segments.
    checkpoints: float32[B, C, 2] navigation checkpoints (every 2 m, then the end), padded with the end;
    num_checkpoints: int32[B].
    flat_end:    float64[B * (R-1)], row * 2^16 m + arclength at each segment end (padding: the length).
    """

    points: NDArray[np.float32]
    count: NDArray[np.int32]
    cumlen: NDArray[np.float32]
    length: NDArray[np.float32]
    seg_start: NDArray[np.float32]
    seg_dir: NDArray[np.float32]
    seg_len: NDArray[np.float32]
    seg_cum: NDArray[np.float32]
    seg_heading: NDArray[np.float32]
    seg_mask: NDArray[np.bool_]
    checkpoints: NDArray[np.float32]
    num_checkpoints: NDArray[np.int32]
    flat_end: NDArray[np.float64]

    def __post_init__(self) -> None:
        for value in vars(self).values():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @classmethod
    def stack(
        cls,
        lines: list[NDArray[np.float64]],
        marks: list[NDArray[np.float64]],
    ) -> Route:
        """Pad B lines (`metadrive_reference_line` output) and their `checkpoints` into one Route."""
        b = len(lines)
        r = max(len(v) for v in lines)
        c = max(len(m) for m in marks)
        points = np.zeros((b, r, 2), dtype=np.float64)
        cps = np.zeros((b, c, 2), dtype=np.float64)
        for i, (v, m) in enumerate(zip(lines, marks, strict=True)):
            points[i, : len(v)], points[i, len(v) :] = v, v[-1]
            cps[i, : len(m)], cps[i, len(m) :] = m, m[-1]
        count = np.array([len(v) for v in lines], dtype=np.int32)
        seg = np.diff(points, axis=1)
        seg_len = np.hypot(seg[..., 0], seg[..., 1])
        seg_mask = (np.arange(r - 1)[None, :] < (count[:, None] - 1)) & (seg_len > 0)
        unit = np.where(seg_mask[..., None], seg / np.where(seg_len > 0, seg_len, 1.0)[..., None], [1.0, 0.0])
        seg_len = np.where(seg_mask, seg_len, 0.0)
        cumlen = np.concatenate([np.zeros((b, 1)), np.cumsum(seg_len, axis=1)], axis=1)
        seg_end = cumlen[:, 1:].astype(F32).astype(np.float64)
        return cls(
            points=points.astype(F32),
            count=count,
            cumlen=cumlen.astype(F32),
            length=cumlen[:, -1].astype(F32),
            seg_start=points[:, :-1].astype(F32),
            seg_dir=unit.astype(F32),
            seg_len=seg_len.astype(F32),
            seg_cum=cumlen[:, :-1].astype(F32),
            seg_heading=np.arctan2(unit[..., 1], unit[..., 0]).astype(F32),
            seg_mask=seg_mask,
            checkpoints=cps.astype(F32),
            num_checkpoints=np.array([len(m) for m in marks], dtype=np.int32),
            flat_end=(seg_end + np.arange(b)[:, None] * ROW_SPAN_M).reshape(-1),
        )

    def take(self, rows: NDArray[np.integer]) -> Route:
        """The routes of `rows` (a gather along B, rows renumbered)."""
        rows = np.asarray(rows)
        values = {k: getattr(self, k)[rows] for k in self.__dataclass_fields__ if k != "flat_end"}
        seg_end = self.flat_end.reshape(len(self.count), -1)[rows] - rows[:, None] * ROW_SPAN_M
        values["flat_end"] = (seg_end + np.arange(len(rows))[:, None] * ROW_SPAN_M).reshape(-1)
        return Route(**values)


@dataclass(frozen=True)
class Localization:
    """Ego position relative to the reference line, [B] each.

    long:        float32 m, arclength of the projection (unclamped).
    lat:         float32 m, signed lateral offset, positive to the right (MetaDrive's sign).
    ref_heading: float32 rad, `heading_theta_at(long)`.
    rc_raw:      float32, long / length (unclipped, finite).
    rc:          float32, clip(rc_raw, 0, 1), the metric route completion.
    """

    long: NDArray[np.float32]
    lat: NDArray[np.float32]
    ref_heading: NDArray[np.float32]
    rc_raw: NDArray[np.float32]
    rc: NDArray[np.float32]


def heading_at(route: Route, long: NDArray[np.float32], rows: NDArray[np.integer] | None = None) -> NDArray[np.float32]:
    """MetaDrive `heading_theta_at`: heading of the first segment whose end arclength exceeds `long` [B].

    rows [B]: the route row of each value (default: row i for value i).
    """
    rows = np.arange(len(long), dtype=np.intp) if rows is None else np.asarray(rows, dtype=np.intp)
    nseg = route.seg_len.shape[1]
    key = rows * ROW_SPAN_M + long.astype(np.float64)
    idx = np.searchsorted(route.flat_end, key, side="right") - rows * nseg
    idx = np.minimum(idx, np.maximum(route.count[rows].astype(np.intp) - 2, 0))
    return route.seg_heading[rows, idx]


def localize(route: Route, xy: NDArray[np.float32], rows: NDArray[np.integer] | None = None) -> Localization:
    """Project ego centres float32[B, 2] on the reference lines of route rows `rows` [B] (default: row i, point i)."""
    rows = np.arange(len(xy), dtype=np.intp) if rows is None else np.asarray(rows, dtype=np.intp)
    b = len(rows)
    long, lat, heading, rc_raw, rc = (np.empty(b, F32) for _ in range(5))
    c = np.ascontiguousarray
    route_kernel.localize_rows(
        c(rows), c(xy, dtype=F32), route.seg_start, route.seg_dir, route.seg_len, route.seg_cum, route.seg_mask,
        route.seg_heading, route.count, route.length, route.flat_end, ROW_SPAN_M, F32(MIN_LENGTH_GUARD_M),
        long, lat, heading, rc_raw, rc,
    )  # fmt: skip
    return Localization(long=long, lat=lat, ref_heading=heading, rc_raw=rc_raw, rc=rc)
