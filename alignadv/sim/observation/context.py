"""Inputs of the observation: per-scenario static data, its padded batch, and per-step ego/agent views.

`prepare_scenario` turns one `Scenario` into a `ScenarioObs` (its detector line segments) once;
callers cache it by scenario id. `ObsContext` pads M of them, one per `ScenarioBatch` row (the
reference path comes from the batch's `Route`). `agent_shapes` fixes what the lidar sees of each
background agent (MetaDrive's object classes or the logged boxes) and `gather_agents` combines
that with the agents' states at each environment's current frame. Shapes: B environments, M batch
rows, N agents, T frames; metres, radians, m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import ScenarioValidationError
from alignadv.scenario.types import AgentType, Scenario
from alignadv.sim.observation.cells import CellIndex
from alignadv.sim.observation.config import ObservationConfig
from alignadv.sim.observation.map import DetectorSegments, build_detector_segments
from alignadv.sim.observation.raycast import SegmentSet

# MetaDrive 0.4.3 object classes as the lidar sees them: (length, width) in metres.
VEHICLE_CLASSES: tuple[tuple[float, float, float], ...] = (
    (4.0, 4.3, 1.7),  # length <= 4 m: SVehicle
    (5.2, 4.6, 1.85),  # <= 5.2 m: MVehicle
    (6.2, 4.87, 2.046),  # <= 6.2 m: LVehicle
    (np.inf, 5.74, 2.3),  # XLVehicle
)
"""(max logged length, box length, box width) of `get_vehicle_type`'s classes."""
PEDESTRIAN_RADIUS_M = 0.35
CYCLIST_BOX_M = (0.4, 1.75)
CONE_RADIUS_M = 0.2
BARRIER_BOX_M = (0.3, 2.0)
"""TrafficBarrier: 0.3 m along its heading, 2 m across (BaseObject frame, no vehicle -90 deg offset)."""


@dataclass(frozen=True, eq=False)
class ScenarioObs:
    """One scenario's static observation data: the line segments its detectors can hit."""

    scenario_id: str
    segments: DetectorSegments
    route: NDArray[np.float32]


def prepare_scenario(s: Scenario, cfg: ObservationConfig) -> ScenarioObs:
    """Build the static observation data of `s` (tens of ms; cache it by `s.id`)."""
    segs = build_detector_segments(
        s, region_m=cfg.map_region_m, corridor_m=cfg.corridor_m, merge_tolerance_m=cfg.merge_tolerance_m
    )
    return ScenarioObs(s.id, segs, s.route)


def _pad_segments(items: list[NDArray[np.float32]]) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    cap = max(1, max(len(x) for x in items))
    out = np.zeros((len(items), cap, 2, 2), dtype=np.float32)
    mask = np.zeros((len(items), cap), dtype=bool)
    for i, seg in enumerate(items):
        out[i, : len(seg)] = seg
        mask[i, : len(seg)] = True
    return out, mask


class ObsContext:
    """M `ScenarioObs` padded, one per `ScenarioBatch` row.

    solid:  float32[M, S1, 2, 2] continuous-line pieces, solid_mask bool[M, S1];
    broken: float32[M, S2, 2, 2] dashes, broken_mask bool[M, S2] (metres, scenario frame);
    side_set / all_set: the same as `obs_raycast.SegmentSet`s (side detector / lane-line detector, the
    latter only with lane-line beams), side_cells / all_cells their `obs_cells.CellIndex`es.
    """

    def __init__(self, items: list[ScenarioObs], cfg: ObservationConfig) -> None:
        if not items:
            raise ScenarioValidationError("scenarios", "an ObsContext needs at least one scenario")
        self.scenario_ids = tuple(x.scenario_id for x in items)
        self.solid, self.solid_mask = _pad_segments([x.segments.solid for x in items])
        self.broken, self.broken_mask = _pad_segments([x.segments.broken for x in items])
        routes = [x.route for x in items]
        self.side_set = SegmentSet.build(self.solid, self.solid_mask)
        reach = cfg.side_range_m + cfg.line_half_width_m
        self.side_cells = CellIndex.build([x.segments.solid for x in items], routes, reach, stride=self.side_set.slots)
        self.all_set: SegmentSet | None = None
        self.all_cells: CellIndex | None = None
        if cfg.lane_line_beams:  # continuous pieces and dashes together: what the lane-line detector sees
            self.all_set = self.side_set.concat(SegmentSet.build(self.broken, self.broken_mask))
            pad = np.float32(np.nan)  # padding slots must not be listed in any cell (NaN is never near)
            solid = np.where(self.solid_mask[..., None, None], self.solid, pad)
            broken = np.where(self.broken_mask[..., None, None], self.broken, pad)
            both = [np.concatenate([solid[i], broken[i]]) for i in range(len(items))]
            self.all_cells = CellIndex.build(both, routes, cfg.lane_line_range_m + cfg.line_half_width_m,
                                             stride=self.all_set.slots)  # fmt: skip

    def __len__(self) -> int:
        return len(self.scenario_ids)


