"""Slip lanes of an at-grade junction: channelised free right turns beside a triangular island.

A slip lane leaves the outer inbound lane of arm k `SLIP_DEPART_M` (20-40 m) before the stop line, runs
a lane width plus an island gap outside it (a diverge taper), turns right on a circular arc of
`SLIP_RADIUS_M` (10-25 m, tighter where the corner leaves no room) and tapers back into the outer
outbound lane of the exit arm k2 (the counter-clockwise neighbour) some metres past the junction. It is
not signalised: its drivers yield where it merges (the last metres of the exit lane are a junction lane,
so the merge is a conflict zone, `tables.py`). Curbs follow its outer edge and the island's edge; the arm
curbs are cut where it leaves and joins. Pure geometry: the family draws the parameters; never simulates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.families.junction import JunctionSpec, unit
from alignadv.scenario.synth.paths import arc_connector, concat, connector, offset, resample, turn_geometry

SLIP_DEPART_M: tuple[float, float] = (20.0, 40.0)
"""Metres before the stop line where a slip lane leaves the approach's outer lane."""
SLIP_RADIUS_M: tuple[float, float] = (10.0, 25.0)
"""Metres: radius of a slip lane's turn (reduced down to SLIP_MIN_RADIUS_M where the corner is short)."""
SLIP_MIN_RADIUS_M: float = 8.0
"""Metres: the tightest slip-lane arc; a corner that cannot fit it gets no slip lane."""
ISLAND_GAP_M: tuple[float, float] = (0.3, 1.2)
"""Metres of island between the slip lane and the outer lane, beyond one lane width, where it runs beside it."""
TAPER_RADIUS_M: float = 10.0
"""Metres: tightest radius of the diverge and merge S-curves; a cubic S-curve of lateral shift o metres
bends at most 6 o / L^2, so its length is L = sqrt(6 o TAPER_RADIUS_M)."""
GAP_ANGLE_DEG: tuple[float, float] = (55.0, 125.0)
"""Degrees between two neighbouring arms whose corner may get a slip lane (a right turn of 55-125 degrees)."""


@dataclass(frozen=True)
class Slip:
    """One slip lane from arm k to arm k2. points: float64[K, 2] metres, its centre line; depart_m: metres
    before the stop line of k where it leaves; join_m: metres past the start of k2's outbound lanes where it
    joins; radius: metres of its arc; edges: curb polylines (outer edge, island edge); cuts: per (arm, side)
    the radial interval (m) removed from that arm curb (side +1: the +n curb of k, -1: the -n curb of k2)."""

    k: int
    k2: int
    points: NDArray[np.float64]
    depart_m: float
    join_m: float
    radius: float
    edges: tuple[NDArray[np.float64], ...]
    cuts: dict[tuple[int, float], tuple[float, float]]


def _right(h: float) -> NDArray[np.float64]:
    return np.array([np.sin(h), -np.cos(h)])


def _longest_run(mask: NDArray[np.bool_]) -> slice | None:
    """The longest run of True in mask, or None."""
    best, start, out = 0, None, None
    for i, m in enumerate(np.append(mask, False)):
        if m and start is None:
            start = i
        elif not m and start is not None:
            if i - start > best:
                best, out = i - start, slice(start, i)
            start = None
    return out


def _on_road(spec: JunctionSpec, pts: NDArray[np.float64]) -> NDArray[np.bool_]:
    """bool[K]: points inside the strip of some arm (between its curbs, beyond the centre)."""
    on = np.zeros(len(pts), dtype=bool)
    for k, th in enumerate(spec.arms):
        e, n = unit(th), np.array([-np.sin(th), np.cos(th)])
        on |= (pts @ e > -spec.half(k)) & (np.abs(pts @ n) < spec.half(k) + 0.05)
    return on


