"""Forecasting baselines the forecaster must beat: constant velocity and lane following.

- constant velocity: the agent keeps its current velocity (one mode; K copies);
- lane following: the agent is projected on the lanes whose centre line passes within 3 m of it running
  its way (heading within 45°), and follows each lane and every successor branch (the map's lane graph,
  depth-first) at its current speed; the branches are the modes (nearest start lane first), padded to K with
  the first branch at speed factors 0.5, 0.75, 1.25, 1.5, ... Positions in the agent frame at c, metres.
Pure NumPy over one scenario's lanes.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from alignadv.generator.features import Features
from alignadv.scenario.types import DT, Scenario, wrap_angle

SPEED_FACTORS = (1.0, 0.5, 0.75, 1.25, 1.5, 0.25, 1.75, 2.0)


def constant_velocity(f: Features, k: int) -> NDArray[np.float64]:
    """float64[B, k, F, 2]: every mode the constant-velocity extrapolation."""
    v = f.agent[:, -1, 4:6].astype(np.float64) * 10.0  # agent frame, m/s
    steps = np.arange(1, f.future.shape[1] + 1) * DT
    traj = v[:, None, :] * steps[None, :, None]
    return np.repeat(traj[:, None], k, axis=1)


def _polylines(s: Scenario) -> list[NDArray[np.float64]]:
    pl = s.map.lanes
    return [np.asarray(pl.points[pl.offsets[i] : pl.offsets[i + 1]], np.float64) for i in range(len(pl))]


def _branches(start: int, pts0: NDArray, succ: Mapping[int, list[int]], lanes: list[NDArray], need: float,
              limit: int) -> list[NDArray]:  # fmt: skip
    """Polylines from `pts0` (the rest of the start lane) along successors until `need` metres, depth-first."""
    out: list[NDArray] = []
    stack = [(start, pts0, float(np.linalg.norm(np.diff(pts0, axis=0), axis=1).sum()), 0)]
    while stack and len(out) < limit:
        lane, path, length, depth = stack.pop()
        nxt = succ.get(lane, [])
        if length >= need or not nxt or depth > 8:
            out.append(path)
            continue
        for j in reversed(nxt):
            cont = lanes[j]
            if len(cont) < 2:
                continue
            seg = float(np.linalg.norm(np.diff(cont, axis=0), axis=1).sum())
            stack.append((j, np.concatenate([path, cont[1:]]), length + seg, depth + 1))
    return out


def _along(path: NDArray, distances: NDArray) -> NDArray:
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    d = np.minimum(distances, arc[-1])
    pts = np.stack([np.interp(d, arc, path[:, 0]), np.interp(d, arc, path[:, 1])], -1)
    over = distances - d  # beyond the path's end: straight on along its last direction
    if len(path) > 1 and np.any(over > 0):
        tail = (path[-1] - path[-2]) / max(seg[-1], 1e-9)
        pts = pts + over[:, None] * tail
    return pts


def lane_following(f: Features, scenarios: Mapping[str, Scenario], k: int) -> NDArray[np.float64]:
    """float64[B, k, F, 2]: lane-graph futures at the current speed (module docstring)."""
    b, steps = f.size, f.future.shape[1]
    out = np.zeros((b, k, steps, 2))
    cv = constant_velocity(f, 1)[:, 0]
    cache: dict[str, tuple[list[NDArray], dict[int, list[int]]]] = {}
    for i in range(b):
        s = scenarios[f.scenario[i]]
        if s.id not in cache:
            succ: dict[int, list[int]] = {}
            for a, c in np.asarray(s.map.lane_successors).reshape(-1, 2):
                succ.setdefault(int(a), []).append(int(c))
            cache[s.id] = (_polylines(s), succ)
        lanes, succ = cache[s.id]
        o, hd, v = f.origin[i], float(f.heading[i]), float(f.speed[i])
        dist = v * DT * np.arange(1, steps + 1)
        starts = []
        for j, pts in enumerate(lanes):
            if len(pts) < 2:
                continue
            dd = np.linalg.norm(pts - o, axis=1)
            q = int(np.argmin(dd))
            if dd[q] > 3.0:
                continue
            a, c = pts[max(q - 1, 0)], pts[min(q + 1, len(pts) - 1)]
            if abs(wrap_angle(np.arctan2(c[1] - a[1], c[0] - a[0]) - hd)) > np.radians(45):
                continue
            starts.append((float(dd[q]), j, q))
        paths: list[NDArray] = []
        for _, j, q in sorted(starts)[:3]:
            rest = (
                np.concatenate([o[None], lanes[j][q + 1 :]]) if q + 1 < len(lanes[j]) else np.stack([o, lanes[j][-1]])
            )
            paths += _branches(j, rest, succ, lanes, float(dist[-1]) + 5.0, k)
        rot = np.array([[np.cos(hd), np.sin(hd)], [-np.sin(hd), np.cos(hd)]])
        modes = [(_along(p, dist) - o) @ rot.T for p in paths[:k]]
        if not modes:  # no lane of its way nearby: constant velocity
            modes = [cv[i]]
        first = paths[0] if paths else None
        for factor in SPEED_FACTORS[1:]:
            if len(modes) >= k:
                break
            modes.append(((_along(first, dist * factor) - o) @ rot.T) if first is not None else cv[i] * factor)
        while len(modes) < k:
            modes.append(modes[len(modes) % max(1, len(modes))])
        out[i] = np.asarray(modes[:k])
    return out
