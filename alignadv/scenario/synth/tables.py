"""Compile a `Network` into the dense per-route tables the traffic simulator indexes.

For R routes on a uniform station grid (GRID_M metres): positions, headings, the station Jacobian,
a curve-speed cap; for every ordered route pair, how stations map onto each other where the routes
share a lane (car following across routes) and the conflict zone where their junction lanes cross
or merge (gap acceptance). This is the only place that looks at geometry pairwise; the simulator
then only gathers from these arrays. Pure NumPy, deterministic, never random.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.network import Network
from alignadv.scenario.synth.paths import GRID_M, cumulative_length

A_LAT_COMFORT: float = 2.2
"""m/s^2: lateral acceleration drivers accept in curves (1.5-3 m/s^2 in naturalistic studies);
caps the speed at curvature kappa to sqrt(A_LAT / kappa)."""

B_CURVE: float = 1.2
"""m/s^2: deceleration used to slow down ahead of a curve (the cap is propagated backwards)."""

VEHICLE_CLEARANCE_M: float = 3.0
"""Metres: two junction lanes conflict where their centre lines come closer than this - half a
truck width each (1.25 m) plus 0.5 m margin; narrower lanes use their width less PARALLEL_MARGIN_M
(`_lane_zones`), so that neighbouring parallel lanes never conflict."""
PARALLEL_MARGIN_M: float = 0.2
"""Metres: a vehicle conflict clearance stays this far below the narrower lane's width."""

PEDESTRIAN_CLEARANCE_M: float = 2.5
"""Metres: the same for a crosswalk against a vehicle lane (1.25 m + 0.4 m + margin)."""

WALKER_CLEARANCE_M: float = 1.0
"""Metres: two walking routes conflict closer than this (two 0.85 m pedestrians, touching); the two
directions of one crosswalk are laid 1.2 m apart and so never conflict, corner waiting areas do."""

DIVERGE_M: float = 3.2
"""Metres: lateral separation after which a vehicle on a diverging route stops being a leader."""


@dataclass(frozen=True)
class RouteTables:
    """Dense route tables. G = max grid points; unused cells repeat the last point.

    u0, u1:      float64[R], metres, first/last station of each route.
    xy:          float64[R, G, 2], metres; heading: float64[R, G], radians, unwrapped along the route.
    jac:         float64[R, G], du / d(arclength) (1 except on lanes offset from a curved reference).
    vcap:        float64[R, G], m/s, curve-speed cap including braking ahead of curves.
    share_lo/hi: float64[R, R]: a station u_q of route q in [lo, hi] of (p, q) maps to p at
                 u_q + shift[p, q] (shared lanes, extended past a divergence); NaN = no sharing.
    zone_in/out: float64[R, R], metres on route p of its conflict zone with route q; NaN = none.
    rank:        float64[R] priority; pedestrian: bool[R]; signal: int64[R] head or -1;
    stop_u, end_u: float64[R]; stop_sign: bool[R].
    lc_dst:      int64[R, 2] destination route for a change to the (0) left / (1) right, -1 none;
    lc_lo, lc_hi, lc_d0: float64[R, 2]; lc_mandatory: bool[R, 2].
    partners:    int64[R, M], for route q the routes p that share lanes with it (q itself first, -1
                 pads) and partner_lo/hi/shift float64[R, M] = share_lo/hi/shift[p, q] (M small).
    conflicts:   int64[C, 2], the ordered route pairs (p, q) with a conflict zone (zone_in finite).
    group:       int64[R], which scenario of a batch the route belongs to (0 for one scenario).
    """

    u0: NDArray[np.float64]
    u1: NDArray[np.float64]
    xy: NDArray[np.float64]
    heading: NDArray[np.float64]
    jac: NDArray[np.float64]
    vcap: NDArray[np.float64]
    share_lo: NDArray[np.float64]
    share_hi: NDArray[np.float64]
    shift: NDArray[np.float64]
    zone_in: NDArray[np.float64]
    zone_out: NDArray[np.float64]
    rank: NDArray[np.float64]
    pedestrian: NDArray[np.bool_]
    signal: NDArray[np.int64]
    stop_u: NDArray[np.float64]
    end_u: NDArray[np.float64]
    stop_sign: NDArray[np.bool_]
    lc_dst: NDArray[np.int64]
    lc_lo: NDArray[np.float64]
    lc_hi: NDArray[np.float64]
    lc_d0: NDArray[np.float64]
    lc_mandatory: NDArray[np.bool_]
    partners: NDArray[np.int64]
    partner_lo: NDArray[np.float64]
    partner_hi: NDArray[np.float64]
    partner_shift: NDArray[np.float64]
    conflicts: NDArray[np.int64]
    group: NDArray[np.int64]

    def locate(self, r: NDArray[np.int64], u: NDArray[np.float64]) -> tuple[NDArray[np.float64], ...]:
        """Interpolate at stations u (float[M]) of routes r (int[M]): (xy [M, 2], heading [M], jac [M], vcap [M])."""
        x = np.clip((u - self.u0[r]) / GRID_M, 0.0, self.xy.shape[1] - 1.001)
        i = x.astype(np.int64)
        f = x - i
        xy = self.xy[r, i] * (1.0 - f)[:, None] + self.xy[r, i + 1] * f[:, None]
        hd = self.heading[r, i] * (1.0 - f) + self.heading[r, i + 1] * f
        jac = self.jac[r, i] * (1.0 - f) + self.jac[r, i + 1] * f
        return xy, hd, jac, np.minimum(self.vcap[r, i], self.vcap[r, i + 1])