def slip_lane(spec: JunctionSpec, k: int, k2: int, depart: float, radius: float, gap: float) -> Slip | None:
    """The slip lane of the corner k -> k2 (a right turn), or None where it does not fit the corner."""
    jo, jt = spec.lanes[k] - 1, spec.lanes[k2] - 1
    p_stop, h0 = spec.stop_pose(k, jo)
    p_exit, h1 = spec.exit_pose(k2, jt)
    d0, d1 = unit(h0), unit(h1)
    o = spec.width + gap
    p_dep = p_stop - depart * d0
    turn, s_in, _ = turn_geometry(p_dep + o * _right(h0), h0, p_exit + o * _right(h1), h1)
    if not np.isfinite(s_in) or turn > -np.radians(40.0):
        return None
    taper = float(np.sqrt(6.0 * o * TAPER_RADIUS_M))
    tan = float(np.tan(0.5 * abs(turn)))
    radius = min(radius, (s_in - taper) / tan)
    if radius < SLIP_MIN_RADIUS_M:
        return None
    t = radius * tan
    a0 = p_dep + o * _right(h0)
    q = a0 + s_in * d0  # the corner of the two offset lines
    a1, b1 = q - t * d0, q + t * d1
    # where b1 + taper * d1 meets the exit lane line: metres past the exit start
    join = float((b1 + taper * d1 - p_exit) @ d1)
    if join < 2.0:
        return None
    p_join = p_exit + join * d1
    pts = resample(concat([connector(p_dep, h0, a1, h0), arc_connector(a1, h0, b1, h1, lead=0.0),
                           connector(b1, h1, p_join, h1)]))  # fmt: skip
    half = 0.5 * spec.width
    edges, cuts = [], {}
    for side, lateral in (("outer", -half), ("island", half)):
        edge = offset(pts, lateral)
        run = _longest_run(~_on_road(spec, edge))
        if run is None or run.stop - run.start < 6:
            return None
        edges.append(edge[run])
        ends = (float(edge[run][0] @ unit(spec.arms[k])), float(edge[run][-1] @ unit(spec.arms[k2])))
        if side == "outer":
            cuts[(k, 1.0)], cuts[(k2, -1.0)] = (0.0, ends[0]), (0.0, ends[1])
        else:
            cuts[(k, 1.0)] = (ends[0], cuts[(k, 1.0)][1])
            cuts[(k2, -1.0)] = (ends[1], cuts[(k2, -1.0)][1])
    if any(lo >= hi for lo, hi in cuts.values()):
        return None
    return Slip(k, k2, pts, depart, join, float(radius), tuple(edges), cuts)


def slip_corners(spec: JunctionSpec) -> list[tuple[int, int]]:
    """Corners (arm, counter-clockwise neighbour) whose right turn may get a slip lane."""
    lo, hi = np.radians(GAP_ANGLE_DEG[0]), np.radians(GAP_ANGLE_DEG[1])
    return [(k, k2) for k, k2, g in spec.neighbours() if lo <= g <= hi]


def draw_slips(rng: np.random.Generator, spec: JunctionSpec, share: float, per_corner: float) -> dict[int, Slip]:
    """Slip lanes by approach arm: with probability `share` the junction has some; then each eligible corner
    gets one with probability `per_corner` (at least one). Curb-parking junctions get none (no room)."""
    if spec.parking or rng.random() >= share:
        return {}
    corners = slip_corners(spec)
    if not corners:
        return {}
    pick = rng.random(len(corners)) < per_corner
    pick[int(rng.integers(len(corners)))] = True
    out = {}
    for (k, k2), chosen in zip(corners, pick, strict=True):
        depart, radius, gap = (float(rng.uniform(*r)) for r in (SLIP_DEPART_M, SLIP_RADIUS_M, ISLAND_GAP_M))
        slip = slip_lane(spec, k, k2, depart, radius, gap) if chosen else None
        if slip is not None:
            out[k] = slip
    return out


def clear_of_slips(points: NDArray[np.float64], slips: dict[int, Slip], clearance: float) -> NDArray[np.bool_]:
    """bool[K]: points (float[K, 2]) at least `clearance` metres from every slip lane's centre line."""
    ok = np.ones(len(points), dtype=bool)
    for s in slips.values():
        d = points[:, None, :] - s.points[None, ::2]
        ok &= np.einsum("abk,abk->ab", d, d).min(axis=1) >= clearance * clearance
    return ok
