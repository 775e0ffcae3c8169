"""Shared geometry of at-grade junctions: arms at any angle, their cross-sections and stop lines.

A junction has arms at polar angles theta_k (canonical frame, centre at the origin), each with its
own number of lanes per direction. Right-hand traffic: on arm k inbound lanes lie at +n_k (n_k = e_k
rotated +90 degrees), outbound at -n_k, inner lane first. Arms may meet at any angle (skewed junctions,
60-120 degrees between neighbours): the box where two neighbouring arms overlap is found from the corner
point of their curbs, the crosswalk and stop line of an arm lie beyond it, and stop lines are pushed
back until every turn of the junction has a radius of at least `MIN_TURN_RADIUS_M`. Lanes and
connectors are built by `junction_lanes.py`, crosswalks, curbs and parking by `junction_furniture.py`.
Pure geometry; never draws random numbers and never simulates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.paths import turn_radius

PARKING_LANE_M: float = 2.4
"""Metres: width of a curb parking lane beside the outer lane of an arm."""
MIN_TURN_RADIUS_M: float = 5.0
"""Metres: the tightest junction turn (a car's turning circle is ~5.5 m; the data-quality bound is 4 m)."""
STRAIGHT_GAP_RAD: float = np.pi - 1e-3
"""Neighbouring arms this far apart (radians) are one straight road: their curbs join in a line."""


def unit(theta: float) -> NDArray[np.float64]:
    """e(theta): the unit vector along an arm (float64[2])."""
    return np.array([np.cos(theta), np.sin(theta)])


def normal(theta: float) -> NDArray[np.float64]:
    """n(theta): e rotated +90 degrees, the inbound side of an arm (float64[2])."""
    return np.array([-np.sin(theta), np.cos(theta)])


@dataclass(frozen=True)
class JunctionSpec:
    """arms: polar angles (rad); lanes: lanes per direction on each arm; width m; limit m/s; arm_length m
    from the centre; crosswalk m wide; parking: curb parking lanes on every arm; corner: largest curb
    radius m (each corner is narrowed to stay outside its right turn). r_stop / r_cross: per arm, radial
    metres of the stop line and of the crosswalk (set by `junction_spec`)."""

    arms: tuple[float, ...]
    lanes: tuple[int, ...]
    width: float
    limit: float
    arm_length: float
    crosswalk: float
    parking: bool
    corner: float
    r_stop: tuple[float, ...] = ()
    r_cross: tuple[tuple[float, float], ...] = ()

    def half(self, k: int) -> float:
        """Metres from the axis of arm k to its curb."""
        return self.lanes[k] * self.width + (PARKING_LANE_M if self.parking else 0.0)

    def lateral(self, j: int) -> float:
        """Metres from an arm's axis to the centre of its lane j (inner lane 0)."""
        return (j + 0.5) * self.width

    def ccw(self) -> list[int]:
        """Arm indices in counter-clockwise order of their angles."""
        return [int(i) for i in np.argsort(np.mod(self.arms, 2 * np.pi), kind="stable")]

    def neighbours(self) -> list[tuple[int, int, float]]:
        """(arm, next arm counter-clockwise, gap angle rad) around the junction."""
        order = self.ccw()
        out = []
        for i, k in enumerate(order):
            k2 = order[(i + 1) % len(order)]
            out.append((k, k2, float(np.mod(self.arms[k2] - self.arms[k], 2 * np.pi))))
        return out

    def corner_point(self, k: int, k2: int) -> NDArray[np.float64]:
        """Where the curb of arm k facing k2 (its +n side) meets the curb of k2 facing k (its -n side)."""
        a = np.stack([normal(self.arms[k]), normal(self.arms[k2])])
        return np.linalg.solve(a, np.array([self.half(k), -self.half(k2)]))

    def stop_pose(self, k: int, j: int) -> tuple[NDArray[np.float64], float]:
        """(point, heading rad) of inbound lane j of arm k at its stop line."""
        th = self.arms[k]
        return self.r_stop[k] * unit(th) + self.lateral(j) * normal(th), th + np.pi

    def exit_pose(self, k: int, j: int) -> tuple[NDArray[np.float64], float]:
        """(point, heading rad) where outbound lane j of arm k starts."""
        th = self.arms[k]
        return self.r_stop[k] * unit(th) - self.lateral(j) * normal(th), th


def movement(spec: JunctionSpec, k_from: int, k_to: int) -> str:
    """ "straight", "left" or "right" for travel from arm k_from to arm k_to."""
    turn = np.angle(np.exp(1j * (spec.arms[k_to] - (spec.arms[k_from] + np.pi))))
    return "straight" if abs(turn) < np.pi / 4 else ("left" if turn > 0 else "right")


def turning_lanes(spec: JunctionSpec, k: int, m: int) -> tuple[int, int] | None:
    """(inbound lane, outbound lane) of the turn k -> m: left turns inner to inner, right turns outer to
    outer; None for straight movements."""
    kind = movement(spec, k, m)
    if kind == "left":
        return 0, 0
    if kind == "right":
        return spec.lanes[k] - 1, spec.lanes[m] - 1
    return None


def turn_radius_of(spec: JunctionSpec, k: int, m: int) -> float:
    """Metres: the radius of the turn k -> m (inf for a straight movement)."""
    lanes = turning_lanes(spec, k, m)
    if lanes is None:
        return float("inf")
    p0, h0 = spec.stop_pose(k, lanes[0])
    p1, h1 = spec.exit_pose(m, lanes[1])
    r = turn_radius(p0, h0, p1, h1)
    return r if np.isfinite(r) else 0.0


def _with_stops(spec: JunctionSpec, r_stop: list[float]) -> JunctionSpec:
    cross = tuple((r - 1.0 - spec.crosswalk, r - 1.0) for r in r_stop)
    return JunctionSpec(spec.arms, spec.lanes, spec.width, spec.limit, spec.arm_length, spec.crosswalk,
                        spec.parking, spec.corner, tuple(r_stop), cross)  # fmt: skip


def junction_spec(arms: tuple[float, ...], lanes: tuple[int, ...], width: float, limit: float, arm_length: float,
                  crosswalk: float, parking: bool, corner: float) -> JunctionSpec:  # fmt: skip
    """A JunctionSpec with its stop lines: each arm's crosswalk starts 0.5 m beyond the box (the corner
    points of its curbs with both neighbours), its stop line 1 m behind the crosswalk; then stop lines
    move back 0.5 m at a time until every turn has a radius >= MIN_TURN_RADIUS_M."""
    base = JunctionSpec(arms, lanes, width, limit, arm_length, crosswalk, parking, corner)
    throat = np.zeros(len(arms))
    for k, k2, gap in base.neighbours():
        if gap < STRAIGHT_GAP_RAD:
            p = base.corner_point(k, k2)
            throat[k] = max(throat[k], float(p @ unit(arms[k])))
            throat[k2] = max(throat[k2], float(p @ unit(arms[k2])))
    r_stop = [float(t) + 0.5 + crosswalk + 1.0 for t in throat]
    spec = _with_stops(base, r_stop)
    for _ in range(60):  # a few metres at most; terminates since radii grow with the stop radii
        short = [(k, m) for k in range(len(arms)) for m in range(len(arms))
                 if k != m and turn_radius_of(spec, k, m) < MIN_TURN_RADIUS_M]  # fmt: skip
        if not short:
            return spec
        for k, m in short:
            r_stop[k] += 0.5
            r_stop[m] += 0.5
        spec = _with_stops(base, r_stop)
    return spec


def corner_radius(spec: JunctionSpec, k: int, k2: int) -> float:
    """Metres: curb radius at the corner between arm k and its counter-clockwise neighbour k2 - the drawn
    `corner`, narrowed so the curb stays half a lane (plus the parking lane) outside the right turn
    k -> k2 that hugs it; at least 1 m."""
    clearance = 0.5 * spec.width + (PARKING_LANE_M if spec.parking else 0.0) + 0.3
    r_turn = turn_radius_of(spec, k, k2)
    return float(np.clip(min(spec.corner, r_turn - clearance), 1.0, None))
