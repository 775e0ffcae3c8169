"""Hand-built scenarios for unit tests: a straight road with a few constant-velocity agents.

The map is a straight road along +x from x = -60 m to x = 260 m: two eastbound lanes (centres
y = 0 and y = 3.5 m) and one westbound lane (y = -3.5 m), a broken white line at y = 1.75 m, a solid
double yellow at y = -1.75 m, road edges at y = +-5.25 m, a crosswalk at x in [60, 64] m and one
traffic light on lane 0 (stop point (58, 0)), GO for the first half of the log, then CAUTION for
1 s, then STOP. The SDC (agent index 0, id "sdc") starts at the origin at `current_index` and drives
east in lane 0 at `sdc_speed`. Other agents are `AgentSpec`s (index i + 1 for spec i).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from alignadv.scenario.types import (
    DT,
    Agents,
    AgentType,
    AreaType,
    LaneType,
    LightState,
    Polylines,
    RoadEdgeType,
    RoadLineType,
    RoadMap,
    Scenario,
    TrafficLights,
)

DEFAULT_SIZE = {
    AgentType.VEHICLE: (4.6, 2.0, 1.6),
    AgentType.PEDESTRIAN: (0.6, 0.6, 1.8),
    AgentType.CYCLIST: (1.8, 0.7, 1.7),
    AgentType.OTHER: (0.5, 0.5, 1.0),
}
"""(length, width, height) in metres per agent type."""


@dataclass(frozen=True)
class AgentSpec:
    """One constant-velocity agent.

    position: (x, y) metres at `current_index` (earlier frames extrapolate backwards).
    velocity: (vx, vy) m/s, constant.
    valid:    (first, last) frames inclusive; None = every frame.
    heading:  radians; None = direction of `velocity` (0 when standing).
    """

    type: AgentType = AgentType.VEHICLE
    position: tuple[float, float] = (20.0, 0.0)
    velocity: tuple[float, float] = (8.0, 0.0)
    size: tuple[float, float, float] | None = None
    valid: tuple[int, int] | None = None
    heading: float | None = None
    id: str | None = None


def _road_map() -> RoadMap:
    x0, x1 = -60.0, 260.0
    xs = np.linspace(x0, x1, 33)

    def line(y: float, reverse: bool = False) -> np.ndarray:
        pts = np.stack([xs, np.full_like(xs, y)], axis=1)
        return pts[::-1] if reverse else pts

    lanes = Polylines.from_list(
        [line(0.0), line(3.5), line(-3.5, reverse=True)],
        ["lane0", "lane1", "lane2"],
        [LaneType.SURFACE_STREET] * 3,
        "map.lanes",
    )
    road_lines = Polylines.from_list(
        [line(1.75), line(-1.75)],
        ["rl_white", "rl_yellow"],
        [RoadLineType.BROKEN_SINGLE_WHITE, RoadLineType.SOLID_DOUBLE_YELLOW],
        "map.road_lines",
    )
    edges = Polylines.from_list(
        [line(5.25), line(-5.25)], ["edge_n", "edge_s"], [RoadEdgeType.BOUNDARY] * 2, "map.road_edges"
    )
    crosswalk = np.array([[60.0, -5.25], [64.0, -5.25], [64.0, 5.25], [60.0, 5.25]])
    areas = Polylines.from_list([crosswalk], ["cw0"], [AreaType.CROSSWALK], "map.areas")
    return RoadMap(
        lanes=lanes,
        lane_width=np.full(3, 3.5),
        lane_speed_limit=np.full(3, 13.4),
        lane_successors=np.zeros((0, 2)),
        lane_neighbors=np.array([[0, 1, 0], [1, 0, 1]]),
        lane_outlines=Polylines.empty("map.lane_outlines"),
        road_lines=road_lines,
        road_edges=edges,
        areas=areas,
        stop_signs=np.zeros((0, 2)),
    )


def _lights(num_frames: int) -> TrafficLights:
    state = np.full((1, num_frames), int(LightState.GO), dtype=np.int8)
    half = num_frames // 2
    state[0, half : half + 10] = LightState.CAUTION
    state[0, half + 10 :] = LightState.STOP
    return TrafficLights(("tl0",), np.array([0]), np.array([[58.0, 0.0]]), state)


def _tracks(
    specs: Sequence[AgentSpec], num_frames: int, current_index: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """position [N,T,2], heading [N,T], velocity [N,T,2], size [N,3], valid [N,T] for `specs`."""
    t = (np.arange(num_frames) - current_index) * DT  # seconds relative to current_index
    n = len(specs)
    pos, heading = np.zeros((n, num_frames, 2)), np.zeros((n, num_frames))
    vel, size, valid = np.zeros((n, num_frames, 2)), np.zeros((n, 3)), np.zeros((n, num_frames), dtype=bool)
    for i, spec in enumerate(specs):
        v = np.asarray(spec.velocity, dtype=np.float64)
        first, last = spec.valid if spec.valid is not None else (0, num_frames - 1)
        valid[i, first : last + 1] = True
        pos[i] = np.asarray(spec.position) + t[:, None] * v
        vel[i] = v
        yaw = spec.heading if spec.heading is not None else (float(np.arctan2(v[1], v[0])) if v.any() else 0.0)
        heading[i] = yaw
        size[i] = spec.size if spec.size is not None else DEFAULT_SIZE.get(spec.type, DEFAULT_SIZE[AgentType.OTHER])
    pos[~valid], heading[~valid], vel[~valid] = 0.0, 0.0, 0.0
    return pos, heading, vel, size, valid


def make_scenario(
    agents: Sequence[AgentSpec] | None = None,
    *,
    scenario_id: str = "straight-0",
    num_frames: int = 91,
    current_index: int = 10,
    sdc_speed: float = 10.0,
    objects_of_interest: Sequence[int] = (),
    source: str = "synthetic",
    metadata: dict[str, str] | None = None,
    traffic_light: bool = True,
) -> Scenario:
    """A straight-road Scenario (module docstring); `agents` default: a lead car and a pedestrian.

    objects_of_interest: agent indices (0 = SDC, i + 1 = `agents[i]`).
    """
    if agents is None:
        agents = [
            AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0)),
            AgentSpec(AgentType.PEDESTRIAN, (62.0, -6.0), (0.0, 1.2)),
        ]
    specs = [AgentSpec(AgentType.VEHICLE, (0.0, 0.0), (sdc_speed, 0.0), size=(5.29, 2.33, 2.33), id="sdc"), *agents]
    pos, heading, vel, size, valid = _tracks(specs, num_frames, current_index)
    ids = tuple(spec.id or f"a{i}" for i, spec in enumerate(specs))
    agent_arrays = Agents(
        ids=ids,
        type=np.array([int(spec.type) for spec in specs]),
        position=pos,
        heading=heading,
        velocity=vel,
        size=size,
        valid=valid,
    )
    lights = _lights(num_frames) if traffic_light else TrafficLights.empty(num_frames)
    return Scenario(
        id=scenario_id,
        source=source,
        agents=agent_arrays,
        sdc_index=0,
        current_index=current_index,
        map=_road_map(),
        traffic_lights=lights,
        route=pos[0][valid[0]],
        objects_of_interest=tuple(objects_of_interest),
        metadata=metadata or {},
    )
