"""The ego's observation vector, batched: MetaDrive 0.4.3 ScenarioEnv's `LidarStateObservation`.

`Observer(cfg, batch, scenarios)` binds an `ObservationConfig` to a `ScenarioBatch` (the static
per-row data: detector line segments, lidar target shapes) and `observer(batch, state)` returns
float32[B, cfg.dim] in [0, 1] for every environment of a `SimState`. `observe(...)` is the same
computation on explicit inputs (used by the fidelity check at arbitrary poses). Field order,
semantics and normalisations are MetaDrive's (`obs_config.layout`, docs/observation.md), so a
policy trained here runs in MetaDrive unchanged. Ray casting is in `obs_raycast`, map preparation
in `obs_map`, navigation and ego values in `obs_nav`. This module never steps the simulator.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import ScenarioValidationError
from alignadv.scenario.types import Scenario
from alignadv.sim.batch import ScenarioBatch, agents_at
from alignadv.sim.config import SimConfig
from alignadv.sim.observation.config import OBSERVATION_PRESETS, ObservationConfig, layout, observation_preset
from alignadv.sim.observation.context import (
    AgentShapes,
    AgentsInput,
    EgoInput,
    ObsContext,
    ScenarioObs,
    agent_shapes,
    gather_agents,
    prepare_scenario,
)
from alignadv.sim.observation.nav import ego_features, lateral_direction, navigation_features
from alignadv.sim.observation.raycast import cast_agents, cast_segments
from alignadv.sim.route import Route, heading_at
from alignadv.sim.state import SimState

__all__ = [
    "OBSERVATION_PRESETS",
    "ObsCache",
    "ObservationConfig",
    "Observer",
    "layout",
    "observation_preset",
    "observe",
]

_HALF_PI = 0.5 * np.pi
"""Side and lane-line detectors start at +90 deg (SideDetector.set_start_phase_offset(90))."""


def observe(
    cfg: ObservationConfig,
    route: Route,
    ctx: ObsContext,
    rows: NDArray[np.integer],
    ego: EgoInput,
    agents: AgentsInput,
) -> NDArray[np.float32]:
    """The observation of B egos, float32[B, cfg.dim] in [0, 1].

    route / ctx: the batch's reference paths and detector segments; rows int[B]: the batch row each
    ego plays; ego and agents as documented in obs_context.
    """
    out = np.zeros((len(ego.xy), cfg.dim), dtype=np.float32)
    fields = layout(cfg)
    out[:, fields["side_detector"]] = cast_segments(
        ego.xy, ego.heading, cfg.side_beams, cfg.side_range_m, ctx.side_set, rows, start_angle=_HALF_PI,
        half_width=cfg.line_half_width_m, candidates=ctx.side_cells.query(rows, ego.xy),
    )  # fmt: skip
    lat_dir = lateral_direction(route, rows, ego.long)
    out[:, fields["heading_diff"].start : fields["yaw_rate"].stop] = ego_features(
        ego.heading, ego.speed, ego.last_action, ego.prev_heading, lat_dir,
        max_speed_km_h=cfg.max_speed_km_h, max_steering=cfg.max_steering, dt=cfg.dt,
    )  # fmt: skip
    if cfg.lane_line_beams == 0:  # the 0-beam slot: lateral offset on vehicle.lane (the reference path)
        slot = ego.lat / np.float32(cfg.max_lane_width_m) + np.float32(0.5)
        out[:, fields["lane_line"]] = np.minimum(np.maximum(slot, np.float32(0.0)), np.float32(1.0))[:, None]
    else:
        assert ctx.all_set is not None and ctx.all_cells is not None
        out[:, fields["lane_line"]] = cast_segments(
            ego.xy, ego.heading, cfg.lane_line_beams, cfg.lane_line_range_m, ctx.all_set, rows, start_angle=_HALF_PI,
            half_width=cfg.line_half_width_m, candidates=ctx.all_cells.query(rows, ego.xy),
        )  # fmt: skip
    nav = navigation_features(
        route, rows, ego.xy, ego.heading, ego.long, ego.lat, heading_at(route, ego.long, rows),
        num_waypoints=cfg.num_waypoints, navi_point_dist=cfg.navi_point_dist_m,
        max_lateral_dist=cfg.max_lateral_dist_m, waypoint_lateral=cfg.waypoint_lateral,
    )  # fmt: skip
    start = fields["waypoints"].start
    out[:, start : start + nav.shape[1]] = nav
    if cfg.lidar_beams:
        if "others" in fields:
            out[:, fields["others"]] = surrounding_vehicles(cfg, ego, agents)
        out[:, fields["lidar"]] = cast_agents(
            ego.xy, ego.heading, cfg.lidar_beams, cfg.lidar_range_m, agents.xy, agents.yaw, agents.half_length,
            agents.half_width, agents.is_disc, agents.visible, reach=agents.reach,
        )  # fmt: skip
    return out


def surrounding_vehicles(cfg: ObservationConfig, ego: EgoInput, agents: AgentsInput) -> NDArray[np.float32]:
    """`Lidar.get_surrounding_vehicles_info`: the k nearest vehicles within range, 4 values each.

    Relative position (forward, left) / range and relative velocity (km/h, ego frame) / max speed,
    each as clip((x + 1) / 2); vehicles not found give 0. float32[B, 4k].
    """
    k, rng = cfg.lidar_num_others, np.float32(cfg.lidar_range_m)
    rel = agents.xy - ego.xy[:, None, :]
    dist = np.hypot(rel[..., 0], rel[..., 1])
    dist = np.where(agents.visible & agents.is_vehicle & (dist - agents.reach <= rng), dist, np.inf)
    order = np.argsort(dist, axis=1, kind="stable")[:, :k]
    rows = np.arange(len(dist))[:, None]
    found = np.isfinite(dist[rows, order])
    ch, sh = np.cos(ego.heading)[:, None], np.sin(ego.heading)[:, None]
    r = rel[rows, order]
    dv = (agents.velocity[rows, order] - ego.velocity[:, None, :]) * np.float32(3.6)
    vmax = np.float32(cfg.max_speed_km_h)
    vals = np.stack(
        [
            (ch * r[..., 0] + sh * r[..., 1]) / rng,
            (-sh * r[..., 0] + ch * r[..., 1]) / rng,
            (ch * dv[..., 0] + sh * dv[..., 1]) / vmax,
            (-sh * dv[..., 0] + ch * dv[..., 1]) / vmax,
        ],
        axis=-1,
    )
    out = np.zeros((len(dist), k, 4), dtype=np.float32)
    out[:, : vals.shape[1]] = np.clip((vals + 1.0) / 2.0, 0.0, 1.0) * found[..., None]
    return out.reshape(len(dist), 4 * k)


class ObsCache:
    """LRU of `ScenarioObs` by (scenario id, config); the map preparation runs once per scenario."""

    def __init__(self, max_items: int = 4096) -> None:
        self.max_items = max_items
        self._items: OrderedDict[tuple[str, ObservationConfig], ScenarioObs] = OrderedDict()

    def get(self, s: Scenario, cfg: ObservationConfig) -> ScenarioObs:
        key = (s.id, cfg)
        item = self._items.get(key)
        if item is None:
            item = prepare_scenario(s, cfg)
            self._items[key] = item
            while len(self._items) > self.max_items:
                self._items.popitem(last=False)
        self._items.move_to_end(key)
        return item


class Observer:
    """An `ObservationConfig` bound to one `ScenarioBatch` (row i of the batch = scenarios[i])."""

    def __init__(
        self,
        cfg: ObservationConfig,
        batch: ScenarioBatch,
        scenarios: Sequence[Scenario],
        *,
        sim_config: SimConfig | None = None,
        cache: ObsCache | None = None,
    ) -> None:
        if tuple(s.id for s in scenarios) != batch.ids:
            raise ScenarioValidationError("scenarios", "Observer scenarios must be the batch's rows, in order")
        cache = cache or ObsCache()
        self.cfg = cfg
        self.ctx = ObsContext([cache.get(s, cfg) for s in scenarios], cfg)
        sim_config = sim_config or SimConfig()
        self.shapes: AgentShapes = agent_shapes(
            batch.agent_type, batch.agent_size, batch.valid, batch.position, batch.heading,
            metadrive=cfg.metadrive_shapes, min_object_frames=sim_config.min_object_valid_frames,
        )  # fmt: skip
        self._rows: NDArray[np.integer] | None = None
        self._rows_shapes: AgentShapes | None = None

    @property
    def dim(self) -> int:
        return self.cfg.dim

    def refresh_row(self, batch: ScenarioBatch, row: int, sim_config: SimConfig) -> None:
        """Recompute the lidar shapes of batch row `row` after its agent logs changed (`ScenarioPool.show`)."""
        one = agent_shapes(
            batch.agent_type[row : row + 1], batch.agent_size[row : row + 1], batch.valid[row : row + 1],
            batch.position[row : row + 1], batch.heading[row : row + 1],
            metadrive=self.cfg.metadrive_shapes, min_object_frames=sim_config.min_object_valid_frames,
        )  # fmt: skip
        for name in one.__dataclass_fields__:
            getattr(self.shapes, name)[row] = getattr(one, name)[0]
        self.shapes.__dict__.pop("_frozen_index", None)
        self._rows, self._rows_shapes = None, None

    def _shapes_of(self, rows: NDArray[np.integer]) -> AgentShapes:
        """The lidar shapes of `rows` (cached: rows only change when sub-environments reset)."""
        if self._rows is None or len(self._rows) != len(rows) or not np.array_equal(self._rows, rows):
            self._rows, self._rows_shapes = np.array(rows), self.shapes.take(rows)
        assert self._rows_shapes is not None
        return self._rows_shapes

    def __call__(self, batch: ScenarioBatch, state: SimState) -> NDArray[np.float32]:
        """float32[B, dim] for the environments of `state` (their current frame and pose)."""
        rows = state.row
        frame = agents_at(batch, rows, state.t)
        shapes = self.shapes if state.identity_rows else self._shapes_of(rows)
        xy = np.stack([frame.x, frame.y], axis=-1)
        vel = np.stack([frame.vx, frame.vy], axis=-1)
        agents = gather_agents(shapes, xy, frame.heading, vel, state.present, state.t)
        ego = EgoInput(
            xy=state.ego_xy, heading=state.heading, speed=state.speed, velocity=state.velocity,
            last_action=np.stack([state.steering, state.throttle], axis=1), prev_heading=state.prev_heading,
            long=state.route_long, lat=state.route_lat,
        )  # fmt: skip
        return observe(self.cfg, batch.route, self.ctx, rows, ego, agents)
