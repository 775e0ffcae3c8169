"""On-ramp merge family: a ramp joins a multi-lane road through a parallel acceleration lane.

Ramp vehicles must change into the rightmost lane before the acceleration lane ends (a mandatory
MOBIL change with the safety criterion, i.e. gap acceptance); if no gap comes they stop at its end
and wait. Main-road traffic follows, changes lanes and is cut in on. Geometry: a cubic-Bezier ramp
(110-150 m, joining at 10-14 degrees), a 120-220 m acceleration lane, a 60 m taper. Draws from the
generator given; never simulates.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.families.common import corridor_length, draw_lane_width
from alignadv.scenario.synth.families.corridor import CorridorSpec, build_corridor, straight_ref
from alignadv.scenario.synth.network import LaneChange, MapLane, Network, Placement, Route, Source
from alignadv.scenario.synth.paths import GRID_M, Lane, connector, corridor_lane, line, offset
from alignadv.scenario.types import LaneType, RoadEdgeType, RoadLineType

TAPER_M: float = 60.0
"""Metres over which the acceleration lane's edge tapers into the main road."""
LEAD_S: float = 5.0
"""Seconds of driving between the SDC's start and the merge point (it reaches it near current_index)."""


def _ramp(net: Network, rng: np.random.Generator, spec: CorridorSpec, u_join: float, u_end: float, right: int) -> int:
    """Ramp lane + acceleration lane, their route, mandatory lane change, source; returns the route."""
    w, n = spec.width, spec.lanes_fwd
    lat = -(0.5 * spec.median + (n + 0.5) * w)
    ref = spec.ref
    i0, i1 = round(u_join / GRID_M), round(u_end / GRID_M)
    acc = corridor_lane(ref[i0 : i1 + 1], lat, u0=u_join)
    run_x, off = float(rng.uniform(110.0, 150.0)), float(rng.uniform(22.0, 32.0))
    p0 = np.array([u_join - run_x, lat - off])
    curve = connector(p0, float(np.arctan2(off, run_x)) * 1.6, acc.points[0], 0.0)
    ramp = Lane.from_points(curve, u0=0.0)
    ramp = Lane(ramp.points, ramp.stations - ramp.stations[-1] + u_join)
    li_r = net.add_lane(MapLane("ramp0", ramp, w, spec.limit, spec.lane_type))
    li_a = net.add_lane(MapLane("ramp1", acc, w, spec.limit, spec.lane_type))
    main_lane = net.routes[right].lanes[0]
    net.successors += [(li_r, li_a), (li_a, main_lane)]
    net.neighbors += [(li_a, main_lane, 0), (main_lane, li_a, 1)]
    r = net.add_route(Route((li_r, li_a), "ramp", end_u=u_end - 2.0))
    net.lane_changes.append(LaneChange(r, right, u_join + 5.0, u_end - 5.0, d0=-w, mandatory=True))
    src = net.add_source(Source((r,), (1.0,), float(rng.uniform(0.08, 0.25)), truck_share=0.05))
    net.placements.append(Placement((r,), (1.0,), ramp.u0 + 5.0, u_join - 10.0, src))
    edge = offset(curve, -0.5 * w), offset(curve, 0.5 * w)
    net.road_edges += [(edge[0], RoadEdgeType.BOUNDARY), (edge[1][: int(0.8 * len(curve))], RoadEdgeType.BOUNDARY)]
    outer = lat - 0.5 * w
    main_edge = -(0.5 * spec.median + n * w)
    net.road_edges += [
        (line((u_join, outer), (u_end, outer)), RoadEdgeType.BOUNDARY),
        (line((u_end, outer), (u_end + TAPER_M, main_edge)), RoadEdgeType.BOUNDARY),
    ]
    net.road_lines.append((line((u_join, lat + 0.5 * w), (u_end, lat + 0.5 * w)), RoadLineType.BROKEN_SINGLE_WHITE))
    return r


def build(rng: np.random.Generator) -> Network:
    """A road with 2-3 lanes per direction and an on-ramp on the forward side."""
    limit = float(rng.uniform(12.0, 27.0))
    freeway = limit > 20.0
    u_join = float(rng.uniform(170.0, 230.0))
    acc_len = float(rng.uniform(120.0, 220.0))
    length = max(corridor_length(limit), u_join + acc_len + TAPER_M + 150.0)
    lanes = int(rng.integers(2, 4))
    spec = CorridorSpec(
        ref=straight_ref(length), lanes_fwd=lanes, lanes_bwd=lanes, width=draw_lane_width(rng, freeway),
        limit=limit, rate=float(rng.uniform(0.15, 0.35)),
        lane_type=LaneType.FREEWAY if freeway else LaneType.SURFACE_STREET,
        median=float(rng.uniform(3.0, 10.0)) if freeway else 0.0, truck_share=float(rng.uniform(0.05, 0.15)),
    )  # fmt: skip
    net = Network(family="merge")
    fwd, _ = build_corridor(net, rng, spec)
    # drop the main road's right edge alongside the acceleration lane (the ramp edges replace it)
    net.road_edges = [e for e in net.road_edges if not (e[1] == RoadEdgeType.BOUNDARY and e[0][0, 1] < 0.0)]
    main_edge = -(0.5 * spec.median + lanes * spec.width)
    tail = u_join + acc_len + TAPER_M
    net.road_edges += [
        (line((0.0, main_edge), (u_join, main_edge)), RoadEdgeType.BOUNDARY),
        (line((tail, main_edge), (length, main_edge)), RoadEdgeType.BOUNDARY),
    ]
    ramp = _ramp(net, rng, spec, u_join, u_join + acc_len, fwd[-1])
    lead = limit * LEAD_S
    u0_ramp = net.route_u_range(ramp)[0]
    net.sdc_choices += [
        (ramp, max(u0_ramp + 5.0, u_join - lead - float(rng.uniform(0.0, 30.0))), 0.45),
        (fwd[-1], max(20.0, u_join - lead - float(rng.uniform(-20.0, 40.0))), 0.35),
        (fwd[0], max(20.0, u_join - lead - float(rng.uniform(-20.0, 40.0))), 0.20),
    ]
    net.metadata.update({
        "road_type": "freeway" if freeway else "urban", "lanes_per_direction": str(lanes),
        "speed_limit_mps": f"{limit:.1f}", "acceleration_lane_m": f"{acc_len:.0f}",
    })  # fmt: skip
    return net
