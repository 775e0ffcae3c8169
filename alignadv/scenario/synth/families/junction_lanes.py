"""Lanes, connectors and vehicle routes of an at-grade junction (`junction.JunctionSpec`).

Each arm gets its inbound and outbound lanes (from the arm's end to its stop line and back), lane and
centre lines; each movement a connector from an inbound lane's stop line to an outbound lane's start:
a circular arc tangent to both lane lines with a short straight at each end (`paths.arc_connector`),
so turns are as tight as the junction is (5-15 m radius at urban corners). Lane use: one lane carries
every movement; on wider approaches the inner lane turns left (and goes straight), the outer lane turns
right (and goes straight), the middle lanes go straight; a turn enters the exit's inner (left) or
outer (right) lane, and the map also links it to the exit's other lanes (map-only connectors, as in
real junction maps). Builds into a `Network`; never simulates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from alignadv.scenario.synth.families.junction import MIN_TURN_RADIUS_M, JunctionSpec, movement, normal, unit
from alignadv.scenario.synth.network import MapLane, Network, Placement, Route, Source
from alignadv.scenario.synth.paths import Lane, arc_connector, line, u_turn
from alignadv.scenario.types import RoadLineType

RANK = {"straight": 3.0, "right": 2.0, "left": 1.0}
"""Conflict priority by movement on equal-priority approaches: straight, then right, then left
(a permissive left turn yields to oncoming traffic)."""
TURN_SHARE = {"left": 0.25, "straight": 0.5, "right": 0.25}
"""Turning movement shares at an urban junction (typical counts: 15-30 % left, 15-30 % right)."""


@dataclass
class ArmLanes:
    """Map-lane indices of one arm: inbound[j], outbound[j] (inner first)."""

    inbound: list[int]
    outbound: list[int]


def add_arm_lanes(net: Network, spec: JunctionSpec) -> list[ArmLanes]:
    """Inbound and outbound lanes of every arm, plus their centre and lane lines."""
    arms = []
    for k, th in enumerate(spec.arms):
        e, n = unit(th), normal(th)
        r0, r1 = spec.r_stop[k], spec.arm_length
        inb, outb = [], []
        for j in range(spec.lanes[k]):
            lat = spec.lateral(j)
            pin = line(tuple(r1 * e + lat * n), tuple(r0 * e + lat * n))
            pout = line(tuple(r0 * e - lat * n), tuple(r1 * e - lat * n))
            inb.append(net.add_lane(MapLane(f"a{k}in{j}", Lane.from_points(pin), spec.width, spec.limit)))
            outb.append(net.add_lane(MapLane(f"a{k}out{j}", Lane.from_points(pout), spec.width, spec.limit)))
        for j in range(spec.lanes[k] - 1):
            net.neighbors += [(inb[j], inb[j + 1], 1), (inb[j + 1], inb[j], 0),
                              (outb[j], outb[j + 1], 1), (outb[j + 1], outb[j], 0)]  # fmt: skip
            for sign in (1.0, -1.0):
                lat = sign * (j + 1) * spec.width
                net.road_lines.append((line(tuple(r0 * e + lat * n), tuple(r1 * e + lat * n)),
                                       RoadLineType.BROKEN_SINGLE_WHITE))  # fmt: skip
        net.road_lines.append((line(tuple(r0 * e), tuple(r1 * e)), RoadLineType.SOLID_DOUBLE_YELLOW))
        arms.append(ArmLanes(inb, outb))
    return arms


def add_connector(net: Network, spec: JunctionSpec, k_from: int, j_from: int, k_to: int, j_to: int,
                  arms: list[ArmLanes], driven: bool = True) -> int:  # fmt: skip
    """Connector lane from inbound (k_from, j_from) to outbound (k_to, j_to); returns its lane index.
    `driven=False`: a map-only connector (no route uses it, so it takes no part in conflict zones)."""
    p0, h0 = spec.stop_pose(k_from, j_from)
    p1, h1 = spec.exit_pose(k_to, j_to)
    pts = arc_connector(p0, h0, p1, h1)
    li = net.add_lane(
        MapLane(f"a{k_from}l{j_from}to{k_to}l{j_to}", Lane.from_points(pts), spec.width, spec.limit, junction=driven)
    )
    net.successors += [(arms[k_from].inbound[j_from], li), (li, arms[k_to].outbound[j_to])]
    return li


def add_vehicle_route(net: Network, arms: list[ArmLanes], k_from: int, j_from: int, conn: int, k_to: int, j_to: int,
                      kind: str, rank: float, signal: int = -1, stop_sign: bool = False) -> int:  # fmt: skip
    """Route inbound -> connector -> outbound with its stop line at the inbound lane's end."""
    inbound = arms[k_from].inbound[j_from]
    stop_u = float(net.lanes[inbound].lane.u1)
    return net.add_route(Route((inbound, conn, arms[k_to].outbound[j_to]), kind, rank=rank, signal=signal,
                               stop_sign=stop_sign, stop_u=stop_u))  # fmt: skip


