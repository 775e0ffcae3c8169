"""The project's nouns: Scenario, Agents, RoadMap, TrafficLights, AdversarialVariant, Verdict.

Every other module speaks in these types (STYLE habit 1). They are frozen dataclasses of NumPy
arrays: constructing one coerces dtypes, checks shapes, finiteness, the `valid` masks and
dt = 0.1 s, and raises `ScenarioValidationError` naming the field. Arrays are made read-only, so a
`Scenario` really is immutable; derive a new one with `dataclasses.replace`.

Coordinates are metres in a scenario-local world frame: the importer subtracts `origin` (the SDC's
position at `current_index` for real logs) so that float32 keeps millimetre precision;
`origin` restores the source's global frame on export. Headings are radians, counter-clockwise
from +x, wrapped to [-pi, pi). This module must never do I/O.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import ScenarioValidationError
from alignadv.geometry import wrap_angle as wrap_angle  # defined in the leaf; re-exported for the vocabulary

DT: float = 0.1
"""Simulation and log time step in seconds (10 Hz), the paper's and MetaDrive's control step."""

HISTORY_FRAMES: int = 10
"""Frames of history before `current_index` (1 s at 10 Hz), the paper's `phi_his` window."""


class AgentType(IntEnum):
    """Coarse object class (ScenarioNet `track["type"]`)."""

    UNSET = 0
    VEHICLE = 1
    PEDESTRIAN = 2
    CYCLIST = 3
    OTHER = 4  # static objects: traffic cones, barriers


class LaneType(IntEnum):
    """Lane centre-line type (Waymo map enum order)."""

    UNKNOWN = 0
    FREEWAY = 1
    SURFACE_STREET = 2
    BIKE_LANE = 3


class RoadLineType(IntEnum):
    """Painted road line type (Waymo map enum values)."""

    UNKNOWN = 0
    BROKEN_SINGLE_WHITE = 1
    SOLID_SINGLE_WHITE = 2
    SOLID_DOUBLE_WHITE = 3
    BROKEN_SINGLE_YELLOW = 4
    BROKEN_DOUBLE_YELLOW = 5
    SOLID_SINGLE_YELLOW = 6
    SOLID_DOUBLE_YELLOW = 7
    PASSING_DOUBLE_YELLOW = 8


class RoadEdgeType(IntEnum):
    """Road edge type (Waymo map enum values)."""

    UNKNOWN = 0
    BOUNDARY = 1
    MEDIAN = 2


class AreaType(IntEnum):
    """Polygonal map areas."""

    UNKNOWN = 0
    CROSSWALK = 1
    SPEED_BUMP = 2
    DRIVEWAY = 3


class LightState(IntEnum):
    """Traffic-light state per frame, the Waymo `LaneState` enum (codes of ScenarioNet layouts B/C)."""

    UNKNOWN = 0
    ARROW_STOP = 1
    ARROW_CAUTION = 2
    ARROW_GO = 3
    STOP = 4
    CAUTION = 5
    GO = 6
    FLASHING_STOP = 7
    FLASHING_CAUTION = 8


SCENARIO_ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")
"""Scenario and variant ids: 1-200 characters of [A-Za-z0-9._-], starting with a letter or digit.

An id names files (`scenarios/<id>.pb`, `<id>.png`, `sd_<id>.pkl`), so it can never hold a path
separator, start with a dot or be empty; every constructor checks it, so every entry point (decode,
import, synthesis, upload) refuses an unsafe id before anything is written."""


def check_scenario_id(value: object, field: str = "id") -> str:
    """`value` if it is a safe id (`SCENARIO_ID_PATTERN`), else ScenarioValidationError naming `field`."""
    if not isinstance(value, str) or SCENARIO_ID_PATTERN.fullmatch(value) is None:
        shown = repr(value) if not isinstance(value, str) or len(value) <= 80 else repr(value[:80] + "…")
        raise ScenarioValidationError(
            field, f"{shown} is not a safe id (1-200 characters of [A-Za-z0-9._-], not starting with '.', '_' or '-')"
        )
    return value


