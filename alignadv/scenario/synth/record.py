"""Turn a simulated run into a `Scenario`: agents, map, traffic lights, route, metadata.

Like a real log seen from the SDC: an agent is `valid` while it is in the simulation and within
`sensor_range_m` of the SDC; the scene is rotated by a random heading and translated so that the SDC
sits at the origin at `current_index` (`origin` keeps the translation, as for imported logs). Map
polylines are thinned (1 m spacing on curves, 5 m on straights). Never simulates, never writes files.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.agents import KIND_TYPE
from alignadv.scenario.synth.network import Network
from alignadv.scenario.synth.paths import polyline_length, resample
from alignadv.scenario.synth.spawn import Layout
from alignadv.scenario.synth.tables import RouteTables
from alignadv.scenario.synth.traffic import SimLog, poses
from alignadv.scenario.types import Agents, AgentType, Polylines, RoadMap, Scenario, TrafficLights, wrap_angle

F = NDArray[np.float64]


class Frame:
    """The rigid transform canonical -> scenario frame: x' = R (x - c)."""

    def __init__(self, angle: float, centre: F) -> None:
        c, s = np.cos(angle), np.sin(angle)
        self.rot = np.array([[c, -s], [s, c]])
        self.angle, self.centre = float(angle), np.asarray(centre, dtype=np.float64)

    def points(self, p: F) -> F:
        return (np.asarray(p, dtype=np.float64) - self.centre) @ self.rot.T

    def vectors(self, v: F) -> F:
        return np.asarray(v, dtype=np.float64) @ self.rot.T


def _thin(points: F) -> F:
    """Map polyline with 1 m spacing where it curves, 5 m where it is straight (chord = arclength)."""
    if len(points) < 3:
        return points
    chord = float(np.linalg.norm(points[-1] - points[0]))
    bent = polyline_length(points) - chord > 1e-3 * max(chord, 1.0)
    return resample(points, 1.0 if bent else 5.0)


def _polylines(items: list[tuple[F, int]], prefix: str, name: str, frame: Frame) -> Polylines:
    lines = [frame.points(_thin(p) if len(p) > 5 else p) for p, _ in items]
    return Polylines.from_list(lines, [f"{prefix}{k}" for k in range(len(items))], [int(t) for _, t in items], name)


def road_map(net: Network, frame: Frame) -> tuple[RoadMap, NDArray[np.int64]]:
    """The scenario RoadMap and, per network lane, its index in map.lanes (-1: not exported)."""
    keep = [i for i, ln in enumerate(net.lanes) if ln.lane_type >= 0 and not ln.id.startswith("walk")]
    index = np.full(len(net.lanes), -1, dtype=np.int64)
    index[keep] = np.arange(len(keep))
    lanes = Polylines.from_list(
        [frame.points(_thin(net.lanes[i].lane.points)) for i in keep],
        [net.lanes[i].id for i in keep],
        [int(net.lanes[i].lane_type) for i in keep],
        "map.lanes",
    )
    succ = [(index[a], index[b]) for a, b in net.successors if index[a] >= 0 and index[b] >= 0]
    nbrs = [(index[a], index[b], side) for a, b, side in net.neighbors if index[a] >= 0 and index[b] >= 0]
    return RoadMap(
        lanes=lanes,
        lane_width=np.array([net.lanes[i].width for i in keep]),
        lane_speed_limit=np.array([net.lanes[i].speed_limit for i in keep]),
        lane_successors=np.array(succ, dtype=np.int64).reshape(-1, 2),
        lane_neighbors=np.array(nbrs, dtype=np.int64).reshape(-1, 3),
        lane_outlines=Polylines.empty("map.lane_outlines"),
        road_lines=_polylines([(p, int(t)) for p, t in net.road_lines], "line", "map.road_lines", frame),
        road_edges=_polylines([(p, int(t)) for p, t in net.road_edges], "edge", "map.road_edges", frame),
        areas=Polylines.from_list(
            [frame.points(p) for p, _ in net.areas],
            [f"area{k}" for k in range(len(net.areas))],
            [int(t) for _, t in net.areas],
            "map.areas",
        ),
        stop_signs=frame.points(np.array(net.stop_signs).reshape(-1, 2)),
    ), index


