"""Map segments as ScenarioEnv builds them: painted lines, road edges, the lane-line contact set.

ScenarioBlock (MetaDrive 0.4.3) resamples every road line and road edge every 2 m from its start
(dropping the last partial piece) when it is longer than 4 m, builds broken lines as dashes and
every other line and every road edge as a continuous line; touching a continuous line or an edge
is ScenarioEnv's `on_white_continuous_line` / `on_yellow_continuous_line`. `boundary_segments`
reproduces that set (near the reference line, see `corridor_mask`) for the lane-line test;
`polyline_segments` gives the raw segments of any `Polylines` for observations. Pure array code on
one scenario at a time (batch building); it must never run at step time.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from alignadv.scenario.types import Polylines, RoadLineType, Scenario

F32 = np.float32

LINE_RESAMPLE_M = 2.0
"""ScenarioBlock resamples every line and road edge at this spacing (m) before building its contact boxes."""

CONTINUOUS_LINES = frozenset(
    {
        RoadLineType.UNKNOWN,
        RoadLineType.SOLID_SINGLE_WHITE,
        RoadLineType.SOLID_DOUBLE_WHITE,
        RoadLineType.SOLID_SINGLE_YELLOW,
        RoadLineType.SOLID_DOUBLE_YELLOW,
        RoadLineType.PASSING_DOUBLE_YELLOW,
    }
)
"""Road lines ScenarioEnv builds as continuous (every type that is not broken; ScenarioBlock)."""
YELLOW_LINES = frozenset(
    {
        RoadLineType.SOLID_DOUBLE_YELLOW,
        RoadLineType.PASSING_DOUBLE_YELLOW,
        RoadLineType.SOLID_SINGLE_YELLOW,
        RoadLineType.BROKEN_DOUBLE_YELLOW,
        RoadLineType.BROKEN_SINGLE_YELLOW,
    }
)


class BoundaryKind(IntEnum):
    """What an ego box touching a boundary segment means (`ScenarioBatch.boundary_kind`)."""

    NONE = 0
    WHITE_LINE = 1  # continuous white / unknown line: `on_white_continuous_line`
    YELLOW_LINE = 2  # continuous yellow line: `on_yellow_continuous_line`
    ROAD_EDGE = 3  # road edge, built by ScenarioEnv as a continuous grey line (also `on_white...`)


def polyline_segments(lines: Polylines) -> tuple[NDArray[np.float32], NDArray[np.int32]]:
    """All consecutive-point segments of packed polylines: (float32[S, 2, 2], owning polyline index int32[S])."""
    n = len(lines.points)
    if n < 2:
        return np.zeros((0, 2, 2), F32), np.zeros(0, np.int32)
    owner = np.repeat(np.arange(len(lines), dtype=np.int32), np.diff(lines.offsets))
    start = np.flatnonzero(owner[:-1] == owner[1:])
    seg = np.stack([lines.points[start], lines.points[start + 1]], axis=1).astype(F32)
    keep = np.any(seg[:, 0] != seg[:, 1], axis=1)
    return seg[keep], owner[start][keep]


def corridor_mask(segs: NDArray[np.float32], line: NDArray[np.float64], radius: float) -> NDArray[np.bool_]:
    """Segments whose midpoint lies within `radius` + half their length of the extended reference line."""
    if not len(segs):
        return np.zeros(0, dtype=bool)
    length = float(np.hypot(*np.diff(line, axis=0).T).sum())
    d0 = line[1] - line[0]
    d1 = line[-1] - line[-2]
    back = line[0] - d0 / max(np.hypot(*d0), 1e-9) * (0.1 * length + 5.0)
    ahead = line[-1] + d1 / max(np.hypot(*d1), 1e-9) * 5.0
    path = np.concatenate([back[None], line, ahead[None]])
    step = np.diff(path, axis=0)
    reps = np.maximum(np.ceil(np.hypot(step[:, 0], step[:, 1]) / 0.5), 1).astype(int)
    frac = np.concatenate([np.arange(k) / k for k in reps])
    base = np.repeat(np.arange(len(step)), reps)
    dense = np.concatenate([path[base] + frac[:, None] * step[base], path[-1:]])
    mid = segs.mean(axis=1)
    half = 0.5 * np.hypot(*(segs[:, 1] - segs[:, 0]).T)
    dist, _ = cKDTree(dense).query(mid, k=1)
    return dist <= radius + half + 0.5


def metadrive_line_points(points: NDArray[np.floating], interval: float = LINE_RESAMPLE_M) -> NDArray[np.float32]:
    """The points ScenarioBlock builds a line from: resampled every 2 m from 0 (the end is not kept)
    when the polyline is longer than 4 m, else the points as they are (`resample_polyline`)."""
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 2:
        return pts.astype(F32)
    dist = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    if dist[-1] <= 2 * interval:
        return pts.astype(F32)
    at = np.arange(0.0, dist[-1], interval)
    return np.stack([np.interp(at, dist, pts[:, 0]), np.interp(at, dist, pts[:, 1])], axis=1).astype(F32)


def line_segments(lines: Polylines, keep: NDArray[np.bool_]) -> list[NDArray[np.float32]]:
    """Segments of the kept polylines as ScenarioEnv builds them (after `metadrive_line_points`)."""
    out = []
    for i in np.flatnonzero(keep):
        pts = metadrive_line_points(lines[int(i)])
        if len(pts) >= 2:
            seg = np.stack([pts[:-1], pts[1:]], axis=1)
            out.append(seg[np.any(seg[:, 0] != seg[:, 1], axis=1)])
    return out


def boundary_segments(
    s: Scenario, line: NDArray[np.float64], corridor: float | None
) -> tuple[NDArray[np.float32], NDArray[np.int8]]:
    """Continuous lines and road edges (within `corridor` m of the reference line): what `on_lane_line` tests."""
    types = s.map.road_lines.types
    solid = np.isin(types, [int(t) for t in CONTINUOUS_LINES])
    yellow = np.isin(types, [int(t) for t in YELLOW_LINES])
    parts: list[NDArray[np.float32]] = []
    kinds: list[NDArray[np.int8]] = []
    families = (
        (s.map.road_lines, solid & ~yellow, BoundaryKind.WHITE_LINE),
        (s.map.road_lines, solid & yellow, BoundaryKind.YELLOW_LINE),
        (s.map.road_edges, np.ones(len(s.map.road_edges), bool), BoundaryKind.ROAD_EDGE),
    )
    for lines, keep, kind in families:
        for seg in line_segments(lines, keep):
            parts.append(seg)
            kinds.append(np.full(len(seg), kind, np.int8))
    if not parts:
        return np.zeros((0, 2, 2), F32), np.zeros(0, np.int8)
    segs, kind_of = np.concatenate(parts).astype(F32), np.concatenate(kinds)
    near = corridor_mask(segs, line, corridor) if corridor is not None else np.ones(len(segs), bool)
    return segs[near], kind_of[near]
