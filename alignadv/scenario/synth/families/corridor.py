"""Multi-lane two-way corridor along a reference line: the base of the straight, curved and merge families.

Right-hand traffic: forward lanes lie right of the reference (centre) line, backward lanes left of
it and run the other way. Same-direction lanes share stations, so MOBIL changes between them keep
`u`. Optional curb parking (a 2.4 m parking lane with parked cars) and sidewalk pedestrians for
urban streets; a median with MEDIAN edges for freeways. Builds into a `Network`; never simulates.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.families.parking import add_parking_lot
from alignadv.scenario.synth.network import LaneChange, MapLane, Network, Placement, Route, Source
from alignadv.scenario.synth.paths import GRID_M, Lane, corridor_lane, cumulative_length, headings, offset
from alignadv.scenario.types import LaneType, RoadEdgeType, RoadLineType

PARKING_LANE_M: float = 2.4
"""Metres: width of a curb parking lane (US practice 2.1-2.7 m)."""
SIDEWALK_OFFSET_M: float = 2.0
"""Metres beyond the road edge at which sidewalk pedestrians walk."""


@dataclass(frozen=True)
class CorridorSpec:
    """Cross-section and demand of a corridor. Lengths in metres, speeds m/s, rates agents/s/lane;
    lots: off-street parking lots along straight stretches (`parking.py`)."""

    ref: NDArray[np.float64]
    lanes_fwd: int
    lanes_bwd: int
    width: float
    limit: float
    rate: float
    lane_type: LaneType = LaneType.SURFACE_STREET
    median: float = 0.0
    parking: bool = False
    parking_occupancy: float = 0.0
    pedestrian_rate: float = 0.0
    truck_share: float = 0.05
    cyclist_share: float = 0.0
    prefix: str = "c"
    lots: int = 0
    lot_occupancy: float = 0.0
    skip_sources: tuple[int, ...] = field(default_factory=tuple)


def _lane_offsets(spec: CorridorSpec, n: int) -> list[float]:
    """Lateral offsets (m, negative = right of travel) of a direction's lane centres, inner first."""
    return [-(0.5 * spec.median + (j + 0.5) * spec.width) for j in range(n)]


def _direction(net: Network, spec: CorridorSpec, ref: NDArray[np.float64], n: int, tag: str) -> list[int]:
    """Add one direction's lanes, routes, lane changes, sources and placements; returns route indices."""
    lanes, routes = [], []
    for j, lat in enumerate(_lane_offsets(spec, n)):
        lane = corridor_lane(ref, lat)
        lanes.append(net.add_lane(MapLane(f"{spec.prefix}{tag}{j}", lane, spec.width, spec.limit, spec.lane_type)))
        routes.append(net.add_route(Route((lanes[-1],), "lane")))
    for j in range(n - 1):
        net.neighbors += [(lanes[j], lanes[j + 1], 1), (lanes[j + 1], lanes[j], 0)]
        u_lo, u_hi = 20.0, float(cumulative_length(ref)[-1]) - 40.0
        net.lane_changes += [
            LaneChange(routes[j], routes[j + 1], u_lo, u_hi, d0=spec.width),
            LaneChange(routes[j + 1], routes[j], u_lo, u_hi, d0=-spec.width),
        ]
    for j, r in enumerate(routes):
        outer = j == n - 1
        src = net.add_source(Source((r,), (1.0,), spec.rate, truck_share=spec.truck_share * (1.5 if outer else 0.5),
                                    cyclist_share=spec.cyclist_share if outer else 0.0))  # fmt: skip
        u0, u1 = net.route_u_range(r)
        net.placements.append(Placement((r,), (1.0,), u0 + 5.0, u1 - 10.0, src))
    return routes


def _edges_and_lines(net: Network, spec: CorridorSpec, ref: NDArray[np.float64]) -> float:
    """Road lines and edges of the cross-section; returns the edge offset (m) from the centre line."""
    half_m = 0.5 * spec.median
    for j in range(1, spec.lanes_fwd):
        net.road_lines.append((offset(ref, -(half_m + j * spec.width)), RoadLineType.BROKEN_SINGLE_WHITE))
    for j in range(1, spec.lanes_bwd):
        net.road_lines.append((offset(ref, half_m + j * spec.width), RoadLineType.BROKEN_SINGLE_WHITE))
    if spec.median > 0.0:
        net.road_edges += [(offset(ref, -half_m), RoadEdgeType.MEDIAN), (offset(ref, half_m), RoadEdgeType.MEDIAN)]
    elif spec.lanes_bwd:
        net.road_lines.append((ref.copy(), RoadLineType.SOLID_DOUBLE_YELLOW))
    park = PARKING_LANE_M if spec.parking else 0.0
    right = half_m + spec.lanes_fwd * spec.width + park
    left = half_m + spec.lanes_bwd * spec.width + park if spec.lanes_bwd else half_m
    net.road_edges += [(offset(ref, -right), RoadEdgeType.BOUNDARY), (offset(ref, left), RoadEdgeType.BOUNDARY)]
    return right


