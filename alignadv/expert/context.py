"""Per-batch privileged context of the experts: the log's pace along the route and the red lights on it.

Built once per `ScenarioBatch` (the simulator's batch carries no traffic lights, so they are read
from the scenarios here), then read by every expert step. Also the batched route look-ups the
experts share (`route_points`). Everything is arrays over batch rows; the only Python loops run
over the traffic lights of each scenario at build time, never at step time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.expert.config import ExpertConfig
from alignadv.scenario.types import RED_STATES, Scenario
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.route import ROW_SPAN_M, Route, localize

F32 = np.float32


def route_points(
    route: Route, rows: NDArray[np.integer], s: NDArray[np.floating]
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Points on the reference lines at arclengths `s` float[B, M] m of route rows `rows` [B].

    Returns (xy float32[B, M, 2] m, segment heading float32[B, M] rad); beyond either end the line is
    extended along its end segment (as MetaDrive's PointLane).
    """
    rows = np.asarray(rows, dtype=np.intp)
    nseg = route.seg_len.shape[1]
    key = rows[:, None] * ROW_SPAN_M + np.asarray(s, dtype=np.float64)
    idx = np.searchsorted(route.flat_end, key.reshape(-1), side="right").reshape(key.shape) - rows[:, None] * nseg
    idx = np.clip(idx, 0, np.maximum(route.count[rows].astype(np.intp) - 2, 0)[:, None])
    r = rows[:, None]
    along = (np.asarray(s, dtype=F32) - route.seg_cum[r, idx])[..., None]
    xy = route.seg_start[r, idx] + along * route.seg_dir[r, idx]
    return xy.astype(F32), route.seg_heading[r, idx]


@dataclass(frozen=True, eq=False)
class ExpertContext:
    """What the experts know beyond the simulator state, for B batch rows.

    log_long:   float32[B, T], metres, arclength of the logged SDC (held over invalid frames) on the
                reference line at each frame (padding frames repeat the last one).
    light_long: float32[B, S], metres, arclength of each route-controlling stop point (padding: inf).
    light_red:  bool[B, T, S], that light is red (RED_STATES) at the frame.
    """

    log_long: NDArray[np.float32]
    light_long: NDArray[np.float32]
    light_red: NDArray[np.bool_]

    @classmethod
    def build(
        cls,
        batch: ScenarioBatch,
        scenarios: Sequence[Scenario],
        config: ExpertConfig,
        groups: NDArray[np.integer] | None = None,
    ) -> ExpertContext:
        """Context for `batch`; row i plays scenarios[groups[i]] (default groups[i] = i) with any variant.

        Variants leave lights and routes alone, so lights are located once per scenario (on its first row).
        """
        b, t = batch.ego_fill.shape
        rows = np.repeat(np.arange(b), t)
        frames = np.minimum(np.tile(np.arange(t), b), np.repeat(batch.last_frame, t))
        xy = batch.ego_position[rows, batch.ego_fill[rows, frames]]
        log_long = localize(batch.route, xy, rows).long.reshape(b, t)
        group = np.arange(b) if groups is None else np.asarray(groups)
        first = np.full(len(scenarios), -1)
        first[group[::-1]] = np.arange(b)[::-1]
        per = [_route_lights(batch, int(first[g]), s, config) for g, s in enumerate(scenarios) if first[g] >= 0]
        width = max([1] + [len(p[0]) for p in per])
        g_long = np.full((len(scenarios), width), np.inf, dtype=F32)
        g_red = np.zeros((len(scenarios), t, width), dtype=bool)
        for g, (long, red) in zip(np.flatnonzero(first >= 0), per, strict=True):
            g_long[g, : len(long)] = long
            g_red[g, : red.shape[0], : len(long)] = red[:t]
        return cls(log_long=log_long, light_long=g_long[group], light_red=g_red[group])


def _route_lights(
    batch: ScenarioBatch, row: int, s: Scenario, config: ExpertConfig
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """(arclength [S'] m, red [T, S']) of the lights of `s` whose stop point controls row `row`'s route."""
    tl = s.traffic_lights
    if not len(tl):
        return np.zeros(0, F32), np.zeros((s.num_frames, 0), bool)
    loc = localize(batch.route, tl.stop_point.astype(F32), np.full(len(tl), row))
    direction = np.array([_lane_direction(s, int(i), p) for i, p in zip(tl.lane_index, tl.stop_point, strict=True)])
    route_dir = np.stack([np.cos(loc.ref_heading), np.sin(loc.ref_heading)], axis=-1)
    aligned = np.sum(direction * route_dir, axis=-1) >= config.light_heading_cos
    keep = (np.abs(loc.lat) <= config.light_lateral) & aligned
    red = np.isin(tl.state.T, [int(x) for x in RED_STATES])
    return loc.long[keep].astype(F32), red[:, keep]


def _lane_direction(s: Scenario, lane: int, point: NDArray[np.float32]) -> NDArray[np.float64]:
    """Unit direction of lane `lane` at its vertex nearest `point` ((0, 0) when the lane is unknown)."""
    if lane < 0 or lane >= len(s.map.lanes):
        return np.zeros(2)
    pts = np.asarray(s.map.lanes[lane], dtype=np.float64)
    if len(pts) < 2:
        return np.zeros(2)
    k = int(np.argmin(np.hypot(*(pts - point).T)))
    k = min(k, len(pts) - 2)
    d = pts[k + 1] - pts[k]
    n = float(np.hypot(*d))
    return d / n if n > 0 else np.zeros(2)