def lane_movements(lanes: int, j: int, available: set[str]) -> tuple[str, ...]:
    """Movements inbound lane j (0 = inner) of an approach with `lanes` lanes carries, among those the
    junction offers from that arm (`available`); a lane whose usual movements all are missing (the
    minor arm of a T) takes every available one."""
    if lanes == 1:
        wanted: tuple[str, ...] = ("left", "straight", "right")
    elif j == 0:
        wanted = ("left", "straight")
    elif j == lanes - 1:
        wanted = ("straight", "right")
    else:
        wanted = ("straight",)
    got = tuple(m for m in wanted if m in available)
    return got or tuple(m for m in ("left", "straight", "right") if m in available)


def exit_lane(spec: JunctionSpec, j: int, k_to: int, kind: str) -> int:
    """Outbound lane of arm k_to a movement from inbound lane j ends in (left -> inner, right -> outer,
    straight -> the same lane where it exists)."""
    lanes = spec.lanes[k_to]
    return 0 if kind == "left" else (lanes - 1 if kind == "right" else min(j, lanes - 1))


def add_movements(
    net: Network, spec: JunctionSpec, arms: list[ArmLanes], signal_of: dict[tuple[int, int], int],
    stop_sign: set[int], rank_bonus: dict[int, float], rate: float, truck_share: float,
) -> dict[int, list[int]]:  # fmt: skip
    """Connectors, routes, sources and placements for every (arm, lane, movement); routes by arm."""
    by_arm: dict[int, list[int]] = {}
    exits: dict[tuple[int, int], int] = {}
    for k in range(len(spec.arms)):
        targets = {movement(spec, k, m): m for m in range(len(spec.arms)) if m != k}
        for j in range(spec.lanes[k]):
            routes, weights = [], []
            for kind in lane_movements(spec.lanes[k], j, set(targets)):
                m = targets[kind]
                jt = exit_lane(spec, j, m, kind)
                conn = add_connector(net, spec, k, j, m, jt, arms)
                r = add_vehicle_route(net, arms, k, j, conn, m, jt, kind, RANK[kind] + rank_bonus.get(k, 0.0),
                                      signal_of.get((k, j), -1), k in stop_sign)  # fmt: skip
                routes.append(r)
                weights.append(TURN_SHARE[kind])
                exits.setdefault((m, jt), r)
                if kind != "straight":  # the map also links the turn to the exit's other lanes
                    for other in range(spec.lanes[m]):
                        if other != jt:
                            add_connector(net, spec, k, j, m, other, arms, driven=False)
            src = net.add_source(Source(tuple(routes), tuple(weights), rate, truck_share=truck_share))
            stop = net.routes[routes[0]].stop_u
            net.placements.append(Placement(tuple(routes), tuple(weights), 5.0, stop - 1.0, src))
            by_arm.setdefault(k, []).extend(routes)
    for (m, jt), r in sorted(exits.items()):  # initial traffic already past the junction (kinds as source 0)
        u_exit = net.lane_offset_in_route(r, arms[m].outbound[jt])
        net.placements.append(Placement((r,), (1.0,), u_exit + 8.0, net.route_u_range(r)[1] - 10.0, 0))
    return by_arm


def add_u_turns(net: Network, rng: np.random.Generator, spec: JunctionSpec, arms: list[ArmLanes], share: float) -> None:
    """Map-only U-turn connectors (as junction maps have them; no synthesised driver takes them): with
    probability `share` per arm, from its inner inbound lane to its outer outbound lane, radius at
    least MIN_TURN_RADIUS_M (a keyhole loop into the junction where the lanes lie closer)."""
    for k in range(len(spec.arms)):
        if rng.random() >= share:
            continue
        jt = spec.lanes[k] - 1
        p0, h0 = spec.stop_pose(k, 0)
        lateral = (jt + 1) * spec.width
        pts = u_turn(p0, h0, lateral, max(0.5 * lateral, MIN_TURN_RADIUS_M))
        li = net.add_lane(MapLane(f"a{k}uturn", Lane.from_points(pts), spec.width, spec.limit))
        net.successors += [(arms[k].inbound[0], li), (li, arms[k].outbound[jt])]