def _route_polyline(net: Network, r: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Dense points float64[K, 2] and stations float64[K] of route r (joints de-duplicated)."""
    pts, us = [], []
    u = net.lanes[net.routes[r].lanes[0]].lane.u0
    for k, i in enumerate(net.routes[r].lanes):
        ln = net.lanes[i].lane
        local = ln.stations - ln.stations[0]
        lo = 1 if k else 0
        pts.append(ln.points[lo:])
        us.append(u + local[lo:])
        u += float(local[-1])
    return np.concatenate(pts), np.concatenate(us)


def _grid_route(points: NDArray[np.float64], us: NDArray[np.float64], size: int) -> tuple[NDArray[np.float64], ...]:
    """Resample one route onto `size` stations from us[0] every GRID_M: (xy, heading, jac, vcap)."""
    grid = us[0] + GRID_M * np.arange(size)
    lam = cumulative_length(points)
    d = np.gradient(points, axis=0)
    hd = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    jac = np.gradient(us) / np.maximum(np.gradient(lam), 1e-9)
    kappa = np.abs(np.gradient(hd) / np.maximum(np.gradient(lam), 1e-9))
    kappa = np.convolve(kappa, np.ones(5) / 5.0, mode="same")  # 2.5 m average: joints, sampling noise
    xy = np.stack([np.interp(grid, us, points[:, 0]), np.interp(grid, us, points[:, 1])], axis=1)
    vcurve = np.sqrt(A_LAT_COMFORT / np.maximum(np.interp(grid, us, kappa), 1e-4))
    # v(u)^2 = min over u' >= u of vcurve(u')^2 + 2 b (u' - u): a reverse running minimum.
    key = vcurve**2 + 2.0 * B_CURVE * grid
    vcap = np.sqrt(np.maximum(np.minimum.accumulate(key[::-1])[::-1] - 2.0 * B_CURVE * grid, 0.0))
    return xy, np.interp(grid, us, hd), np.interp(grid, us, jac), vcap


def _lane_offsets(net: Network) -> list[dict[int, float]]:
    """Per route: map lane index -> station (m) at which that lane starts on the route."""
    out = []
    for r in net.routes:
        u, offs = net.lanes[r.lanes[0]].lane.u0, {}
        for i in r.lanes:
            offs[i] = u
            u += net.lanes[i].lane.u1 - net.lanes[i].lane.u0
        out.append(offs)
    return out


def _sharing(
    net: Network, polys: list[tuple[NDArray[np.float64], NDArray[np.float64]]]
) -> tuple[NDArray[np.float64], ...]:
    """share_lo, share_hi, shift (float64[R, R]) from common lanes, extended past divergences."""
    num = len(net.routes)
    lo, hi, shift = (np.full((num, num), np.nan) for _ in range(3))
    offs = _lane_offsets(net)
    on_lane: dict[int, list[int]] = {}
    for r, route in enumerate(net.routes):
        for i in route.lanes:
            on_lane.setdefault(i, []).append(r)
    pairs = {(p, q) for routes in on_lane.values() for p in routes for q in routes}
    ext_cache: dict[tuple[int, int, int], float] = {}
    for p, q in sorted(pairs):
        common = [i for i in net.routes[q].lanes if i in offs[p]]
        first, last = common[0], common[-1]
        u_q0, ln = offs[q][first], net.lanes[last].lane
        u_q1 = offs[q][last] + (ln.u1 - ln.u0)
        lo[p, q], hi[p, q], shift[p, q] = u_q0, u_q1, offs[p][first] - u_q0
        diverge = last != net.routes[q].lanes[-1] and last != net.routes[p].lanes[-1]
        if diverge and p != q:
            nq, np_ = (
                net.routes[q].lanes[net.routes[q].lanes.index(last) + 1],
                net.routes[p].lanes[net.routes[p].lanes.index(last) + 1],
            )
            key = (last, nq, np_)
            if key not in ext_cache:  # depends only on the two lanes after the split
                ext_cache[key] = _divergence_extension(polys[p], polys[q], u_q1)
            hi[p, q] = u_q1 + ext_cache[key]
    return lo, hi, shift


def _divergence_extension(
    pp: tuple[NDArray[np.float64], ...], pq: tuple[NDArray[np.float64], ...], u_split: float
) -> float:
    """Metres after the split point over which route q stays within DIVERGE_M of route p."""
    pts_q, us_q = pq
    sel = (us_q >= u_split) & (us_q <= u_split + 30.0)
    q = pts_q[sel][::2]  # every metre is enough for a 3.2 m threshold
    pts_p = pp[0]
    near = pts_p[np.einsum("kd,kd->k", pts_p - q[0], pts_p - q[0]) < 1600.0]  # within 40 m of the split
    diff = q[:, None, :] - near[None]
    away = np.flatnonzero(np.einsum("abk,abk->ab", diff, diff).min(axis=1) > DIVERGE_M * DIVERGE_M)
    return float(us_q[sel][::2][away[0]] - u_split) if len(away) else 30.0


def _lane_zones(net: Network) -> dict[tuple[int, int], tuple[float, float]]:
    """Conflict zones between junction lanes: (a, b) -> (lo, hi) local metres on lane a."""
    junction = [i for i, ln in enumerate(net.lanes) if ln.junction]
    walk = {i for r in net.routes if r.pedestrian for i in r.lanes}
    zones: dict[tuple[int, int], tuple[float, float]] = {}
    boxes = {i: (net.lanes[i].lane.points.min(axis=0), net.lanes[i].lane.points.max(axis=0)) for i in junction}
    for k, a in enumerate(junction):
        la = net.lanes[a].lane
        for b in junction[k + 1 :]:
            lb = net.lanes[b].lane
            if np.linalg.norm(la.points[0] - lb.points[0]) < 0.5:
                continue  # siblings from one lane diverge: car following handles them
            walkers = (a in walk) + (b in walk)
            vehicle = min(VEHICLE_CLEARANCE_M, min(net.lanes[a].width, net.lanes[b].width) - PARALLEL_MARGIN_M)
            clearance = (vehicle, PEDESTRIAN_CLEARANCE_M, WALKER_CLEARANCE_M)[walkers]
            if np.any(boxes[a][0] - clearance > boxes[b][1]) or np.any(boxes[b][0] - clearance > boxes[a][1]):
                continue  # bounding boxes too far apart
            diff = la.points[:, None, :] - lb.points[None]
            close = np.einsum("abk,abk->ab", diff, diff) < clearance * clearance
            if not close.any():
                continue
            rows, cols = np.flatnonzero(close.any(axis=1)), np.flatnonzero(close.any(axis=0))
            sa, sb = la.stations - la.stations[0], lb.stations - lb.stations[0]
            zones[(a, b)] = (float(sa[rows[0]]), float(sa[rows[-1]]))
            zones[(b, a)] = (float(sb[cols[0]]), float(sb[cols[-1]]))
    return zones


def _route_zones(net: Network) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """zone_in, zone_out float64[R, R]: stations on p of its (first) conflict zone with q."""
    num = len(net.routes)
    zin, zout = np.full((num, num), np.nan), np.full((num, num), np.nan)
    offs = _lane_offsets(net)
    on_lane: dict[int, list[int]] = {}
    for r, route in enumerate(net.routes):
        for i in route.lanes:
            on_lane.setdefault(i, []).append(r)
    for (a, b), (z0, z1) in sorted(_lane_zones(net).items()):
        for p in on_lane.get(a, []):
            for q in on_lane.get(b, []):
                earlier = np.isnan(zin[p, q]) or offs[p][a] + z0 < zin[p, q]
                if p != q and a not in offs[q] and earlier:  # keep the first zone along p
                    zin[p, q], zout[p, q] = offs[p][a] + z0, offs[p][a] + z1
    return zin, zout


def _lane_change_tables(net: Network) -> tuple[NDArray[Any], ...]:
    num = len(net.routes)
    dst = np.full((num, 2), -1, dtype=np.int64)
    lo, hi, d0 = (np.full((num, 2), np.nan) for _ in range(3))
    mand = np.zeros((num, 2), dtype=bool)
    for lc in net.lane_changes:
        side = 0 if lc.d0 < 0 else 1  # src lies right of dst -> the change goes left
        dst[lc.src, side], lo[lc.src, side], hi[lc.src, side] = lc.dst, lc.u_lo, lc.u_hi
        d0[lc.src, side], mand[lc.src, side] = lc.d0, lc.mandatory
    return dst, lo, hi, d0, mand


def _partners(lo: NDArray[np.float64], hi: NDArray[np.float64], shift: NDArray[np.float64]) -> tuple[NDArray[Any], ...]:
    """Per route q the sharing routes p (q first): int64[R, M] and lo/hi/shift float64[R, M]."""
    num = lo.shape[0]
    lists = [[q] + [p for p in range(num) if p != q and np.isfinite(lo[p, q])] for q in range(num)]
    width = max(len(x) for x in lists)
    part = np.full((num, width), -1, dtype=np.int64)
    plo, phi, psh = (np.full((num, width), np.nan) for _ in range(3))
    for q, ps in enumerate(lists):
        part[q, : len(ps)] = ps
        plo[q, : len(ps)], phi[q, : len(ps)], psh[q, : len(ps)] = lo[ps, q], hi[ps, q], shift[ps, q]
    return part, plo, phi, psh


def compile_network(net: Network) -> RouteTables:
    """Build `RouteTables` for every route of `net` (a few ms for a four-way intersection)."""
    polys = [_route_polyline(net, r) for r in range(len(net.routes))]
    u0 = np.array([p[1][0] for p in polys])
    u1 = np.array([p[1][-1] for p in polys])
    size = int(np.ceil(((u1 - u0) / GRID_M).max())) + 2
    grids = [_grid_route(pts, us, size) for pts, us in polys]
    lo, hi, shift = _sharing(net, polys)
    zin, zout = _route_zones(net)
    dst, lc_lo, lc_hi, d0, mand = _lane_change_tables(net)
    partners = _partners(lo, hi, shift)
    routes = net.routes
    return RouteTables(
        u0=u0,
        u1=u1,
        xy=np.stack([g[0] for g in grids]),
        heading=np.stack([g[1] for g in grids]),
        jac=np.stack([g[2] for g in grids]),
        vcap=np.stack([g[3] for g in grids]),
        share_lo=lo,
        share_hi=hi,
        shift=shift,
        zone_in=zin,
        zone_out=zout,
        rank=np.array([r.rank for r in routes], dtype=np.float64),
        pedestrian=np.array([r.pedestrian for r in routes], dtype=bool),
        signal=np.array([r.signal for r in routes], dtype=np.int64),
        stop_u=np.array([r.stop_u for r in routes], dtype=np.float64),
        end_u=np.array([r.end_u for r in routes], dtype=np.float64),
        stop_sign=np.array([r.stop_sign for r in routes], dtype=bool),
        lc_dst=dst,
        lc_lo=lc_lo,
        lc_hi=lc_hi,
        lc_d0=d0,
        lc_mandatory=mand,
        partners=partners[0],
        partner_lo=partners[1],
        partner_hi=partners[2],
        partner_shift=partners[3],
        conflicts=np.argwhere(np.isfinite(zin)).astype(np.int64).reshape(-1, 2),
        group=np.zeros(len(routes), dtype=np.int64),
    )