RED_STATES = frozenset({LightState.ARROW_STOP, LightState.STOP, LightState.FLASHING_STOP})
"""States a driver must treat as red (stop before the stop point)."""


# --------------------------------------------------------------------------------------------
# validation helpers


def _coerce(obj: Any, name: str, dtype: Any, ndim: int | None = None) -> NDArray[Any]:
    """Convert `obj` to a read-only array of `dtype`, checking `ndim` and finiteness."""
    try:
        arr = np.array(obj, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise ScenarioValidationError(name, f"cannot convert to {np.dtype(dtype).name}: {exc}") from exc
    if ndim is not None and arr.ndim != ndim:
        raise ScenarioValidationError(name, f"expected {ndim} dimensions, got shape {arr.shape}")
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise ScenarioValidationError(name, f"{bad} non-finite value(s)")
    arr.setflags(write=False)
    return arr


def _expect_shape(arr: NDArray[Any], name: str, shape: tuple[int | None, ...]) -> None:
    """Check `arr.shape` against `shape`, where None matches any size."""
    ok = arr.ndim == len(shape) and all(s is None or s == a for s, a in zip(shape, arr.shape, strict=False))
    if not ok:
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ScenarioValidationError(name, f"expected shape {want}, got {arr.shape}")


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


class _Value:
    """Mixin for the frozen array dataclasses: immutable values.

    A copy is the object itself; pickling goes through the constructor, so an unpickled object is
    validated again and its arrays are read-only like the original's.
    """

    def __copy__(self) -> Any:
        return self

    def __deepcopy__(self, memo: dict[int, Any]) -> Any:
        return self

    def __reduce__(self) -> tuple[Any, tuple[Any, dict[str, Any]]]:
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        fields = {k: dict(v) if isinstance(v, MappingProxyType) else v for k, v in fields.items()}
        return (_rebuild, (type(self), fields))


def _rebuild(cls: type, fields: dict[str, Any]) -> Any:
    return cls(**fields)


# --------------------------------------------------------------------------------------------
# map


@dataclass(frozen=True, eq=False)
class Polylines(_Value):
    """L polylines packed CSR-style (one array of points, one of offsets).

    points:  float32[P, 2], metres, scenario frame.
    offsets: int32[L + 1], polyline i is `points[offsets[i]:offsets[i + 1]]`; offsets[0] = 0,
             non-decreasing, offsets[L] = P.
    ids:     tuple[str, ...] of length L, source feature ids (strings, even when the source used ints).
    types:   int16[L], a per-family enum (LaneType, RoadLineType, RoadEdgeType, AreaType).
    """

    points: NDArray[Any]
    offsets: NDArray[Any]
    ids: tuple[str, ...]
    types: NDArray[Any]
    name: str = field(default="polylines", compare=False)  # only used in error messages

    def __post_init__(self) -> None:
        n = self.name
        _set(self, "points", _coerce(np.reshape(self.points, (-1, 2)), f"{n}.points", np.float32, 2))
        _set(self, "offsets", _coerce(self.offsets, f"{n}.offsets", np.int32, 1))
        _set(self, "types", _coerce(self.types, f"{n}.types", np.int16, 1))
        _set(self, "ids", tuple(str(i) for i in self.ids))
        num = len(self.ids)
        _expect_shape(self.offsets, f"{n}.offsets", (num + 1,))
        _expect_shape(self.types, f"{n}.types", (num,))
        if self.offsets[0] != 0 or self.offsets[-1] != len(self.points):
            raise ScenarioValidationError(f"{n}.offsets", "must start at 0 and end at len(points)")
        if np.any(np.diff(self.offsets) < 0):
            raise ScenarioValidationError(f"{n}.offsets", "must be non-decreasing")

    def __len__(self) -> int:
        return len(self.ids)

    def __getitem__(self, i: int) -> NDArray[np.float32]:
        return self.points[self.offsets[i] : self.offsets[i + 1]]

    def lengths(self) -> NDArray[np.int32]:
        """Number of points per polyline, int32[L]."""
        return np.diff(self.offsets).astype(np.int32)

    def index_of(self) -> dict[str, int]:
        """Map feature id -> polyline index."""
        return {fid: i for i, fid in enumerate(self.ids)}

    @classmethod
    def from_list(
        cls, lines: list[NDArray[Any]], ids: list[str], types: list[int], name: str = "polylines"
    ) -> Polylines:
        """Pack a list of (P_i, >=2) arrays (only x, y are kept)."""
        if len(lines) != len(ids) or len(ids) != len(types):
            raise ScenarioValidationError(name, "lines, ids and types differ in length")
        parts = [
            np.asarray(p, dtype=np.float64).reshape(-1, np.shape(p)[-1] if np.size(p) else 2)[:, :2] for p in lines
        ]
        offsets = np.zeros(len(parts) + 1, dtype=np.int32)
        offsets[1:] = np.cumsum([len(p) for p in parts])
        points = np.concatenate(parts, axis=0) if parts else np.zeros((0, 2))
        return cls(points=points, offsets=offsets, ids=tuple(ids), types=np.asarray(types), name=name)

    @classmethod
    def empty(cls, name: str = "polylines") -> Polylines:
        return cls(np.zeros((0, 2)), np.zeros(1), (), np.zeros(0), name=name)


@dataclass(frozen=True, eq=False)
class RoadMap(_Value):
    """Static map of a scenario.

    lanes:            Polylines, lane centre lines, `types` are LaneType.
    lane_width:       float32[L], metres, full lane width; NaN is not allowed, 0 means unknown.
    lane_speed_limit: float32[L], m/s; 0 means unknown.
    lane_successors:  int32[E, 2], (from, to) lane indices: `to` is an exit lane of `from`
                      (ScenarioNet `exit_lanes`; `entry_lanes` are the same edges reversed).
    lane_neighbors:   int32[G, 3], (lane, neighbour, side) with side 0 = left, 1 = right.
    lane_outlines:    Polylines, lane polygons where the source has them (nuScenes), ids = lane ids.
    road_lines:       Polylines, painted lines, `types` are RoadLineType.
    road_edges:       Polylines, road boundaries and medians, `types` are RoadEdgeType.
    areas:            Polylines, closed polygons (crosswalks, speed bumps, driveways), AreaType.
    stop_signs:       float32[S, 2], metres, stop-sign positions.
    """

    lanes: Polylines
    lane_width: NDArray[Any]
    lane_speed_limit: NDArray[Any]
    lane_successors: NDArray[Any]
    lane_neighbors: NDArray[Any]
    lane_outlines: Polylines
    road_lines: Polylines
    road_edges: Polylines
    areas: Polylines
    stop_signs: NDArray[Any]

    def __post_init__(self) -> None:
        num = len(self.lanes)
        _set(self, "lane_width", _coerce(self.lane_width, "map.lane_width", np.float32, 1))
        _set(self, "lane_speed_limit", _coerce(self.lane_speed_limit, "map.lane_speed_limit", np.float32, 1))
        _set(
            self,
            "lane_successors",
            _coerce(np.reshape(self.lane_successors, (-1, 2)), "map.lane_successors", np.int32, 2),
        )
        _set(
            self, "lane_neighbors", _coerce(np.reshape(self.lane_neighbors, (-1, 3)), "map.lane_neighbors", np.int32, 2)
        )
        _set(self, "stop_signs", _coerce(np.reshape(self.stop_signs, (-1, 2)), "map.stop_signs", np.float32, 2))
        _expect_shape(self.lane_width, "map.lane_width", (num,))
        _expect_shape(self.lane_speed_limit, "map.lane_speed_limit", (num,))
        for name, edges, cols in (
            ("lane_successors", self.lane_successors, 2),
            ("lane_neighbors", self.lane_neighbors, 2),
        ):
            if edges.size and (edges[:, :cols].min() < 0 or edges[:, :cols].max() >= num):
                raise ScenarioValidationError(f"map.{name}", f"lane index outside [0, {num})")
        if self.lane_neighbors.size and not np.isin(self.lane_neighbors[:, 2], (0, 1)).all():
            raise ScenarioValidationError("map.lane_neighbors", "side must be 0 (left) or 1 (right)")

    @classmethod
    def empty(cls) -> RoadMap:
        return cls(
            lanes=Polylines.empty("map.lanes"),
            lane_width=np.zeros(0),
            lane_speed_limit=np.zeros(0),
            lane_successors=np.zeros((0, 2)),
            lane_neighbors=np.zeros((0, 3)),
            lane_outlines=Polylines.empty("map.lane_outlines"),
            road_lines=Polylines.empty("map.road_lines"),
            road_edges=Polylines.empty("map.road_edges"),
            areas=Polylines.empty("map.areas"),
            stop_signs=np.zeros((0, 2)),
        )


@dataclass(frozen=True, eq=False)
class TrafficLights(_Value):
    """Traffic lights (signal heads controlling one lane each) and their state per frame.

    ids:        tuple[str, ...] of length S, source ids.
    lane_index: int32[S], index into `map.lanes` of the controlled lane, -1 if not in the map.
    stop_point: float32[S, 2], metres, where a vehicle must stop on red.
    state:      int8[S, T], LightState per frame (UNKNOWN when not observed).
    """

    ids: tuple[str, ...]
    lane_index: NDArray[Any]
    stop_point: NDArray[Any]
    state: NDArray[Any]

    def __post_init__(self) -> None:
        _set(self, "ids", tuple(str(i) for i in self.ids))
        num = len(self.ids)
        _set(self, "lane_index", _coerce(self.lane_index, "traffic_lights.lane_index", np.int32, 1))
        _set(
            self,
            "stop_point",
            _coerce(np.reshape(self.stop_point, (-1, 2)), "traffic_lights.stop_point", np.float32, 2),
        )
        _set(self, "state", _coerce(self.state, "traffic_lights.state", np.int8, 2))
        _expect_shape(self.lane_index, "traffic_lights.lane_index", (num,))
        _expect_shape(self.stop_point, "traffic_lights.stop_point", (num, 2))
        _expect_shape(self.state, "traffic_lights.state", (num, None))
        if self.state.size and (self.state.min() < 0 or self.state.max() > max(LightState)):
            raise ScenarioValidationError("traffic_lights.state", "code outside the LightState enum")

    def __len__(self) -> int:
        return len(self.ids)

    @classmethod
    def empty(cls, num_frames: int) -> TrafficLights:
        return cls((), np.zeros(0), np.zeros((0, 2)), np.zeros((0, num_frames)))


# --------------------------------------------------------------------------------------------
# agents and scenario


@dataclass(frozen=True, eq=False)
class Agents(_Value):
    """All N tracked objects of a scenario over T frames (the SDC is one of them).

    ids:      tuple[str, ...] of length N, source track ids (str).
    type:     int8[N], AgentType.
    position: float32[N, T, 2], metres, scenario frame; 0 where not valid.
    heading:  float32[N, T], radians in [-pi, pi); 0 where not valid.
    velocity: float32[N, T, 2], m/s, scenario frame; 0 where not valid.
    size:     float32[N, 3], metres, (length, width, height) of the box, constant per agent.
    valid:    bool[N, T], the frame was observed.
    """

    ids: tuple[str, ...]
    type: NDArray[Any]
    position: NDArray[Any]
    heading: NDArray[Any]
    velocity: NDArray[Any]
    size: NDArray[Any]
    valid: NDArray[Any]

    def __post_init__(self) -> None:
        _set(self, "ids", tuple(str(i) for i in self.ids))
        num = len(self.ids)
        _set(self, "type", _coerce(self.type, "agents.type", np.int8, 1))
        _set(self, "valid", _coerce(self.valid, "agents.valid", np.bool_, 2))
        frames = self.valid.shape[1]
        _set(self, "position", _coerce(self.position, "agents.position", np.float32, 3))
        _set(self, "heading", _coerce(self.heading, "agents.heading", np.float32, 2))
        _set(self, "velocity", _coerce(self.velocity, "agents.velocity", np.float32, 3))
        _set(self, "size", _coerce(self.size, "agents.size", np.float32, 2))
        _expect_shape(self.type, "agents.type", (num,))
        _expect_shape(self.valid, "agents.valid", (num, frames))
        _expect_shape(self.position, "agents.position", (num, frames, 2))
        _expect_shape(self.heading, "agents.heading", (num, frames))
        _expect_shape(self.velocity, "agents.velocity", (num, frames, 2))
        _expect_shape(self.size, "agents.size", (num, 3))
        if len(set(self.ids)) != num:
            raise ScenarioValidationError("agents.ids", "duplicate track ids")
        if num and not np.isin(self.type, [int(t) for t in AgentType]).all():
            raise ScenarioValidationError("agents.type", "code outside the AgentType enum")
        if np.any(np.abs(self.heading) > np.pi + 1e-5):
            raise ScenarioValidationError("agents.heading", "not wrapped to [-pi, pi)")
        if np.any(self.size[self.valid.any(axis=1)] < 0.0):
            raise ScenarioValidationError("agents.size", "negative box dimension")

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def num_frames(self) -> int:
        return int(self.valid.shape[1])


@dataclass(frozen=True, eq=False)
class Scenario(_Value):
    """One driving scenario (a recorded or synthesised log), the unit the whole system trains on.

    id:                  unique scenario id.
    source:              dataset name: "waymo", "nuscenes", "synthetic", ...
    agents:              Agents over T frames.
    sdc_index:           index of the self-driving car (ego) in `agents`.
    current_index:       frame at which the scenario "starts" for prediction: frames
                         [current_index - 10, current_index) are the 1 s history (`phi_his`).
    map:                 RoadMap.
    traffic_lights:      TrafficLights with T frames.
    route:               float32[R, 2], metres, the SDC's logged path (reference route for
                         route completion, as MetaDrive ScenarioEnv's reference trajectory).
    objects_of_interest: agent indices the source flags as interacting (may be empty).
    origin:              float64[2], metres: global source coordinates = scenario frame + origin.
    dt:                  seconds per frame; must be 0.1.
    metadata:            str -> str, informative (source file, converter version, road family...).
    """

    id: str
    source: str
    agents: Agents
    sdc_index: int
    current_index: int
    map: RoadMap
    traffic_lights: TrafficLights
    route: NDArray[Any]
    objects_of_interest: tuple[int, ...] = ()
    origin: NDArray[Any] = field(default_factory=lambda: np.zeros(2))
    dt: float = DT
    metadata: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_scenario_id(self.id)
        if abs(float(self.dt) - DT) > 1e-9:
            raise ScenarioValidationError("dt", f"must be {DT} s (10 Hz), got {self.dt}")
        _set(self, "dt", DT)
        _set(self, "route", _coerce(np.reshape(self.route, (-1, 2)), "route", np.float32, 2))
        _set(self, "origin", _coerce(self.origin, "origin", np.float64, 1))
        _expect_shape(self.origin, "origin", (2,))
        _set(self, "objects_of_interest", tuple(int(i) for i in self.objects_of_interest))
        _set(self, "metadata", MappingProxyType({str(k): str(v) for k, v in dict(self.metadata).items()}))
        num, frames = len(self.agents), self.agents.num_frames
        if frames < 1:
            raise ScenarioValidationError("agents.valid", "scenario has no frames")
        if not 0 <= self.sdc_index < num:
            raise ScenarioValidationError("sdc_index", f"{self.sdc_index} outside [0, {num})")
        if not 0 <= self.current_index < frames:
            raise ScenarioValidationError("current_index", f"{self.current_index} outside [0, {frames})")
        if not self.agents.valid[self.sdc_index, self.current_index]:
            raise ScenarioValidationError("agents.valid", "SDC is not valid at current_index")
        if self.traffic_lights.state.shape[1] != frames and len(self.traffic_lights):
            raise ScenarioValidationError(
                "traffic_lights.state", f"has {self.traffic_lights.state.shape[1]} frames, agents have {frames}"
            )
        if len(self.route) < 1:
            raise ScenarioValidationError("route", "needs at least one point")
        for i in self.objects_of_interest:
            if not 0 <= i < num:
                raise ScenarioValidationError("objects_of_interest", f"agent index {i} outside [0, {num})")
        if len(self.traffic_lights) and self.traffic_lights.lane_index.max() >= len(self.map.lanes):
            raise ScenarioValidationError("traffic_lights.lane_index", "refers to a lane not in the map")

    # convenient views --------------------------------------------------------------------
    @property
    def num_agents(self) -> int:
        return len(self.agents)

    @property
    def num_frames(self) -> int:
        return self.agents.num_frames

    @property
    def duration(self) -> float:
        """Seconds covered by the log, (T - 1) * dt."""
        return (self.num_frames - 1) * self.dt

    @property
    def road_family(self) -> str:
        """metadata["road_family"]; "real" for recorded logs without one, "unknown" for synthetic."""
        return self.metadata.get("road_family", "unknown" if self.source == "synthetic" else "real")

    @property
    def sdc_id(self) -> str:
        return self.agents.ids[self.sdc_index]

    def route_length(self) -> float:
        """Arclength of the reference route in metres."""
        return float(np.linalg.norm(np.diff(self.route, axis=0), axis=1).sum()) if len(self.route) > 1 else 0.0

    def replace(self, **changes: Any) -> Scenario:
        """A copy with `changes` applied (validated again)."""
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------------------------
# adversarial variants


@dataclass(frozen=True)
class Verdict:
    """Expert verdict on one (scenario, candidate): the paper's I_col, I_rc and I_solvable.

    collision:        the expert collided (I_col = 1).
    route_completion: I_rc in [0, 1] (clipped route completion).
    min_ttc:          seconds, minimum time-to-collision over the rollout (inf if never closing).
    solvable:         (not collision) and route_completion >= eta_rc.
    """

    collision: bool
    route_completion: float
    min_ttc: float
    solvable: bool


@dataclass(frozen=True, eq=False)
class AdversarialVariant(_Value):
    """A base scenario with one background agent's future replaced by a generated trajectory.

    id:                variant id (unique across the library).
    base_id:           id of the base Scenario.
    adversary_id:      track id of the replaced agent (must not be the SDC).
    start_index:       first frame the new trajectory covers (usually base.current_index + 1).
    position:          float32[F, 2], metres, scenario frame, frames [start_index, start_index + F).
    heading:           float32[F], radians in [-pi, pi).
    velocity:          float32[F, 2], m/s.
    score:             CAT selection score of the chosen candidate (higher = more dangerous).
    verdict:           expert verdict, or None before evaluation.
    generator_version: which generator checkpoint produced it.
    sequence:          creation sequence number (library eviction order, oldest = smallest).
    """

    id: str
    base_id: str
    adversary_id: str
    start_index: int
    position: NDArray[Any]
    heading: NDArray[Any]
    velocity: NDArray[Any]
    score: float = 0.0
    verdict: Verdict | None = None
    generator_version: str = ""
    sequence: int = 0

    def __post_init__(self) -> None:
        check_scenario_id(self.id, "variant.id")
        check_scenario_id(self.base_id, "variant.base_id")
        if not isinstance(self.adversary_id, str) or not self.adversary_id:
            raise ScenarioValidationError("variant.adversary_id", "must be a non-empty string")
        _set(self, "position", _coerce(self.position, "variant.position", np.float32, 2))
        frames = self.position.shape[0]
        _set(self, "heading", _coerce(self.heading, "variant.heading", np.float32, 1))
        _set(self, "velocity", _coerce(self.velocity, "variant.velocity", np.float32, 2))
        _expect_shape(self.position, "variant.position", (frames, 2))
        _expect_shape(self.heading, "variant.heading", (frames,))
        _expect_shape(self.velocity, "variant.velocity", (frames, 2))
        if frames < 1:
            raise ScenarioValidationError("variant.position", "trajectory has no frames")
        if self.start_index < 0:
            raise ScenarioValidationError("variant.start_index", "must be >= 0")
        if np.any(np.abs(self.heading) > np.pi + 1e-5):
            raise ScenarioValidationError("variant.heading", "not wrapped to [-pi, pi)")
        if not np.isfinite(self.score):
            raise ScenarioValidationError("variant.score", "must be finite")
        _set(self, "start_index", int(self.start_index))
        _set(self, "sequence", int(self.sequence))
        _set(self, "score", float(self.score))

    @property
    def num_frames(self) -> int:
        return int(self.position.shape[0])


def apply_variant(base: Scenario, variant: AdversarialVariant) -> Scenario:
    """The scenario phi' = phi ∪ {tau_adv}: `base` with the adversary's future replaced.

    The adversary is valid on every replaced frame; frames past the end of the log are dropped.
    Raises ScenarioValidationError when the variant does not fit the base.
    """
    if variant.base_id != base.id:
        raise ScenarioValidationError("variant.base_id", f"'{variant.base_id}' is not base '{base.id}'")
    try:
        idx = base.agents.ids.index(variant.adversary_id)
    except ValueError:
        raise ScenarioValidationError(
            "variant.adversary_id", f"no agent '{variant.adversary_id}' in '{base.id}'"
        ) from None
    if idx == base.sdc_index:
        raise ScenarioValidationError("variant.adversary_id", "the SDC cannot be the adversary")
    if variant.start_index >= base.num_frames:
        raise ScenarioValidationError(
            "variant.start_index", f"{variant.start_index} past the log end {base.num_frames}"
        )
    a = base.agents
    stop = min(base.num_frames, variant.start_index + variant.num_frames)
    span = slice(variant.start_index, stop)
    used = stop - variant.start_index
    position, heading, velocity, valid = (np.array(x) for x in (a.position, a.heading, a.velocity, a.valid))
    position[idx, span] = variant.position[:used]
    heading[idx, span] = variant.heading[:used]
    velocity[idx, span] = variant.velocity[:used]
    valid[idx, span] = True
    agents = dataclasses.replace(a, position=position, heading=heading, velocity=velocity, valid=valid)
    meta = dict(base.metadata) | {"base_id": base.id, "adversary_id": variant.adversary_id}
    return base.replace(id=variant.id, agents=agents, metadata=meta)


def scenario_arrays_equal(a: Scenario, b: Scenario, atol: float = 0.0) -> list[str]:
    """Compare two scenarios field by field; returns the names of the fields that differ."""
    diffs: list[str] = []

    def walk(x: Any, y: Any, path: str) -> None:
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            if type(x) is not type(y):
                diffs.append(path)
                return
            for f in dataclasses.fields(x):
                if not f.compare:
                    continue
                walk(getattr(x, f.name), getattr(y, f.name), f"{path}.{f.name}" if path else f.name)
        elif isinstance(x, np.ndarray):
            ok = isinstance(y, np.ndarray) and x.shape == y.shape and x.dtype == y.dtype
            if ok and x.dtype.kind == "f":
                ok = bool(np.allclose(x, y, atol=atol, rtol=0.0))
            elif ok:
                ok = bool(np.array_equal(x, y))
            if not ok:
                diffs.append(path)
        elif isinstance(x, Mapping):
            if dict(x) != dict(y):
                diffs.append(path)
        elif isinstance(x, float) and isinstance(y, float):
            if abs(x - y) > atol:
                diffs.append(path)
        elif x != y:
            diffs.append(path)

    walk(a, b, "")
    return diffs
