"""ScenarioNet `map_features` -> the project's `RoadMap` (all map quirks of FORMAT.md in one place).

Reads the three Waymo converter layouts and nuScenes: lanes (`polyline` whose third column is z in
Waymo but the lane direction in nuScenes, so only x, y are kept), nuScenes lane `polygon`s (kept as
`lane_outlines`), road lines, road edges, crosswalks (`CROSSWALK` in layout A, `CROSS_WALK` in B/C),
speed bumps and driveways (`polygon` in A, `polyline` in B/C), stop signs; polylines given as Python
lists (nuScenes scene-0061) are converted. Lane references (`exit_lanes`, neighbours) are ints while
feature keys are strings, so they are looked up with `str(x)`; references to lanes that are not in
the map are dropped and counted. Coordinates stay in the source's global frame (float64) until
`SourceMap.to_road_map(origin)` re-centres them. Values from the file are converted with the
bounded helpers of `limits.py`; the points of all families together are counted against
`ImportLimits.max_map_points` as they are read, before anything is packed; a map without a single
lane is refused (nothing could drive on it). This module must never open files.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import ScenarioFormatError
from alignadv.scenario.limits import DEFAULT_LIMITS, ImportLimits, check_count, numeric_array, text
from alignadv.scenario.types import AreaType, LaneType, Polylines, RoadEdgeType, RoadLineType, RoadMap

MPH_TO_MS: float = 0.44704
"""Metres per second in one mile per hour."""
KMH_TO_MS: float = 1.0 / 3.6
"""Metres per second in one kilometre per hour."""

LANE_TYPES: dict[str, LaneType] = {
    "LANE_SURFACE_STREET": LaneType.SURFACE_STREET,
    "LANE_FREEWAY": LaneType.FREEWAY,
    "LANE_BIKE_LANE": LaneType.BIKE_LANE,
    "LANE_UNKNOWN": LaneType.UNKNOWN,
    "LANE_SURFACE_UNSTRUCTURE": LaneType.UNKNOWN,
}
ROAD_LINE_TYPES: dict[str, RoadLineType] = {f"ROAD_LINE_{t.name}": t for t in RoadLineType} | {
    "UNKNOWN_LINE": RoadLineType.UNKNOWN
}
ROAD_EDGE_TYPES: dict[str, RoadEdgeType] = {f"ROAD_EDGE_{t.name}": t for t in RoadEdgeType} | {
    "UNKNOWN": RoadEdgeType.UNKNOWN
}
AREA_TYPES: dict[str, AreaType] = {
    "CROSSWALK": AreaType.CROSSWALK,
    "CROSS_WALK": AreaType.CROSSWALK,
    "SPEED_BUMP": AreaType.SPEED_BUMP,
    "DRIVEWAY": AreaType.DRIVEWAY,
}
STOP_SIGN = "STOP_SIGN"


def as_points(value: Any, where: str, path: str, limits: ImportLimits = DEFAULT_LIMITS) -> NDArray[np.float64]:
    """A polyline/polygon (ndarray or nested lists/tuples, (P, >=2)) as float64[P, 2] (x, y only).

    The points are finite and rounded to float32 (`quantize`).
    """
    xy = _raw_points(value, where, path, limits)
    if not np.all(np.isfinite(xy)):
        raise ScenarioFormatError(path, f"{where}: non-finite coordinates")
    return quantize(xy)


def _raw_points(value: Any, where: str, path: str, limits: ImportLimits) -> NDArray[np.float64]:
    """`as_points` without the finiteness check and rounding (done once per family by `_Family.pack`)."""
    arr = numeric_array(value, np.float64, where, path, limits)
    if arr.size == 0:
        return np.zeros((0, 2))
    if arr.ndim == 1 and arr.size in (2, 3):
        arr = arr.reshape(1, -1)
    if arr.ndim != 2 or arr.shape[1] < 2:
        raise ScenarioFormatError(path, f"{where}: expected (P, 2 or 3) points, got shape {arr.shape}")
    return arr[:, :2]


def quantize(xy: NDArray[np.floating]) -> NDArray[np.float64]:
    """Global coordinates rounded to float32 (a no-op for Waymo's float32 files, <= 0.1 mm for nuScenes).

    Rounding once here makes re-centring exact: an exported file stores float32 global coordinates,
    and importing it again restores the same float32 scenario-frame values (round trip within 1e-6).
    """
    with np.errstate(over="ignore"):  # beyond float32 becomes inf, which the core types then refuse by name
        return np.asarray(xy, dtype=np.float32).astype(np.float64)


@dataclass(frozen=True)
class PackedLines:
    """Polylines in the source's global frame: float64 points, CSR offsets, ids, enum types."""

    points: NDArray[np.float64]
    offsets: NDArray[np.int32]
    ids: tuple[str, ...]
    types: NDArray[np.int16]

    @classmethod
    def pack(cls, lines: list[NDArray[np.float64]], ids: list[str], types: list[int]) -> PackedLines:
        offsets = np.zeros(len(lines) + 1, dtype=np.int32)
        offsets[1:] = np.cumsum([len(p) for p in lines])
        points = np.concatenate(lines, axis=0) if lines else np.zeros((0, 2))
        return cls(points, offsets, tuple(ids), np.asarray(types, dtype=np.int16))

    def to_polylines(self, origin: NDArray[np.float64], name: str) -> Polylines:
        """Re-centred `Polylines` (float32 points = global - origin)."""
        points: Any = self.points - origin  # Polylines casts to float32
        return Polylines(points, self.offsets, self.ids, self.types, name=name)


@dataclass(frozen=True)
class SourceMap:
    """A normalised static map in global coordinates (see `RoadMap` for the field meanings)."""

    lanes: PackedLines
    lane_width: NDArray[np.float32]
    lane_speed_limit: NDArray[np.float32]
    lane_successors: NDArray[np.int32]
    lane_neighbors: NDArray[np.int32]
    lane_outlines: PackedLines
    road_lines: PackedLines
    road_edges: PackedLines
    areas: PackedLines
    stop_signs: NDArray[np.float64]
    dropped_lane_refs: int
    skipped_features: int

    def lane_index(self) -> dict[str, int]:
        return {fid: i for i, fid in enumerate(self.lanes.ids)}

    def to_road_map(self, origin: NDArray[np.float64]) -> RoadMap:
        """The map re-centred on `origin` (float64[2], metres, global frame)."""
        return RoadMap(
            lanes=self.lanes.to_polylines(origin, "map.lanes"),
            lane_width=self.lane_width,
            lane_speed_limit=self.lane_speed_limit,
            lane_successors=self.lane_successors,
            lane_neighbors=self.lane_neighbors,
            lane_outlines=self.lane_outlines.to_polylines(origin, "map.lane_outlines"),
            road_lines=self.road_lines.to_polylines(origin, "map.road_lines"),
            road_edges=self.road_edges.to_polylines(origin, "map.road_edges"),
            areas=self.areas.to_polylines(origin, "map.areas"),
            stop_signs=np.asarray(self.stop_signs - origin, dtype=np.float32).reshape(-1, 2),
        )


def lane_width_m(feature: Mapping[str, Any], path: str = "<map>", limits: ImportLimits = DEFAULT_LIMITS) -> float:
    """Full lane width in metres: mean over points of (left + right) Waymo `width` columns, else 0."""
    if "width" not in feature or feature["width"] is None:
        return 0.0
    width = numeric_array(feature["width"], np.float64, "lane width", path, limits)
    if width.size == 0:
        return 0.0
    full = width.sum(axis=1) if width.ndim == 2 else width.reshape(-1)
    value = float(np.mean(full))
    return value if np.isfinite(value) and value > 0 else 0.0


def speed_limit_ms(feature: Mapping[str, Any]) -> float:
    """Lane speed limit in m/s from `speed_limit_kmh` (preferred) or `speed_limit_mph`, else 0."""
    for key, scale in (("speed_limit_kmh", KMH_TO_MS), ("speed_limit_mph", MPH_TO_MS)):
        value = feature.get(key)
        if isinstance(value, int | float | np.number) and not isinstance(value, bool):
            speed = float(np.clip(value, 0.0, 1e6)) * scale
            return speed if np.isfinite(speed) and speed > 0 else 0.0
    return 0.0


def _neighbor_id(entry: Any, path: str) -> str:
    return text(entry["feature_id"] if isinstance(entry, Mapping) else entry, "lane neighbour", path)


def _refs(value: Any, where: str, path: str) -> list[Any] | tuple[Any, ...]:
    """A list of lane references (None: none); the caller bounds the total count."""
    if value is None:
        return ()
    if isinstance(value, np.ndarray):
        value = value.tolist() if value.ndim == 1 and value.size <= 10_000 else value
    if not isinstance(value, list | tuple):
        raise ScenarioFormatError(path, f"{where}: expected a list of lane ids, got {type(value).__name__}")
    return value


def _edges(rows: list[tuple[int, ...]], cols: int) -> NDArray[np.int32]:
    unique = list(dict.fromkeys(rows))  # drop duplicates, keep source order
    return np.asarray(unique, dtype=np.int32).reshape(-1, cols)


def _connectivity(
    lane_features: list[Mapping[str, Any]], index: dict[str, int], path: str, limits: ImportLimits
) -> tuple[NDArray[np.int32], NDArray[np.int32], int]:
    """(successors int32[E, 2], neighbours int32[G, 3], dropped reference count).

    References are counted like map points (`max_map_points`) before they are read.
    """
    successors: list[tuple[int, ...]] = []
    neighbors: list[tuple[int, ...]] = []
    dropped = refs = 0
    for i, feature in enumerate(lane_features):
        exits = _refs(feature.get("exit_lanes"), "lane exit_lanes", path)
        sides = [(side, _refs(feature.get(key), f"lane {key}", path))
                 for side, key in ((0, "left_neighbor"), (1, "right_neighbor"))]  # fmt: skip
        refs += len(exits) + sum(len(entries) for _, entries in sides)
        check_count(path, "lane references", refs, "max_map_points", limits)
        for ref in exits:
            j = index.get(text(ref, "lane exit_lanes", path))
            dropped += j is None
            if j is not None:
                successors.append((i, j))
        for side, entries in sides:
            for entry in entries:
                j = index.get(_neighbor_id(entry, path))
                dropped += j is None
                if j is not None:
                    neighbors.append((i, j, side))
    return _edges(successors, 2), _edges(neighbors, 3), dropped


class _PointCount:
    """Points read so far over all families, checked against `max_map_points` after every feature."""

    def __init__(self, path: str, limits: ImportLimits) -> None:
        self.path, self.limits, self.total = path, limits, 0

    def add(self, n: int) -> None:
        self.total += n
        if self.total > self.limits.max_map_points:
            check_count(self.path, "map points", self.total, "max_map_points", self.limits)


class _Family:
    """Accumulates one polyline family (`what` names it in errors)."""

    def __init__(self, what: str, path: str, count: _PointCount) -> None:
        self.what, self.path, self.count = what, path, count
        self.lines: list[NDArray[np.float64]] = []
        self.ids: list[str] = []
        self.types: list[int] = []

    def add(self, value: Any, fid: str, code: int, keep_empty: bool = True) -> None:
        if isinstance(value, np.ndarray):
            self.count.add(len(value))  # an array's points are counted before it is converted
            points = _raw_points(value, f"{self.what} {fid}", self.path, self.count.limits)
        else:  # nested lists: bounded by `numeric_array`, counted once converted
            points = _raw_points(value, f"{self.what} {fid}", self.path, self.count.limits)
            self.count.add(len(points))
        if not keep_empty and not len(points):
            return
        self.lines.append(points)
        self.ids.append(fid)
        self.types.append(code)

    def pack(self) -> PackedLines:
        """Packed, checked for finiteness and rounded to float32 in one pass over all points."""
        packed = PackedLines.pack(self.lines, self.ids, self.types)
        finite = np.isfinite(packed.points).all(axis=1)
        if not finite.all():
            line = int(np.searchsorted(packed.offsets, np.argmin(finite), side="right")) - 1
            raise ScenarioFormatError(self.path, f"{self.what} {packed.ids[line]}: non-finite coordinates")
        return dataclasses.replace(packed, points=quantize(packed.points))


def parse_map(features: Mapping[Any, Any], path: str, limits: ImportLimits = DEFAULT_LIMITS) -> SourceMap:
    """Normalise ScenarioNet `map_features` (dict id -> feature dict) into a `SourceMap`."""
    if not isinstance(features, Mapping):
        raise ScenarioFormatError(path, "map_features is not a dict")
    count = _PointCount(path, limits)
    lanes, outlines = _Family("lane", path, count), _Family("lane polygon", path, count)
    lines, edges = _Family("road line", path, count), _Family("road edge", path, count)
    areas = _Family("area", path, count)
    lane_features: list[Mapping[str, Any]] = []
    stops: list[NDArray[np.float64]] = []
    skipped = 0
    for key, feature in features.items():
        count.add(1)  # every feature counts as a point, so a million empty ones are bounded too
        fid = text(key, "map feature id", path)
        kind = text(feature.get("type", ""), f"map feature {fid} type", path) if isinstance(feature, Mapping) else ""
        if kind in LANE_TYPES:
            lanes.add(feature.get("polyline", ()), fid, LANE_TYPES[kind])
            lane_features.append(feature)
            if feature.get("polygon") is not None:
                outlines.add(feature["polygon"], fid, LANE_TYPES[kind], keep_empty=False)
        elif kind in ROAD_LINE_TYPES:
            lines.add(feature.get("polyline", ()), fid, ROAD_LINE_TYPES[kind])
        elif kind in ROAD_EDGE_TYPES:
            edges.add(feature.get("polyline", ()), fid, ROAD_EDGE_TYPES[kind])
        elif kind in AREA_TYPES:
            shape = feature.get("polygon") if feature.get("polygon") is not None else feature.get("polyline", ())
            areas.add(shape, fid, AREA_TYPES[kind])
        elif kind == STOP_SIGN:
            stops.append(as_points(feature.get("position", ()), f"stop sign {fid}", path, limits)[:1])
        else:
            skipped += 1
    if not lane_features:
        raise ScenarioFormatError(path, f"map_features has no lanes ({len(features)} feature(s)): nothing to drive on")
    packed_lanes = lanes.pack()
    index = {fid: i for i, fid in enumerate(packed_lanes.ids)}
    successors, neighbors, dropped = _connectivity(lane_features, index, path, limits)
    return SourceMap(
        lanes=packed_lanes,
        lane_width=np.asarray([lane_width_m(f, path, limits) for f in lane_features], dtype=np.float32),
        lane_speed_limit=np.asarray([speed_limit_ms(f) for f in lane_features], dtype=np.float32),
        lane_successors=successors,
        lane_neighbors=neighbors,
        lane_outlines=outlines.pack(),
        road_lines=lines.pack(),
        road_edges=edges.pack(),
        areas=areas.pack(),
        stop_signs=np.concatenate(stops, axis=0) if stops else np.zeros((0, 2)),
        dropped_lane_refs=int(dropped),
        skipped_features=skipped,
    )