@dataclass(frozen=True, eq=False)
class EgoInput:
    """The ego as the observation needs it (B rows).

    xy: float32[B, 2] m; heading: float32[B] rad; speed: float32[B] m/s (>= 0);
    velocity: float32[B, 2] m/s, world frame, the body's actual velocity (MetaDrive's `vehicle.velocity`, which
    includes sideslip; the relative velocities of the surrounding vehicles are taken against it);
    last_action: float32[B, 2], the last [steering, throttle_brake] command in [-1, 1] (0 after reset);
    prev_heading: float32[B] rad, the heading one step earlier (= heading after reset);
    long, lat: float32[B] m, the localisation on the reference path (route.localize; lat right +).
    """

    xy: NDArray[np.float32]
    heading: NDArray[np.float32]
    speed: NDArray[np.float32]
    velocity: NDArray[np.float32]
    last_action: NDArray[np.float32]
    prev_heading: NDArray[np.float32]
    long: NDArray[np.float32]
    lat: NDArray[np.float32]


@dataclass(frozen=True, eq=False)
class AgentShapes:
    """What the lidar sees of each background agent, fixed per scenario (all [B, N]).

    half_length / half_width: metres (half_length is the radius of a disc); reach: bounding radius (m);
    is_disc, is_vehicle;
    detectable: the agent can appear at all; frozen: placed once at its first valid pose and kept
    there (MetaDrive's static traffic objects), with frozen_xy [B, N, 2], frozen_yaw, first_valid (frame).
    """

    half_length: NDArray[np.float32]
    half_width: NDArray[np.float32]
    reach: NDArray[np.float32]
    is_disc: NDArray[np.bool_]
    is_vehicle: NDArray[np.bool_]
    detectable: NDArray[np.bool_]
    frozen: NDArray[np.bool_]
    frozen_xy: NDArray[np.float32]
    frozen_yaw: NDArray[np.float32]
    first_valid: NDArray[np.int64]

    @property
    def frozen_index(self) -> NDArray[np.intp]:
        """Flat indices (into [B * N]) of the frozen entries, computed once per AgentShapes."""
        idx = self.__dict__.get("_frozen_index")
        if idx is None:
            idx = np.flatnonzero(self.frozen.reshape(-1))
            object.__setattr__(self, "_frozen_index", idx)
        return idx

    def take(self, rows: NDArray[np.integer]) -> AgentShapes:
        """The shapes of batch rows `rows` (one per environment)."""
        return AgentShapes(**{k: getattr(self, k)[rows] for k in self.__dataclass_fields__})


@dataclass(frozen=True, eq=False)
class AgentsInput:
    """Background agents at each row's current frame (all [B, N], xy/velocity [B, N, 2])."""

    xy: NDArray[np.float32]
    yaw: NDArray[np.float32]
    velocity: NDArray[np.float32]
    half_length: NDArray[np.float32]
    half_width: NDArray[np.float32]
    reach: NDArray[np.float32]
    is_disc: NDArray[np.bool_]
    is_vehicle: NDArray[np.bool_]
    visible: NDArray[np.bool_]


