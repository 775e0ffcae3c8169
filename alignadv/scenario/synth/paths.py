"""Polyline geometry for the synthesiser: lines, arcs, Bezier connectors, offsets, resampling.

Everything the road families draw is built from these few primitives, in a canonical frame
(metres; the recorder rotates and translates the finished scenario). A `Lane` is a dense centre
line with a station coordinate `u` (metres along a reference line, see `traffic.py`), so two
parallel lanes of one corridor share stations and a lane change keeps `u`. Pure NumPy, no I/O,
never random: the families draw the random parameters and pass them in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

GRID_M: float = 0.5
"""Metres between samples of a lane's dense centre line (the simulator interpolates on it)."""


def polyline_length(points: NDArray[np.float64]) -> float:
    """Arclength in metres of float[K, 2] points."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum()) if len(points) > 1 else 0.0


def cumulative_length(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """float64[K] metres: arclength from the first point to each point."""
    out = np.zeros(len(points))
    if len(points) > 1:
        out[1:] = np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))
    return out


def resample(points: NDArray[np.float64], spacing: float = GRID_M) -> NDArray[np.float64]:
    """Resample float[K, 2] to (nearly) uniform arclength `spacing` (metres), keeping both ends."""
    s = cumulative_length(points)
    n = max(2, int(np.ceil(s[-1] / spacing)) + 1)
    grid = np.linspace(0.0, s[-1], n)
    return np.stack([np.interp(grid, s, points[:, 0]), np.interp(grid, s, points[:, 1])], axis=1)


def headings(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """float64[K] radians: tangent direction at each point (central differences, one-sided at ends)."""
    d = np.gradient(points, axis=0)
    return np.arctan2(d[:, 1], d[:, 0])


def curvature(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """float64[K] 1/m: signed curvature (left turns positive) from the unwrapped tangent angle."""
    s = cumulative_length(points)
    h = np.unwrap(headings(points))
    if len(points) < 3:
        return np.zeros(len(points))
    return np.gradient(h, s)


def line(p0: tuple[float, float], p1: tuple[float, float], spacing: float = GRID_M) -> NDArray[np.float64]:
    """Straight segment from p0 to p1 (metres), float64[K, 2]."""
    return resample(np.array([p0, p1], dtype=np.float64), spacing)


def arc(
    center: tuple[float, float], radius: float, a0: float, a1: float, spacing: float = GRID_M
) -> NDArray[np.float64]:
    """Circular arc (metres) from polar angle a0 to a1 (radians, either direction), float64[K, 2]."""
    n = max(2, int(np.ceil(abs(a1 - a0) * radius / spacing)) + 1)
    a = np.linspace(a0, a1, n)
    return np.stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)], axis=1)


def connector(
    p0: NDArray[np.float64], h0: float, p1: NDArray[np.float64], h1: float, spacing: float = GRID_M
) -> NDArray[np.float64]:
    """Smooth junction connector from pose (p0, h0) to (p1, h1): a cubic Bezier, float64[K, 2].

    The control arms are (4/3) tan(theta/4) r, the Bezier approximation of a circular arc of turn
    angle theta and radius r = chord / (2 sin(theta/2)); theta -> 0 gives chord / 3 (a straight).
    """
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    chord = float(np.linalg.norm(p1 - p0))
    turn = abs(float(np.angle(np.exp(1j * (h1 - h0)))))
    arm = chord / 3.0 if turn < 1e-3 else (4.0 / 3.0) * np.tan(turn / 4.0) * chord / (2.0 * np.sin(turn / 2.0))
    c0 = p0 + arm * np.array([np.cos(h0), np.sin(h0)])
    c1 = p1 - arm * np.array([np.cos(h1), np.sin(h1)])
    t = np.linspace(0.0, 1.0, max(8, int(np.ceil(chord * 1.6 / spacing)) + 1))[:, None]
    pts = (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * c0 + 3 * (1 - t) * t**2 * c1 + t**3 * p1
    return resample(pts, spacing)


TURN_LEAD_M: float = 1.5
"""Metres of straight lane a turning connector keeps at each end before its arc (as junction
connectors in real maps do): the turn starts past the stop line and ends aligned with the exit."""


def turn_geometry(p0: NDArray[np.float64], h0: float, p1: NDArray[np.float64], h1: float) -> tuple[float, float, float]:
    """(turn angle rad, signed, left positive; metres from p0 to the corner Q; metres from Q to p1), where Q
    is the intersection of the entry line (p0, heading h0) and the exit line (p1, heading h1). NaN distances
    if the lines are (anti-)parallel or meet behind p0 / ahead of p1."""
    d0 = np.array([np.cos(h0), np.sin(h0)])
    d1 = np.array([np.cos(h1), np.sin(h1)])
    turn = float(np.angle(np.exp(1j * (h1 - h0))))
    det = d0[0] * d1[1] - d0[1] * d1[0]  # p0 + s_in d0 + s_out d1 = p1, by Cramer's rule
    if abs(det) < 1e-9:
        return turn, float("nan"), float("nan")
    rhs = np.asarray(p1, dtype=np.float64) - np.asarray(p0, dtype=np.float64)
    s_in = (rhs[0] * d1[1] - rhs[1] * d1[0]) / det
    s_out = (d0[0] * rhs[1] - d0[1] * rhs[0]) / det
    if s_in <= 0.0 or s_out <= 0.0:
        return turn, float("nan"), float("nan")
    return turn, float(s_in), float(s_out)


def turn_radius(p0: NDArray[np.float64], h0: float, p1: NDArray[np.float64], h1: float,
                lead: float = TURN_LEAD_M) -> float:  # fmt: skip
    """Metres: radius of the arc `arc_connector` draws between the two poses (inf for a straight, NaN if none fits)."""
    turn, s_in, s_out = turn_geometry(p0, h0, p1, h1)
    if abs(turn) < 1e-3:
        return float("inf")
    return (min(s_in, s_out) - lead) / np.tan(0.5 * abs(turn))


def arc_connector(
    p0: NDArray[np.float64], h0: float, p1: NDArray[np.float64], h1: float, lead: float = TURN_LEAD_M,
    spacing: float = GRID_M,
) -> NDArray[np.float64]:  # fmt: skip
    """Junction turn from pose (p0, h0) to (p1, h1): straight, circular arc, straight, float64[K, 2].

    The arc is tangent to both lane lines and as wide as the geometry allows with `lead` metres of
    straight at the tighter end (`turn_radius`); the longer end keeps the rest as a straight run. Falls
    back to the Bezier `connector` where the lines do not meet ahead (straight or S-shaped movements).
    """
    turn, s_in, s_out = turn_geometry(p0, h0, p1, h1)
    radius = turn_radius(p0, h0, p1, h1, lead)
    if abs(turn) < 1e-3 or not np.isfinite(radius) or radius <= 0.0:
        return connector(p0, h0, p1, h1, spacing)
    p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    d0, d1 = np.array([np.cos(h0), np.sin(h0)]), np.array([np.cos(h1), np.sin(h1)])
    t = radius * np.tan(0.5 * abs(turn))
    a, b = p0 + (s_in - t) * d0, p1 - (s_out - t) * d1
    side = np.sign(turn)
    centre = a + side * radius * np.array([-d0[1], d0[0]])
    start = float(np.arctan2(a[1] - centre[1], a[0] - centre[0]))
    parts = [line(tuple(p0), tuple(a), spacing), arc(tuple(centre), radius, start, start + turn, spacing),
             line(tuple(b), tuple(p1), spacing)]  # fmt: skip
    return resample(concat([q for q in parts if polyline_length(q) > 1e-6]), spacing)


def u_turn(p0: NDArray[np.float64], h0: float, lateral: float, radius: float, lead: float = TURN_LEAD_M,
           spacing: float = GRID_M) -> NDArray[np.float64]:  # fmt: skip
    """A left U-turn from pose (p0, h0) ending `lateral` metres to the left of p0, heading back (h0 + pi).

    A keyhole of three arcs of `radius` metres (right by beta, left by pi + 2 beta, right by beta, with
    4 cos(beta) - 2 = lateral / radius; a plain semicircle when lateral = 2 radius) between straights of
    `lead` metres, float64[K, 2]. Needs 0 < lateral <= 2 radius."""
    beta = float(np.arccos(np.clip((lateral / radius + 2.0) / 4.0, -1.0, 1.0)))
    fwd, left = np.array([np.cos(h0), np.sin(h0)]), np.array([-np.sin(h0), np.cos(h0)])
    a = np.asarray(p0, dtype=np.float64) + lead * fwd
    c1 = a - radius * left
    c2 = a + radius * (2.0 * np.sin(beta) * fwd + (2.0 * np.cos(beta) - 1.0) * left)
    c3 = a + radius * (4.0 * np.cos(beta) - 1.0) * left
    b = a + lateral * left
    s1 = h0 + 0.5 * np.pi  # polar angle of `a` seen from c1
    s2 = h0 - beta - 0.5 * np.pi  # of the first joint seen from c2
    s3 = h0 + np.pi + beta + 0.5 * np.pi  # of the second joint seen from c3
    parts = [
        line(tuple(p0), tuple(a), spacing),
        arc(tuple(c1), radius, s1, s1 - beta, spacing),
        arc(tuple(c2), radius, s2, s2 + np.pi + 2.0 * beta, spacing),
        arc(tuple(c3), radius, s3, s3 - beta, spacing),
        line(tuple(b), tuple(b - lead * fwd), spacing),
    ]
    return resample(concat([q for q in parts if polyline_length(q) > 1e-6]), spacing)


def offset(points: NDArray[np.float64], lateral: float | NDArray[np.float64]) -> NDArray[np.float64]:
    """Shift float[K, 2] points `lateral` metres to the left of travel (negative = right)."""
    h = headings(points)
    normal = np.stack([-np.sin(h), np.cos(h)], axis=1)
    return points + np.asarray(lateral, dtype=np.float64).reshape(-1, 1) * normal


def integrate_curvature(
    kappa: NDArray[np.float64], spacing: float = GRID_M, heading0: float = 0.0
) -> NDArray[np.float64]:
    """Reference line from a curvature profile float[K] (1/m) sampled every `spacing` metres.

    Returns float64[K, 2] starting at the origin with heading `heading0` (radians).
    """
    h = heading0 + np.concatenate([[0.0], np.cumsum((kappa[1:] + kappa[:-1]) * 0.5 * spacing)])
    step = np.stack([np.cos(h), np.sin(h)], axis=1) * spacing
    pts = np.zeros((len(kappa), 2))
    pts[1:] = np.cumsum((step[1:] + step[:-1]) * 0.5, axis=0)
    return pts


def concat(parts: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Join polylines end to start, dropping a duplicated joint point."""
    out = [parts[0]]
    for p in parts[1:]:
        out.append(p[1:] if np.linalg.norm(p[0] - out[-1][-1]) < 1e-6 else p)
    return np.concatenate(out, axis=0)