def _parking(
    net: Network, rng: np.random.Generator, spec: CorridorSpec, ref: NDArray[np.float64], side: float, n: int
) -> None:
    """Parked cars in the curb lane on one side (side = -1 right, +1 left of the reference)."""
    lateral = side * (0.5 * spec.median + n * spec.width + 0.5 * PARKING_LANE_M)
    s = cumulative_length(ref)
    h = headings(ref)
    station = 15.0 + rng.uniform(0.0, 6.0)
    while station < s[-1] - 15.0:
        if rng.random() < spec.parking_occupancy:
            k = int(np.searchsorted(s, station))
            normal = np.array([-np.sin(h[k]), np.cos(h[k])])
            net.parking.append((ref[k] + lateral * normal, float(h[k] + (0.0 if side < 0 else np.pi))))
        station += 6.2 + rng.uniform(0.0, 2.5)


def _sidewalks(net: Network, spec: CorridorSpec, ref: NDArray[np.float64], edge: float) -> None:
    """Two walking directions on each sidewalk (not exported as map lanes: ids start with 'walk')."""
    for side in (-1.0, 1.0):
        for k, direction in enumerate((1, -1)):
            lat = side * (edge + SIDEWALK_OFFSET_M + 1.2 * k)
            pts = offset(ref, lat)[::direction]
            lane = Lane.from_points(pts)
            li = net.add_lane(MapLane(f"walk{spec.prefix}{int(side)}{k}", lane, 1.5, 1.5, LaneType.UNKNOWN))
            r = net.add_route(Route((li,), "walk", pedestrian=True))
            src = net.add_source(Source((r,), (1.0,), spec.pedestrian_rate, pedestrian=True))
            net.placements.append(Placement((r,), (1.0,), lane.u0 + 2.0, lane.u1 - 2.0, src))


def build_corridor(net: Network, rng: np.random.Generator, spec: CorridorSpec) -> tuple[list[int], list[int]]:
    """Add the corridor to `net`; returns (forward route indices, backward route indices), inner first."""
    ref = spec.ref
    fwd = _direction(net, spec, ref, spec.lanes_fwd, "f")
    bwd = _direction(net, spec, ref[::-1].copy(), spec.lanes_bwd, "b") if spec.lanes_bwd else []
    edge = _edges_and_lines(net, spec, ref)
    if spec.parking:
        _parking(net, rng, spec, ref, -1.0, spec.lanes_fwd)
        if spec.lanes_bwd:
            _parking(net, rng, spec, ref, 1.0, spec.lanes_bwd)
    if spec.pedestrian_rate > 0.0:
        _sidewalks(net, spec, ref, edge)
    for _ in range(spec.lots):
        _lot(net, rng, spec, ref, edge)
    return fwd, bwd


def _lot(net: Network, rng: np.random.Generator, spec: CorridorSpec, ref: NDArray[np.float64], edge: float) -> None:
    """One parking lot beside a straight stretch (skipped where the road curves)."""
    s = cumulative_length(ref)
    start, length = float(rng.uniform(20.0, 260.0)), float(rng.uniform(25.0, 70.0))
    k0, k1 = int(np.searchsorted(s, start)), int(np.searchsorted(s, start + length))
    if k1 >= len(ref) - 1:
        return
    h = headings(ref)
    if np.ptp(np.unwrap(h[k0 : k1 + 1])) > 0.02:
        return
    side = float(rng.choice([-1.0, 1.0]))
    along, normal = np.array([np.cos(h[k0]), np.sin(h[k0])]), np.array([-np.sin(h[k0]), np.cos(h[k0])])
    add_parking_lot(net, rng, ref[k0] + side * edge * normal, along, side * normal, length, 6.0, spec.lot_occupancy)


def straight_ref(length: float) -> NDArray[np.float64]:
    """A straight reference line along +x from the origin, float64[K, 2] every GRID_M metres."""
    n = int(np.ceil(length / GRID_M)) + 1
    return np.stack([np.arange(n) * GRID_M, np.zeros(n)], axis=1)