def agent_shapes(
    agent_type: NDArray[np.integer],
    size: NDArray[np.float32],
    valid: NDArray[np.bool_],
    position: NDArray[np.float32],
    heading: NDArray[np.float32],
    *,
    metadrive: bool,
    min_object_frames: int = 20,
) -> AgentShapes:
    """Lidar shapes of padded background agents: type int[B, N], size float32[B, N, 3] (l, w, h),
    valid bool[B, N, T], position float32[B, N, T, 2], heading float32[B, N, T]; padding rows are
    not valid anywhere. With `metadrive`, ScenarioTrafficManager's rules (module constants)."""
    length, width = size[..., 0].astype(np.float32), size[..., 1].astype(np.float32)
    n_valid = valid.sum(-1)
    first = np.argmax(valid, axis=-1)
    rows = np.indices(first.shape)
    f32 = np.float32
    is_veh = agent_type == AgentType.VEHICLE
    if not metadrive:
        zeros = np.zeros(first.shape, dtype=bool)
        return AgentShapes(
            (length / 2).astype(f32),
            (width / 2).astype(f32),
            (np.hypot(length, width) / 2).astype(f32),
            zeros,
            is_veh,
            n_valid > 0,
            zeros,
            np.zeros((*first.shape, 2), f32),
            np.zeros(first.shape, f32),
            first,
        )
    hl, hw = np.zeros(first.shape, f32), np.zeros(first.shape, f32)
    lower = -np.inf
    for upper, box_l, box_w in VEHICLE_CLASSES:
        pick = is_veh & (length > lower) & (length <= upper)
        hl, hw, lower = np.where(pick, f32(box_l / 2), hl), np.where(pick, f32(box_w / 2), hw), upper
    ped = agent_type == AgentType.PEDESTRIAN
    cyc = agent_type == AgentType.CYCLIST
    obj = (agent_type == AgentType.OTHER) & (n_valid >= min_object_frames)
    barrier = obj & (np.maximum(length, width) > 1.0)
    cone = obj & ~barrier
    hl = np.select(
        [ped, cyc, cone, barrier],
        [f32(PEDESTRIAN_RADIUS_M), f32(CYCLIST_BOX_M[0] / 2), f32(CONE_RADIUS_M), f32(BARRIER_BOX_M[0] / 2)],
        hl,
    )
    hw = np.select(
        [ped, cyc, cone, barrier],
        [f32(PEDESTRIAN_RADIUS_M), f32(CYCLIST_BOX_M[1] / 2), f32(CONE_RADIUS_M), f32(BARRIER_BOX_M[1] / 2)],
        hw,
    )
    detectable = (is_veh | ped | cyc | obj) & (n_valid > 0)
    disc = ped | cone
    return AgentShapes(
        half_length=hl.astype(f32),
        half_width=hw.astype(f32),
        reach=np.where(disc, hl, np.hypot(hl, hw)).astype(f32),
        is_disc=disc,
        is_vehicle=is_veh,
        detectable=detectable,
        frozen=obj,
        frozen_xy=position[(*rows, first)].astype(f32),
        frozen_yaw=heading[(*rows, first)].astype(f32),
        first_valid=first,
    )


def gather_agents(
    shapes: AgentShapes,
    xy: NDArray[np.float32],
    yaw: NDArray[np.float32],
    velocity: NDArray[np.float32],
    shown: NDArray[np.bool_],
    t: NDArray[np.integer],
) -> AgentsInput:
    """The lidar's view of the agents at frame t[b]: their logged states xy [B, N, 2], yaw [B, N],
    velocity [B, N, 2] and whether the simulator shows them (`SimState.present`) [B, N]; frozen
    objects stay at their first valid pose from that frame on (MetaDrive's static traffic objects)."""
    idx = shapes.frozen_index
    if len(idx):  # overwrite just the frozen entries (np.where over [B, N] costs ~10 ns per element)
        n = shapes.frozen.shape[1]
        xy, yaw, velocity, shown = xy.copy(), yaw.copy(), velocity.copy(), shown.copy()
        xy.reshape(-1, 2)[idx] = shapes.frozen_xy.reshape(-1, 2)[idx]
        yaw.reshape(-1)[idx] = shapes.frozen_yaw.reshape(-1)[idx]
        velocity.reshape(-1, 2)[idx] = 0.0
        shown.reshape(-1)[idx] = shapes.first_valid.reshape(-1)[idx] <= np.asarray(t)[idx // n]
    return AgentsInput(
        xy, yaw, velocity, shapes.half_length, shapes.half_width, shapes.reach, shapes.is_disc, shapes.is_vehicle,
        shapes.detectable & shown,
    )  # fmt: skip
