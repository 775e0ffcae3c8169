"""The static line segments MetaDrive's side and lane-line detectors hit, rebuilt from a `RoadMap`.

MetaDrive 0.4.3 (`ScenarioBlock.create_in_world`) turns every road line and road edge into thin
boxes between points resampled every 2 m (`resample_polyline`, the raw points when the polyline is
4 m or shorter; the resampling drops the last partial piece). Continuous lines (solid and unknown
road lines, every road edge) are in the `ContinuousLaneLine` collision group, which both detectors
see; broken lines keep only every other 2 m chord (a dash) in `BrokenLaneLine`, which only the
lane-line detector sees. A chord whose midpoint lies outside the 512 m map region around the SDC's
first logged position is not built. Sidewalk polygons are not built in ScenarioEnv
(`show_sidewalk=False`); lane surfaces are invisible to both detectors.

We rebuild exactly those chords (resampling and the continuous-line set are the simulator's own,
`map_segments.metadrive_line_points` / `CONTINUOUS_LINES`), then (a) merge runs of consecutive
continuous chords whose points lie within `merge_tolerance_m` of one straight segment
(Douglas-Peucker: a straight curb becomes one segment instead of fifty; readings change by at most
the tolerance), and (b) keep only segments
that can come within detector range of an ego that stays near its route (out-of-road ends an
episode 4 m from the route). Both only cut work; the geometry is MetaDrive's. Done once per
scenario and cached by the caller; this module does no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import Polylines, Scenario
from alignadv.sim.map_segments import CONTINUOUS_LINES, corridor_mask, metadrive_line_points
from alignadv.sim.route import metadrive_reference_line


@dataclass(frozen=True, eq=False)
class DetectorSegments:
    """Line segments of one scenario, scenario frame.

    solid:  float32[S1, 2, 2], metres, (start, end) of continuous-line pieces (side + lane-line detector).
    broken: float32[S2, 2, 2], metres, dashes of broken lines (lane-line detector only).
    """

    solid: NDArray[np.float32]
    broken: NDArray[np.float32]


def in_region(mid: NDArray[np.floating], center: NDArray[np.floating], size_m: float | None) -> NDArray[np.bool_]:
    """`TerrainProperty.point_in_map`: inside the square of side `size_m` around `center` (all if None)."""
    if size_m is None:
        return np.ones(len(mid), dtype=bool)
    half = size_m / 2.0
    d = np.abs(np.asarray(mid, dtype=np.float64) - center)
    return (d[:, 0] <= half) & (d[:, 1] <= half)


def simplify(points: NDArray[np.float64], tol: float) -> NDArray[np.float64]:
    """Douglas-Peucker: the fewest of `points` such that every dropped point is within `tol` m."""
    n = len(points)
    if n <= 2 or tol <= 0.0:
        return points
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = points[i], points[j]
        ab = b - a
        rel = points[i + 1 : j] - a
        length = np.hypot(ab[0], ab[1])
        if length > 1e-9:
            dev = np.abs(rel[:, 0] * ab[1] - rel[:, 1] * ab[0]) / length
        else:
            dev = np.hypot(rel[:, 0], rel[:, 1])
        k = int(np.argmax(dev))
        if dev[k] > tol:
            keep[i + 1 + k] = True
            stack += [(i, i + 1 + k), (i + 1 + k, j)]
    return points[keep]


def _runs(flags: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Maximal [start, stop) runs of True."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flags.astype(np.int8), [0]])))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def continuous_segments(
    points: NDArray[np.floating], center: NDArray[np.float64], region_m: float | None, tol: float
) -> NDArray[np.float64]:
    """Chords of one continuous line (region-filtered, merged within `tol`), float64[S, 2, 2]."""
    pts = metadrive_line_points(points).astype(np.float64)
    if len(pts) < 2:
        return np.zeros((0, 2, 2))
    chord_ok = in_region(0.5 * (pts[:-1] + pts[1:]), center, region_m) & (np.hypot(*np.diff(pts, axis=0).T) > 0)
    out = []
    for start, stop in _runs(chord_ok):
        run = simplify(pts[start : stop + 1], tol)
        out.append(np.stack([run[:-1], run[1:]], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 2, 2))


def broken_segments(
    points: NDArray[np.floating], center: NDArray[np.float64], region_m: float | None
) -> NDArray[np.float64]:
    """`_construct_broken_line`: chords (0,1), (2,3), ... never the one ending at the last point."""
    pts = metadrive_line_points(points).astype(np.float64)
    idx = np.arange(0, len(pts) - 1, 2)
    idx = idx[idx + 1 < len(pts) - 1]
    seg = np.stack([pts[idx], pts[idx + 1]], axis=1) if len(idx) else np.zeros((0, 2, 2))
    if len(seg) == 0:
        return seg
    ok = in_region(seg.mean(axis=1), center, region_m) & (np.hypot(*(seg[:, 1] - seg[:, 0]).T) > 0)
    return seg[ok]


def _polyline_parts(lines: Polylines) -> list[tuple[int, NDArray[np.float32]]]:
    return [(int(lines.types[i]), lines[i]) for i in range(len(lines)) if len(lines[i]) > 1]


def build_detector_segments(
    s: Scenario, *, region_m: float | None, corridor_m: float | None, merge_tolerance_m: float
) -> DetectorSegments:
    """The detector segments of scenario `s` (see the module docstring).

    region_m:   side of MetaDrive's map square around the SDC's first logged position (512 in
                ScenarioEnv), None for no cut.
    corridor_m: keep segments within this distance of the route (range + margin), None keeps all.
    """
    center = np.asarray(s.route[0], dtype=np.float64)
    solid, broken = [], []
    for code, pts in _polyline_parts(s.map.road_lines):
        if code in CONTINUOUS_LINES:
            solid.append(continuous_segments(pts, center, region_m, merge_tolerance_m))
        else:
            broken.append(broken_segments(pts, center, region_m))
    solid += [continuous_segments(p, center, region_m, merge_tolerance_m) for _, p in _polyline_parts(s.map.road_edges)]

    line = metadrive_reference_line(s.route)

    def pack(parts: list[NDArray[np.float64]]) -> NDArray[np.float32]:
        seg = (np.concatenate(parts) if parts else np.zeros((0, 2, 2))).astype(np.float32)
        return seg if corridor_m is None else seg[corridor_mask(seg, line, corridor_m)]

    return DetectorSegments(solid=pack(solid), broken=pack(broken))