@dataclass(frozen=True)
class Lane:
    """A dense lane centre line with station coordinates.

    points:   float64[K, 2], metres, canonical frame.
    stations: float64[K], metres, strictly increasing: the `u` coordinate of each point. Equal to
              arclength (plus `u0`) for junction lanes; the reference line's arclength for
              corridor lanes built with `corridor_lane`, so parallel lanes share stations.
    """

    points: NDArray[np.float64]
    stations: NDArray[np.float64]

    @property
    def u0(self) -> float:
        return float(self.stations[0])

    @property
    def u1(self) -> float:
        return float(self.stations[-1])

    @staticmethod
    def from_points(points: NDArray[np.float64], u0: float = 0.0) -> Lane:
        """A lane whose stations are its own arclength, starting at `u0` metres."""
        pts = resample(points)
        return Lane(pts, u0 + cumulative_length(pts))


def corridor_lane(ref: NDArray[np.float64], lateral: float | NDArray[np.float64], u0: float = 0.0) -> Lane:
    """Lane at `lateral` metres left of the reference line `ref` (float[K, 2], uniform GRID_M spacing).

    Stations are the reference arclength (+ u0), so every lane of the corridor shares them.
    """
    pts = offset(ref, lateral)
    return Lane(pts, u0 + cumulative_length(ref))
