"""Shared geometry of at-grade junctions: arms, approach/exit lanes, connectors, crosswalks, curbs.

A junction has arms at polar angles theta_k (canonical frame, centre at the origin). Right-hand
traffic: on arm k inbound lanes lie at +n_k (n_k = e_k rotated +90 degrees), outbound at -n_k, inner
lane first. Connectors are cubic Beziers from an inbound lane's stop line to an outbound lane's start
(`paths.connector`); crosswalks lie across each arm between the junction box and the stop line, and
their pedestrian routes are junction lanes too, so vehicles yield to walkers in the conflict zones.
Builds into a `Network` and never simulates; the families choose arms, movements and control.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.network import MapLane, Network, Placement, Route, Source
from alignadv.scenario.synth.paths import Lane, arc, connector, line
from alignadv.scenario.types import AreaType, LaneType, RoadEdgeType, RoadLineType

RANK = {"straight": 3.0, "right": 2.0, "left": 1.0}
"""Conflict priority by movement on equal-priority approaches: straight, then right, then left
(a permissive left turn yields to oncoming traffic)."""
PEDESTRIAN_RANK: float = 5.0
"""Walkers on a crosswalk have priority over every turning vehicle."""
SIDEWALK_M: float = 4.0
"""Metres a crosswalk route extends beyond the curb on each side (the waiting area)."""


@dataclass(frozen=True)
class JunctionSpec:
    """arms: polar angles (rad); lanes: per direction; width m; limit m/s; arm_length m from centre;
    crosswalk m wide; parking: curb parking lanes on every arm; corner: curb radius m."""

    arms: tuple[float, ...]
    lanes: int
    width: float
    limit: float
    arm_length: float
    crosswalk: float
    parking: bool
    corner: float

    @property
    def half(self) -> float:
        """Metres from the arm axis to its curb."""
        return self.lanes * self.width + (2.4 if self.parking else 0.0)

    @property
    def r_cross(self) -> tuple[float, float]:
        """Radial extent (m) of the crosswalks."""
        r0 = self.half + 0.5
        return r0, r0 + self.crosswalk

    @property
    def r_stop(self) -> float:
        """Radial position (m) of the stop lines, 1 m before the crosswalk."""
        return self.r_cross[1] + 1.0


def _e(theta: float) -> NDArray[np.float64]:
    return np.array([np.cos(theta), np.sin(theta)])


def _n(theta: float) -> NDArray[np.float64]:
    return np.array([-np.sin(theta), np.cos(theta)])


@dataclass
class ArmLanes:
    """Map-lane indices of one arm: inbound[j], outbound[j] (inner first)."""

    inbound: list[int]
    outbound: list[int]


def add_arm_lanes(net: Network, spec: JunctionSpec) -> list[ArmLanes]:
    """Inbound and outbound lanes of every arm, plus their centre and lane lines."""
    arms = []
    for k, th in enumerate(spec.arms):
        e, n = _e(th), _n(th)
        inb, outb = [], []
        for j in range(spec.lanes):
            lat = (j + 0.5) * spec.width
            pin = line(tuple(spec.arm_length * e + lat * n), tuple(spec.r_stop * e + lat * n))
            pout = line(tuple(spec.r_stop * e - lat * n), tuple(spec.arm_length * e - lat * n))
            inb.append(net.add_lane(MapLane(f"a{k}in{j}", Lane.from_points(pin), spec.width, spec.limit)))
            outb.append(net.add_lane(MapLane(f"a{k}out{j}", Lane.from_points(pout), spec.width, spec.limit)))
        for j in range(spec.lanes - 1):
            net.neighbors += [
                (inb[j], inb[j + 1], 1),
                (inb[j + 1], inb[j], 0),
                (outb[j], outb[j + 1], 1),
                (outb[j + 1], outb[j], 0),
            ]
            for sign in (1.0, -1.0):
                lat = sign * (j + 1) * spec.width
                net.road_lines.append(
                    (
                        line(tuple(spec.r_stop * e + lat * n), tuple(spec.arm_length * e + lat * n)),
                        RoadLineType.BROKEN_SINGLE_WHITE,
                    )
                )
        net.road_lines.append(
            (line(tuple(spec.r_stop * e), tuple(spec.arm_length * e)), RoadLineType.SOLID_DOUBLE_YELLOW)
        )
        arms.append(ArmLanes(inb, outb))
    return arms


def movement(spec: JunctionSpec, k_from: int, k_to: int) -> str:
    """ "straight", "left" or "right" for travel from arm k_from to arm k_to."""
    turn = np.angle(np.exp(1j * (spec.arms[k_to] - (spec.arms[k_from] + np.pi))))
    return "straight" if abs(turn) < np.pi / 4 else ("left" if turn > 0 else "right")


def add_connector(
    net: Network, spec: JunctionSpec, k_from: int, j_from: int, k_to: int, j_to: int, arms: list[ArmLanes]
) -> int:
    """Connector lane from inbound (k_from, j_from) to outbound (k_to, j_to); returns its lane index."""
    a, b = net.lanes[arms[k_from].inbound[j_from]], net.lanes[arms[k_to].outbound[j_to]]
    pts = connector(a.lane.points[-1], spec.arms[k_from] + np.pi, b.lane.points[0], spec.arms[k_to])
    li = net.add_lane(
        MapLane(f"a{k_from}l{j_from}to{k_to}l{j_to}", Lane.from_points(pts), spec.width, spec.limit, junction=True)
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


def add_crosswalk(net: Network, spec: JunctionSpec, k: int, rate: float, signal: int) -> None:
    """Crosswalk polygon across arm k and two pedestrian routes over it (one per direction)."""
    th = spec.arms[k]
    e, n = _e(th), _n(th)
    r0, r1 = spec.r_cross
    h = spec.half
    poly = np.array([r0 * e - h * n, r1 * e - h * n, r1 * e + h * n, r0 * e + h * n, r0 * e - h * n])
    net.areas.append((poly, AreaType.CROSSWALK))
    reach = h + SIDEWALK_M
    for side, frac in ((1.0, 0.3), (-1.0, 0.7)):
        r = r0 + frac * spec.crosswalk
        pts = line(tuple(r * e - side * reach * n), tuple(r * e + side * reach * n))
        li = net.add_lane(
            MapLane(f"walk{k}{int(side)}", Lane.from_points(pts), 1.5, 1.5, LaneType.UNKNOWN, junction=True)
        )
        ri = net.add_route(
            Route((li,), "walk", rank=PEDESTRIAN_RANK, pedestrian=True, signal=signal, stop_u=SIDEWALK_M - 0.5)
        )
        src = net.add_source(Source((ri,), (1.0,), rate, pedestrian=True))
        net.placements.append(Placement((ri,), (1.0,), 0.5, SIDEWALK_M - 1.0, src))


def add_curbs(net: Network, spec: JunctionSpec) -> None:
    """Road edges: both curbs of every arm and a corner arc between neighbouring arms."""
    h, rc = spec.half, spec.corner
    order = np.argsort(np.mod(spec.arms, 2 * np.pi))
    angles = [spec.arms[i] for i in order]
    for th in angles:
        e, n = _e(th), _n(th)
        for side in (1.0, -1.0):
            net.road_edges.append(
                (
                    line(tuple((h + rc) * e + side * h * n), tuple(spec.arm_length * e + side * h * n)),
                    RoadEdgeType.BOUNDARY,
                )
            )
    for i, th in enumerate(angles):
        nxt = angles[(i + 1) % len(angles)]
        gap = np.mod(nxt - th, 2 * np.pi)
        e, n = _e(th), _n(th)
        if abs(gap - np.pi / 2) < 1e-6:  # neighbouring arms at a right angle: a curb-return arc
            c = (h + rc) * e + (h + rc) * n
            a0 = th - np.pi / 2
            net.road_edges.append((arc(tuple(c), rc, a0, a0 - np.pi / 2), RoadEdgeType.BOUNDARY))
        else:  # a straight curb across the missing arm (T-junction far side)
            e2, n2 = _e(nxt), _n(nxt)
            net.road_edges.append(
                (line(tuple((h + rc) * e + h * n), tuple((h + rc) * e2 - h * n2)), RoadEdgeType.BOUNDARY)
            )


def add_parking(net: Network, rng: np.random.Generator, spec: JunctionSpec, occupancy: float) -> None:
    """Parked cars in the curb lanes of every arm, clear of the junction and crosswalks."""
    for th in spec.arms:
        e, n = _e(th), _n(th)
        lat = spec.lanes * spec.width + 1.2
        for side, heading in ((1.0, th + np.pi), (-1.0, th)):
            r = spec.r_stop + 12.0 + rng.uniform(0.0, 5.0)
            while r < spec.arm_length - 8.0:
                if rng.random() < occupancy:
                    net.parking.append((r * e + side * lat * n, float(heading)))
                r += 6.2 + rng.uniform(0.0, 2.5)


def add_lots(net: Network, rng: np.random.Generator, spec: JunctionSpec, count: int, occupancy: float) -> None:
    """`count` parking lots beside random arms, clear of the junction (`parking.py`)."""
    from alignadv.scenario.synth.families.parking import add_parking_lot

    for _ in range(count):
        k = int(rng.integers(len(spec.arms)))
        e, n = _e(spec.arms[k]), _n(spec.arms[k])
        side = float(rng.choice([-1.0, 1.0]))
        r0 = float(rng.uniform(spec.r_stop + 15.0, 70.0))
        length = float(rng.uniform(25.0, 60.0))
        add_parking_lot(net, rng, r0 * e + side * spec.half * n, e, side * n, length, 6.0, occupancy)
