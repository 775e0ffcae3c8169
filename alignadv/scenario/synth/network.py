"""The road network a family builds: map lanes, the routes agents drive, signals, spawn sources.

A road family (`families/`) returns one `Network` in a canonical frame; `tables.py` compiles it for
the simulator and `record.py` turns it into the Scenario's `RoadMap` and `TrafficLights`. Map lanes
are the lane features of the scenario (as in a Waymo map: approach lanes, junction connectors, exit
lanes, each with successors and neighbours). A route is the ordered lanes one agent follows. This
module only describes; it must never simulate or draw random numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.paths import Lane
from alignadv.scenario.types import AreaType, LaneType, RoadEdgeType, RoadLineType


@dataclass(frozen=True)
class MapLane:
    """One lane feature. width: metres; speed_limit: m/s; junction: a connector inside a junction."""

    id: str
    lane: Lane
    width: float
    speed_limit: float
    lane_type: LaneType = LaneType.SURFACE_STREET
    junction: bool = False


@dataclass(frozen=True)
class Route:
    """The lanes an agent follows, in order; stations `u` run on continuously across them.

    lanes:     indices into `Network.lanes`.
    movement:  "lane" (corridor), "ramp", "straight", "left", "right", "u_turn", "walk".
    rank:      priority at conflict zones: the higher rank goes first (equal: first to arrive).
    pedestrian: driven by pedestrians (walking speed, crosswalk signals) instead of vehicles.
    signal:    index of the `SignalHead` controlling the route's stop line, or -1.
    stop_sign: the route must come to a full stop at `stop_u` before entering the junction.
    stop_u:    station (metres, route `u`) of the stop line; NaN if none.
    end_u:     station of a hard lane end (an acceleration lane that runs out); NaN if none.
    via:       "slip_lane" for a right turn by a slip lane, else "".
    """

    lanes: tuple[int, ...]
    movement: str
    rank: float = 1.0
    pedestrian: bool = False
    signal: int = -1
    stop_sign: bool = False
    stop_u: float = float("nan")
    end_u: float = float("nan")
    via: str = ""


@dataclass(frozen=True)
class LaneChange:
    """Route `src` may change into route `dst` while `u_lo <= u <= u_hi`; `d0` (metres) is where
    `src`'s centre lies laterally relative to `dst`'s (left positive) - the lane-change start offset.
    `mandatory`: `src` ends (acceleration lane), so the change is forced before `u_hi`."""

    src: int
    dst: int
    u_lo: float
    u_hi: float
    d0: float
    mandatory: bool = False


@dataclass(frozen=True)
class SignalHead:
    """A traffic light on lane `lane` (its stop point is the lane's end) driven by signal `group`."""

    lane: int
    group: int


@dataclass(frozen=True)
class SignalPlan:
    """Fixed-time signal plan: groups take turns in `order`, each with green / yellow / all-red.

    green_s, yellow_s, all_red_s: seconds per group (float[G]); offset_s: seconds into the cycle
    at simulation start (sets which group is green when the log begins).
    """

    green_s: tuple[float, ...]
    yellow_s: float
    all_red_s: float
    offset_s: float


@dataclass(frozen=True)
class Source:
    """A spawn source: new agents enter at `u` of one of `routes` (probabilities `weights`).

    rate: agents per second (Poisson arrivals); pedestrian: the source spawns pedestrians;
    truck_share / cyclist_share: fractions of spawned vehicles that are trucks / cyclists.
    """

    routes: tuple[int, ...]
    weights: tuple[float, ...]
    rate: float
    pedestrian: bool = False
    truck_share: float = 0.0
    cyclist_share: float = 0.0


@dataclass(frozen=True)
class Placement:
    """Initial traffic: agents are placed along [u_lo, u_hi] of `routes` (which share that stretch)."""

    routes: tuple[int, ...]
    weights: tuple[float, ...]
    u_lo: float
    u_hi: float
    source: int


@dataclass
class Network:
    """Everything a family builds. Polylines are float64[K, 2], metres, canonical frame."""

    family: str
    lanes: list[MapLane] = field(default_factory=list)
    successors: list[tuple[int, int]] = field(default_factory=list)
    neighbors: list[tuple[int, int, int]] = field(default_factory=list)
    routes: list[Route] = field(default_factory=list)
    lane_changes: list[LaneChange] = field(default_factory=list)
    sources: list[Source] = field(default_factory=list)
    placements: list[Placement] = field(default_factory=list)
    heads: list[SignalHead] = field(default_factory=list)
    plan: SignalPlan | None = None
    road_lines: list[tuple[NDArray[np.float64], RoadLineType]] = field(default_factory=list)
    road_edges: list[tuple[NDArray[np.float64], RoadEdgeType]] = field(default_factory=list)
    areas: list[tuple[NDArray[np.float64], AreaType]] = field(default_factory=list)
    stop_signs: list[NDArray[np.float64]] = field(default_factory=list)
    parking: list[tuple[NDArray[np.float64], float]] = field(default_factory=list)
    """Parking slots: (centre float64[2] metres, heading radians) along the curbs."""
    sdc_choices: list[tuple[int, float, float]] = field(default_factory=list)
    """Where the SDC may start: (route, u at simulation start in metres, weight)."""
    sdc_speed: tuple[float, float] = (0.3, 0.95)
    """The SDC's speed at simulation start, as a range of fractions of its route's speed limit."""
    sdc_release_s: float | None = None
    """For an SDC standing at a stop line: seconds after the first recorded frame at which its light turns
    green (`plan` group 0) or its stop sign counts as served (`generate.prepare` applies it); None: as drawn."""
    metadata: dict[str, str] = field(default_factory=dict)

    def add_lane(self, lane: MapLane) -> int:
        self.lanes.append(lane)
        return len(self.lanes) - 1

    def add_route(self, route: Route) -> int:
        self.routes.append(route)
        return len(self.routes) - 1

    def add_source(self, source: Source) -> int:
        self.sources.append(source)
        return len(self.sources) - 1

    def route_u_range(self, r: int) -> tuple[float, float]:
        """(first, last) station of route r in metres."""
        lanes = [self.lanes[i].lane for i in self.routes[r].lanes]
        return lanes[0].u0, lanes[0].u0 + sum(ln.u1 - ln.u0 for ln in lanes)

    def lane_offset_in_route(self, r: int, lane: int) -> float:
        """Route station (metres) at which map lane `lane` starts on route r; NaN if not on it."""
        u = self.lanes[self.routes[r].lanes[0]].lane.u0
        for i in self.routes[r].lanes:
            if i == lane:
                return u
            ln = self.lanes[i].lane
            u += ln.u1 - ln.u0
        return float("nan")
