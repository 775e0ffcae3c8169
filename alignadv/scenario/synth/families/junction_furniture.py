"""Street furniture of an at-grade junction: crosswalks with their walkers, curbs, parking.

Curbs: both curbs of every arm from where its corners end, a curb-return arc (fillet) between
neighbouring arms at whatever angle they meet, a straight curb where two arms form one road (the far
side of a T). Crosswalks lie across an arm between the junction box and its stop line; their
pedestrian routes are junction lanes, so vehicles yield to walkers in the conflict zones. Parking:
curb lanes along the arms and off-street lots beside them, kept clear of every other arm's road.
Builds into a `Network` and never simulates.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.families.junction import (
    STRAIGHT_GAP_RAD,
    JunctionSpec,
    corner_radius,
    normal,
    unit,
)
from alignadv.scenario.synth.families.slip_lanes import Slip, clear_of_slips
from alignadv.scenario.synth.network import MapLane, Network, Placement, Route, Source
from alignadv.scenario.synth.paths import Lane, arc, line
from alignadv.scenario.types import AreaType, LaneType, RoadEdgeType

PEDESTRIAN_RANK: float = 5.0
"""Walkers on a crosswalk have priority over every turning vehicle."""
SIDEWALK_M: float = 4.0
"""Metres a crosswalk route extends beyond the curb on each side (the waiting area)."""
MIN_WAIT_M: float = 2.0
"""Metres of waiting area beyond the curb a crosswalk side needs for walkers to start there."""
LOT_CLEARANCE_M: float = 2.0
"""Metres a parked car in a lot keeps from the curb of every arm (the sidewalk)."""


def add_crosswalk(net: Network, spec: JunctionSpec, k: int, rate: float, signal: int,
                  slips: dict[int, Slip] | None = None) -> None:  # fmt: skip
    """Crosswalk polygon across arm k and two pedestrian routes over it (one per direction). Where a slip
    lane passes the crosswalk's end, that waiting area is cut short of it (walkers wait on the island);
    with too little room left, no walker starts from that side."""
    e, n = unit(spec.arms[k]), normal(spec.arms[k])
    r0, r1 = spec.r_cross[k]
    h = spec.half(k)
    poly = np.array([r0 * e - h * n, r1 * e - h * n, r1 * e + h * n, r0 * e + h * n, r0 * e - h * n])
    net.areas.append((poly, AreaType.CROSSWALK))
    for side, frac in ((1.0, 0.3), (-1.0, 0.7)):
        r = r0 + frac * spec.crosswalk
        start = _sidewalk(spec, slips or {}, r * e, -side * n, h)
        end = _sidewalk(spec, slips or {}, r * e, side * n, h)
        if start < MIN_WAIT_M:
            continue
        pts = line(tuple(r * e - side * (h + start) * n), tuple(r * e + side * (h + end) * n))
        li = net.add_lane(
            MapLane(f"walk{k}{int(side)}", Lane.from_points(pts), 1.5, 1.5, LaneType.UNKNOWN, junction=True)
        )
        ri = net.add_route(
            Route((li,), "walk", rank=PEDESTRIAN_RANK, pedestrian=True, signal=signal, stop_u=start - 0.5)
        )
        src = net.add_source(Source((ri,), (1.0,), rate, pedestrian=True))
        net.placements.append(Placement((ri,), (1.0,), 0.5, start - 1.0, src))


def _sidewalk(spec: JunctionSpec, slips: dict[int, Slip], centre: NDArray[np.float64], out: NDArray[np.float64],
              h: float) -> float:  # fmt: skip
    """Metres a crosswalk route reaches beyond the curb along `out`: SIDEWALK_M, or short of a slip lane."""
    if not slips:
        return SIDEWALK_M
    x = np.arange(0.0, SIDEWALK_M + 0.01, 0.25)
    ok = clear_of_slips(centre + (h + x)[:, None] * out, slips, 0.5 * spec.width + 1.0)
    return SIDEWALK_M if ok.all() else float(max(x[int(np.argmin(ok))] - 0.25, 0.0))


def _fillet(spec: JunctionSpec, k: int, k2: int, gap: float) -> tuple[NDArray[np.float64], float, float]:
    """Curb-return arc between arm k (its +n curb) and k2 (its -n curb) meeting at `gap` rad, and the
    radial metres along each arm where it meets the straight curbs."""
    p = spec.corner_point(k, k2)
    rc = corner_radius(spec, k, k2)
    e1, e2 = unit(spec.arms[k]), unit(spec.arms[k2])
    t = rc / np.tan(0.5 * gap)
    a, b = p + t * e1, p + t * e2
    bis = (e1 + e2) / np.linalg.norm(e1 + e2)
    c = p + rc / np.sin(0.5 * gap) * bis
    a0 = float(np.arctan2(a[1] - c[1], a[0] - c[0]))
    a1 = float(np.arctan2(b[1] - c[1], b[0] - c[0]))
    sweep = float(np.angle(np.exp(1j * (a1 - a0))))
    return arc(tuple(c), rc, a0, a0 + sweep), float(a @ e1), float(b @ e2)


def add_curbs(net: Network, spec: JunctionSpec, slips: dict[int, Slip] | None = None) -> None:
    """Road edges: both curbs of every arm, a curb-return arc at every corner, straight curbs across
    the sides where two arms form one road; a slip lane's outer and island edges, with the arm curbs
    cut where it leaves and joins."""
    slips = slips or {}
    start = {(k, side): 0.0 for k in range(len(spec.arms)) for side in (1.0, -1.0)}
    for k, k2, gap in spec.neighbours():
        if gap < STRAIGHT_GAP_RAD:
            curve, s1, s2 = _fillet(spec, k, k2, gap)
            net.road_edges.append((curve, RoadEdgeType.BOUNDARY))
            start[(k, 1.0)], start[(k2, -1.0)] = s1, s2
        else:
            a = spec.half(k) * normal(spec.arms[k])
            b = -spec.half(k2) * normal(spec.arms[k2])
            if np.linalg.norm(a - b) > 0.05:
                net.road_edges.append((line(tuple(a), tuple(b)), RoadEdgeType.BOUNDARY))
    cuts = {key: cut for slip in slips.values() for key, cut in slip.cuts.items()}
    for slip in slips.values():
        net.road_edges += [(edge, RoadEdgeType.BOUNDARY) for edge in slip.edges]
    for (k, side), s0 in sorted(start.items()):
        e, n, h = unit(spec.arms[k]), normal(spec.arms[k]), spec.half(k)
        lo, hi = cuts.get((k, side), (spec.arm_length, spec.arm_length))
        for r_a, r_b in ((s0, min(lo, spec.arm_length)), (max(hi, s0), spec.arm_length)):
            if r_b - r_a > 0.05:
                curb = line(tuple(r_a * e + side * h * n), tuple(r_b * e + side * h * n))
                net.road_edges.append((curb, RoadEdgeType.BOUNDARY))


def add_parking(net: Network, rng: np.random.Generator, spec: JunctionSpec, occupancy: float) -> None:
    """Parked cars in the curb lanes of every arm, clear of the junction and crosswalks."""
    for k, th in enumerate(spec.arms):
        e, n = unit(th), normal(th)
        lat = spec.lanes[k] * spec.width + 1.2
        for side, heading in ((1.0, th + np.pi), (-1.0, th)):
            r = spec.r_stop[k] + 12.0 + rng.uniform(0.0, 5.0)
            while r < spec.arm_length - 8.0:
                if rng.random() < occupancy:
                    net.parking.append((r * e + side * lat * n, float(heading)))
                r += 6.2 + rng.uniform(0.0, 2.5)


def off_road(spec: JunctionSpec, point: NDArray[np.float64], margin: float) -> bool:
    """Whether `point` lies at least `margin` metres beyond the curbs of every arm (and outside the box)."""
    for k, th in enumerate(spec.arms):
        along, across = float(point @ unit(th)), float(point @ normal(th))
        if along > -spec.half(k) - margin and abs(across) < spec.half(k) + margin:
            return False
    return True


def add_lots(net: Network, rng: np.random.Generator, spec: JunctionSpec, count: int, occupancy: float,
             slips: dict[int, Slip] | None = None) -> None:  # fmt: skip
    """`count` parking lots beside random arms, clear of the junction, of every other arm and of the slip
    lanes (`parking.py`)."""
    from alignadv.scenario.synth.families.parking import add_parking_lot

    for _ in range(count):
        k = int(rng.integers(len(spec.arms)))
        e, n = unit(spec.arms[k]), normal(spec.arms[k])
        side = float(rng.choice([-1.0, 1.0]))
        lo = spec.r_stop[k] + 15.0
        r0 = float(rng.uniform(lo, max(lo, 70.0)))
        length = float(rng.uniform(25.0, 60.0))
        before = len(net.parking)
        add_parking_lot(net, rng, r0 * e + side * spec.half(k) * n, e, side * n, length, 6.0, occupancy)
        mine = net.parking[before:]
        clear = clear_of_slips(np.array([p for p, _ in mine]).reshape(-1, 2), slips or {}, 0.5 * spec.width + 4.0)
        net.parking[before:] = [
            slot for slot, ok in zip(mine, clear, strict=True) if ok and off_road(spec, slot[0], LOT_CLEARANCE_M)
        ]