def _lights(net: Network, log: SimLog, index: NDArray[np.int64], frame: Frame) -> TrafficLights:
    """One light per signal head on its approach lane, stop point at the lane's end."""
    if not net.heads:
        return TrafficLights.empty(log.active.shape[1])
    lanes = np.array([index[h.lane] for h in net.heads])
    stops = np.array([net.lanes[h.lane].lane.points[-1] for h in net.heads])
    return TrafficLights(
        ids=tuple(f"signal{k}" for k in range(len(net.heads))),
        lane_index=lanes,
        stop_point=frame.points(stops),
        state=log.lights,
    )


def _parked_tracks(net: Network, frames: int) -> tuple[F, F]:
    """Parked cars: position float64[P, 2] and heading float64[P]."""
    if not net.parking:
        return np.zeros((0, 2)), np.zeros(0)
    return np.array([p for p, _ in net.parking]), np.array([h for _, h in net.parking])


def build_scenario(
    scenario_id: str, net: Network, tab: RouteTables, lay: Layout, log: SimLog, parked_size: F,
    rng: np.random.Generator, current_index: int, sensor_range_m: float, metadata: dict[str, str],
) -> Scenario:  # fmt: skip
    """Assemble the Scenario (SDC = agent 0) from a run; `parked_size` is float64[P, 3] metres."""
    frames = log.active.shape[1]
    position, heading, velocity = poses(log, tab, lay.wander)
    sdc_xy = position[0, current_index]
    frame = Frame(rng.uniform(-np.pi, np.pi), sdc_xy)
    p_xy, p_hd = _parked_tracks(net, frames)
    near = np.linalg.norm(position - position[0][None], axis=2) <= sensor_range_m
    valid = log.active & near
    valid[0] = log.active[0]
    p_near = np.linalg.norm(p_xy[:, None, :] - position[0][None], axis=2) <= sensor_range_m  # [P, T]
    moving = np.flatnonzero(valid.any(axis=1))
    parked = np.flatnonzero(p_near.any(axis=1))
    pos = np.concatenate([position[moving], np.repeat(p_xy[parked][:, None], frames, axis=1)])
    hd = np.concatenate([heading[moving], np.repeat(p_hd[parked][:, None], frames, axis=1)])
    vel = np.concatenate([velocity[moving], np.zeros((len(parked), frames, 2))])
    ok = np.concatenate([valid[moving], p_near[parked]])
    pop = lay.pop
    size = np.concatenate([np.stack([pop.length, pop.width, pop.height], axis=1)[moving], parked_size[parked]])
    kind = np.concatenate([KIND_TYPE[pop.kind[moving]], np.full(len(parked), AgentType.VEHICLE, dtype=np.int8)])
    pos = np.where(ok[..., None], frame.points(pos.reshape(-1, 2)).reshape(pos.shape), 0.0)
    vel = np.where(ok[..., None], frame.vectors(vel.reshape(-1, 2)).reshape(vel.shape), 0.0)
    hd = np.where(ok, wrap_angle(hd + frame.angle), 0.0)
    ids = ("ego", *(str(100 + k) for k in moving[1:]), *(str(5000 + k) for k in parked))
    agents = Agents(ids=ids, type=kind, position=pos, heading=hd, velocity=vel, size=size, valid=ok)
    road, index = road_map(net, frame)
    route = pos[0][ok[0]]
    return Scenario(
        id=scenario_id,
        source="synthetic",
        agents=agents,
        sdc_index=0,
        current_index=current_index,
        map=road,
        traffic_lights=_lights(net, log, index, frame),
        route=route,
        origin=frame.vectors(sdc_xy),
        metadata=metadata,
    )
