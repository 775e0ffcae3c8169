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

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.families.junction import MIN_TURN_RADIUS_M, JunctionSpec, movement, normal, unit
from alignadv.scenario.synth.families.slip_lanes import Slip
from alignadv.scenario.synth.network import MapLane, Network, Placement, Route, Source
from alignadv.scenario.synth.paths import Lane, arc_connector, line, u_turn
from alignadv.scenario.types import RoadLineType

RANK = {"straight": 3.0, "right": 2.0, "left": 1.0}
"""Conflict priority by movement on equal-priority approaches: straight, then right, then left
(a permissive left turn yields to oncoming traffic)."""
SLIP_RANK: float = 0.5
"""Priority of a slip lane's drivers: below every movement (they yield where the slip lane merges)."""
U_TURN_RANK: float = 0.5
"""Priority of a U-turn: below every movement (it yields to all traffic crossing its loop)."""
TURN_SHARE = {"left": 0.25, "straight": 0.5, "right": 0.25}
"""Turning movement shares at an urban junction (typical counts: 15-30 % left, 15-30 % right)."""


@dataclass
class ArmLanes:
    """Map-lane indices of one arm: inbound[j] (ending at the stop line), outbound[j] (starting at the
    junction), inner first. Where a slip lane leaves or joins the outer lane, that lane is split:
    upstream[j] runs from the arm's end to the slip's start (then inbound[j] to the stop line);
    downstream[j] from the slip's join to the arm's end (outbound[j] before it is the merge area)."""

    inbound: list[int]
    outbound: list[int]
    upstream: dict[int, int] = field(default_factory=dict)
    downstream: dict[int, int] = field(default_factory=dict)

    def approach(self, j: int) -> tuple[int, ...]:
        """The lanes a route from inbound lane j drives up to the stop line."""
        return (self.upstream[j], self.inbound[j]) if j in self.upstream else (self.inbound[j],)

    def departure(self, j: int) -> tuple[int, ...]:
        """The lanes a route into outbound lane j drives after the junction."""
        return (self.outbound[j], self.downstream[j]) if j in self.downstream else (self.outbound[j],)


def _split_lane(net: Network, name: str, pts: NDArray[np.float64], at: float | None, spec: JunctionSpec,
                junction_first: bool) -> tuple[int, int | None]:  # fmt: skip
    """A lane along `pts`, split `at` metres from its start into two lanes (first, second); no split: (lane, None).
    junction_first: the first part is a junction lane (a slip lane's merge area)."""
    lane = Lane.from_points(pts)
    if at is None:
        return net.add_lane(MapLane(name, lane, spec.width, spec.limit)), None
    cut = int(np.searchsorted(lane.stations, at))
    a = net.add_lane(MapLane(name, Lane.from_points(lane.points[: cut + 1]), spec.width, spec.limit,
                             junction=junction_first))  # fmt: skip
    b = net.add_lane(MapLane(f"{name}b", Lane.from_points(lane.points[cut:]), spec.width, spec.limit))
    net.successors.append((a, b))
    return a, b


def add_arm_lanes(net: Network, spec: JunctionSpec, slips: dict[int, Slip] | None = None) -> list[ArmLanes]:
    """Inbound and outbound lanes of every arm, plus their centre and lane lines; the outer lanes are
    split where a slip lane (by approach arm) leaves or joins them."""
    slips = slips or {}
    depart = {k: s.depart_m for k, s in slips.items()}
    join = {s.k2: s.join_m for s in slips.values()}
    arms = []
    for k, th in enumerate(spec.arms):
        e, n = unit(th), normal(th)
        r0, r1 = spec.r_stop[k], spec.arm_length
        inb, outb, up, down = [], [], {}, {}
        outer = spec.lanes[k] - 1
        for j in range(spec.lanes[k]):
            lat = spec.lateral(j)
            pin = line(tuple(r1 * e + lat * n), tuple(r0 * e + lat * n))
            pout = line(tuple(r0 * e - lat * n), tuple(r1 * e - lat * n))
            cut_in = r1 - r0 - depart[k] if j == outer and k in depart else None
            first, second = _split_lane(net, f"a{k}in{j}", pin, cut_in, spec, junction_first=False)
            if second is None:
                inb.append(first)
            else:
                up[j] = first
                inb.append(second)
            first, second = _split_lane(net, f"a{k}out{j}", pout, join.get(k) if j == outer else None, spec,
                                        junction_first=True)  # fmt: skip
            outb.append(first)
            if second is not None:
                down[j] = second
        for j in range(spec.lanes[k] - 1):
            net.neighbors += [(inb[j], inb[j + 1], 1), (inb[j + 1], inb[j], 0),
                              (outb[j], outb[j + 1], 1), (outb[j + 1], outb[j], 0)]  # fmt: skip
            for sign in (1.0, -1.0):
                lat = sign * (j + 1) * spec.width
                net.road_lines.append((line(tuple(r0 * e + lat * n), tuple(r1 * e + lat * n)),
                                       RoadLineType.BROKEN_SINGLE_WHITE))  # fmt: skip
        net.road_lines.append((line(tuple(r0 * e), tuple(r1 * e)), RoadLineType.SOLID_DOUBLE_YELLOW))
        arms.append(ArmLanes(inb, outb, up, down))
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


def _length(net: Network, lanes: tuple[int, ...]) -> float:
    return float(sum(net.lanes[i].lane.u1 - net.lanes[i].lane.u0 for i in lanes))


def add_vehicle_route(net: Network, arms: list[ArmLanes], k_from: int, j_from: int, conn: int, k_to: int, j_to: int,
                      kind: str, rank: float, signal: int = -1, stop_sign: bool = False) -> int:  # fmt: skip
    """Route inbound -> connector -> outbound with its stop line at the inbound lane's end."""
    before = arms[k_from].approach(j_from)
    return net.add_route(Route((*before, conn, *arms[k_to].departure(j_to)), kind, rank=rank, signal=signal,
                               stop_sign=stop_sign, stop_u=_length(net, before)))  # fmt: skip


def add_slip_route(net: Network, spec: JunctionSpec, arms: list[ArmLanes], slip: Slip, rank: float) -> int:
    """The slip lane as a map lane and the route upstream -> slip -> downstream (no signal, no stop line:
    its drivers yield where it merges)."""
    jo, jt = spec.lanes[slip.k] - 1, spec.lanes[slip.k2] - 1
    up, down = arms[slip.k].upstream[jo], arms[slip.k2].downstream[jt]
    li = net.add_lane(MapLane(f"a{slip.k}slip{slip.k2}", Lane.from_points(slip.points), spec.width, spec.limit,
                              junction=True))  # fmt: skip
    net.successors += [(up, li), (li, down)]
    return net.add_route(Route((up, li, down), "right", rank=rank, via="slip_lane"))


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
    slips: dict[int, Slip] | None = None,
) -> dict[int, list[int]]:  # fmt: skip
    """Connectors, routes, sources and placements for every (arm, lane, movement); routes by arm. Where the
    approach has a slip lane (`slips`, by arm), its right turn drives the slip lane (the junction's own
    right-turn connector stays in the map) and yields below every other movement where it merges."""
    slips = slips or {}
    by_arm: dict[int, list[int]] = {}
    exits: dict[tuple[int, int], int] = {}
    for k in range(len(spec.arms)):
        targets = {movement(spec, k, m): m for m in range(len(spec.arms)) if m != k}
        for j in range(spec.lanes[k]):
            routes, weights, slip_route = [], [], -1
            for kind in lane_movements(spec.lanes[k], j, set(targets)):
                m = targets[kind]
                jt = exit_lane(spec, j, m, kind)
                by_slip = kind == "right" and k in slips and slips[k].k2 == m and j == spec.lanes[k] - 1
                conn = add_connector(net, spec, k, j, m, jt, arms, driven=not by_slip)
                if by_slip:
                    r = slip_route = add_slip_route(net, spec, arms, slips[k], SLIP_RANK)
                else:
                    r = add_vehicle_route(net, arms, k, j, conn, m, jt, kind, RANK[kind] + rank_bonus.get(k, 0.0),
                                          signal_of.get((k, j), -1), k in stop_sign)  # fmt: skip
                    exits.setdefault((m, jt), r)
                routes.append(r)
                weights.append(TURN_SHARE[kind])
                if kind != "straight":  # the map also links the turn to the exit's other lanes
                    for other in range(spec.lanes[m]):
                        if other != jt:
                            add_connector(net, spec, k, j, m, other, arms, driven=False)
            src = net.add_source(Source(tuple(routes), tuple(weights), rate, truck_share=truck_share))
            _place_approach(net, arms[k], j, routes, weights, slip_route, src)
            by_arm.setdefault(k, []).extend(routes)
    for (m, jt), r in sorted(exits.items()):  # initial traffic already past the junction (kinds as source 0)
        u_exit = net.lane_offset_in_route(r, arms[m].outbound[jt])
        net.placements.append(Placement((r,), (1.0,), u_exit + 8.0, net.route_u_range(r)[1] - 10.0, 0))
    return by_arm


def _place_approach(net: Network, arm: ArmLanes, j: int, routes: list[int], weights: list[float], slip_route: int,
                    src: int) -> None:  # fmt: skip
    """Initial traffic on inbound lane j: up to the stop line, or where a slip lane leaves it, on every route;
    then on the remaining routes to the stop line and on the slip lane up to its merge."""
    stop = _length(net, arm.approach(j))
    if slip_route < 0:
        net.placements.append(Placement(tuple(routes), tuple(weights), 5.0, stop - 1.0, src))
        return
    split = _length(net, (arm.upstream[j],))
    net.placements.append(Placement(tuple(routes), tuple(weights), 5.0, split - 4.0, src))
    rest = [(r, w) for r, w in zip(routes, weights, strict=True) if r != slip_route]
    if rest:
        net.placements.append(
            Placement(tuple(r for r, _ in rest), tuple(w for _, w in rest), split + 4.0, stop - 1.0, src)
        )
    slip_lane = net.routes[slip_route].lanes[1]
    end = split + _length(net, (slip_lane,)) - 12.0
    net.placements.append(Placement((slip_route,), (1.0,), split + 4.0, end, src))


def add_u_turns(net: Network, rng: np.random.Generator, spec: JunctionSpec, arms: list[ArmLanes], share: float,
                driven: dict[int, int] | None = None) -> dict[int, int]:  # fmt: skip
    """U-turn connectors (as junction maps have them): with probability `share` per arm, from its inner
    inbound lane to its outer outbound lane, radius at least MIN_TURN_RADIUS_M (a keyhole loop into the
    junction where the lanes lie closer). `driven` (arm -> signal head or -1) makes that arm's U-turn a
    junction lane with a route (it yields to everything, `U_TURN_RANK`); returns those routes by arm. Other
    U-turns are map-only."""
    driven = driven or {}
    routes = {}
    for k in range(len(spec.arms)):
        if rng.random() >= share and k not in driven:
            continue
        jt = spec.lanes[k] - 1
        p0, h0 = spec.stop_pose(k, 0)
        lateral = (jt + 1) * spec.width
        pts = u_turn(p0, h0, lateral, max(0.5 * lateral, MIN_TURN_RADIUS_M))
        li = net.add_lane(MapLane(f"a{k}uturn", Lane.from_points(pts), spec.width, spec.limit, junction=k in driven))
        net.successors += [(arms[k].inbound[0], li), (li, arms[k].outbound[jt])]
        if k in driven:
            before = arms[k].approach(0)
            routes[k] = net.add_route(Route((*before, li, *arms[k].departure(jt)), "u_turn", rank=U_TURN_RANK,
                                            signal=driven[k], stop_u=_length(net, before)))  # fmt: skip
    return routes
