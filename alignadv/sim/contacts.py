"""What the ego touches at one step: background agents (crashes, TTC) and lines / road edges.

Which agents are in the scene follows ScenarioTrafficManager (MetaDrive 0.4.3): a log track is
shown while it is valid; VEHICLE, PEDESTRIAN and CYCLIST tracks always qualify, OTHER objects
only when they are cones or barriers (`ScenarioBatch.agent_spawnable`) with >= `min_object_valid_frames`
valid frames, UNSET never; a VEHICLE is
not spawned while its centre is inside ±spawn_forward × ±spawn_side of the ego (ego frame), and
once present stays until it becomes invalid (`filter_overlapping_car`). Pair tests run on one
compacted list of near (agent, environment) pairs per step (no Python loops); lines and edges are
looked up in the batch's boundary grid. Pure functions of their arguments.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import AgentType
from alignadv.sim.batch import AgentFrame, BoundaryKind, ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.geometry import (
    box_segment_distance,
    circle_may_collide,
    distance_to_segments,
    ego_overlaps,
    sat_overlap,
    swept_sat_ttc,
)
from alignadv.sim.state import SimState

F32 = np.float32
# plain ints: enum attribute lookups are slow in the per-step code
VEHICLE, PEDESTRIAN, CYCLIST, OTHER = (
    int(AgentType.VEHICLE),
    int(AgentType.PEDESTRIAN),
    int(AgentType.CYCLIST),
    int(AgentType.OTHER),
)
NO_LINE, WHITE, YELLOW, EDGE = (
    int(BoundaryKind.NONE),
    int(BoundaryKind.WHITE_LINE),
    int(BoundaryKind.YELLOW_LINE),
    int(BoundaryKind.ROAD_EDGE),
)


def eligible_agents(batch: ScenarioBatch, rows: NDArray[np.int32], config: SimConfig) -> NDArray[np.bool_]:
    """bool[B, N]: agents ScenarioEnv spawns at all (vehicles, humans, OTHER objects valid >= min frames)."""
    kind = batch.agent_type[rows]
    counts = batch.agent_valid_count[rows]
    return batch.agent_spawnable[rows] & ((kind != OTHER) | (counts >= config.min_object_valid_frames))


def ego_half_extent(batch: ScenarioBatch, rows: NDArray[np.int32], config: SimConfig) -> NDArray[np.float32]:
    """float32[B, 2], half (length, width) of the ego box (config.ego_box)."""
    if config.ego_box == "log":
        return (batch.ego_log_size[rows] * 0.5).astype(F32)
    v = config.vehicle
    return np.broadcast_to(np.array([v.metadrive_length, v.metadrive_width], dtype=F32) * 0.5, (len(rows), 2))


@dataclass(frozen=True)
class Ego:
    """The moved ego: centre xy [B, 2] m, (cos, sin) [B, 2], half extents [B, 2] m, speed [B] m/s and
    velocity [B, 2] m/s (world frame; with sideslip under the raycast dynamics)."""

    xy: NDArray[np.float32]
    cs: NDArray[np.float32]
    half: NDArray[np.float32]
    speed: NDArray[np.float32]
    velocity: NDArray[np.float32]


def in_spawn_box(dx: NDArray, dy: NDArray, cos: NDArray, sin: NDArray, config: SimConfig) -> NDArray[np.bool_]:
    """An agent centre at (dx, dy) m from the ego (heading cos / sin, broadcasting) lies inside
    ±spawn_forward × ±spawn_side of the ego frame, where MetaDrive does not spawn a log vehicle."""
    fwd = dx * cos + dy * sin
    side = dy * cos - dx * sin
    return (np.abs(fwd) < config.spawn_forward) & (np.abs(side) < config.spawn_side)


def presence(
    frame: AgentFrame,
    present: NDArray[np.bool_],
    eligible: NDArray[np.bool_],
    ego: Ego,
    config: SimConfig,
    dx: NDArray[np.float32],
    dy: NDArray[np.float32],
    d2: NDArray[np.float32],
) -> NDArray[np.bool_]:
    """Agents present at this frame: valid and eligible, and already present or outside the spawn box.

    dx, dy, d2 [B, N] (C-contiguous): agent centre minus ego centre (m) and its squared norm.
    """
    shown = frame.valid & eligible
    if not config.filter_overlapping_car:
        return shown
    new = shown & ~present & (d2 < config.spawn_forward**2 + config.spawn_side**2) & (frame.type == VEHICLE)
    idx = np.flatnonzero(new)
    if not len(idx):
        return shown
    b = idx // new.shape[1]
    blocked = in_spawn_box(np.take(dx, idx), np.take(dy, idx), ego.cs[b, 0], ego.cs[b, 1], config)
    out = shown.copy()
    out.reshape(-1)[idx[blocked]] = False
    return out


@dataclass(frozen=True)
class Contacts:
    crash_vehicle: NDArray[np.bool_]
    crash_human: NDArray[np.bool_]
    crash_object: NDArray[np.bool_]
    collided: NDArray[np.int32]
    on_white: NDArray[np.bool_]
    on_yellow: NDArray[np.bool_]
    on_edge: NDArray[np.bool_]
    ttc: NDArray[np.float32]


@dataclass(frozen=True)
class _Pairs:
    """Near (environment, agent) pairs, flattened: idx = b * N + m, sorted by b."""

    idx: NDArray[np.intp]
    b: NDArray[np.intp]
    dx: NDArray[np.float32]
    dy: NDArray[np.float32]
    reach: NDArray[np.float32]

    def subset(self, k: NDArray[np.intp]) -> _Pairs:
        return _Pairs(self.idx[k], self.b[k], self.dx[k], self.dy[k], self.reach[k])


_F = NDArray[np.float32]
_Boxes = tuple[_F, _F, _F, _F, _F, _F, _F, _F]


def _pair_boxes(frame: AgentFrame, ego: Ego, p: _Pairs) -> _Boxes:
    """(c1, s1, hl1, hw1, c2, s2, hl2, hw2) of the ego and agent boxes of the pairs."""
    h = np.take(frame.heading, p.idx)
    half = np.take(frame.half.reshape(-1, 2), p.idx, axis=0)
    b = p.b
    return ego.cs[b, 0], ego.cs[b, 1], ego.half[b, 0], ego.half[b, 1], np.cos(h), np.sin(h), half[:, 0], half[:, 1]


def _min_ttc(frame: AgentFrame, ego: Ego, config: SimConfig, p: _Pairs) -> NDArray[np.float32]:
    """Per-environment minimum box TTC over the near pairs, inf where none."""
    ttc = np.full(len(ego.xy), np.inf, dtype=F32)
    vel = np.take(frame.vel.reshape(-1, 2), p.idx, axis=0)
    wx = vel[:, 0] - ego.velocity[p.b, 0]
    wy = vel[:, 1] - ego.velocity[p.b, 1]
    k = np.flatnonzero(circle_may_collide(p.dx, p.dy, wx, wy, p.reach, config.ttc_horizon))
    if not len(k):
        return ttc
    q = p.subset(k)
    pair = swept_sat_ttc(q.dx, q.dy, wx[k], wy[k], *_pair_boxes(frame, ego, q), config.ttc_horizon)
    rows, start = np.unique(q.b, return_index=True)  # b is sorted (flatnonzero order)
    ttc[rows] = np.minimum.reduceat(pair, start)
    return ttc


@dataclass(frozen=True)
class AgentContacts:
    """Ego vs agents at one step: crash_vehicle / crash_human / crash_object bool [B], the first collided slot
    int32 [B] (-1: none), min TTC float32 [B] s, and `vehicle_hits` intp[H]: the flat indices b · N + m of every
    overlapping (environment, VEHICLE) pair (what the contact response needs)."""

    crash_vehicle: NDArray[np.bool_]
    crash_human: NDArray[np.bool_]
    crash_object: NDArray[np.bool_]
    collided: NDArray[np.int32]
    ttc: NDArray[np.float32]
    vehicle_hits: NDArray[np.intp]


def agent_contacts(
    frame: AgentFrame,
    present: NDArray[np.bool_],
    ego: Ego,
    config: SimConfig,
    dx: NDArray[np.float32],
    dy: NDArray[np.float32],
    d2: NDArray[np.float32],
) -> AgentContacts:
    """Ego vs present agents on one compacted list of near pairs: crash flags, first collided slot, min TTC."""
    nb, n = present.shape
    reach = np.hypot(ego.half[:, 0], ego.half[:, 1])[:, None] + frame.radius
    radius = np.maximum(reach, F32(config.ttc_radius)) if config.compute_ttc else reach
    idx = np.flatnonzero(present & (d2 < radius * radius))
    p = _Pairs(idx, idx // n, np.take(dx, idx), np.take(dy, idx), np.take(reach, idx))
    close = p.subset(np.flatnonzero(np.take(d2, idx) < p.reach * p.reach))
    hit = close.subset(np.flatnonzero(sat_overlap(close.dx, close.dy, *_pair_boxes(frame, ego, close))))
    ttc = _min_ttc(frame, ego, config, p) if config.compute_ttc else np.full(nb, np.inf, F32)
    kind = np.take(frame.type, hit.idx)
    vehicle = kind == VEHICLE
    crash_vehicle = np.bincount(hit.b[vehicle], minlength=nb) > 0
    crash_human = np.bincount(hit.b[(kind == PEDESTRIAN) | (kind == CYCLIST)], minlength=nb) > 0
    crash_object = np.bincount(hit.b[kind == OTHER], minlength=nb) > 0
    collided = np.full(nb, -1, dtype=np.int32)
    rows_hit, first = np.unique(hit.b, return_index=True)
    collided[rows_hit] = hit.idx[first] - rows_hit * n
    return AgentContacts(crash_vehicle, crash_human, crash_object, collided, ttc, hit.idx[vehicle])


def boundary_contacts(
    batch: ScenarioBatch, rows: NDArray[np.int32], ego: Ego, config: SimConfig
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """(on white line or edge, on yellow line, on road edge) [B]: ego box vs the boundary segments of its grid cell."""
    grid = batch.boundary_grid
    reach = np.hypot(ego.half[:, 0], ego.half[:, 1]) + config.lane_line_half_width
    if np.all(reach <= grid.inflate):
        slots = grid.query(rows, ego.xy)
    else:  # an ego box larger than the grid margin: test every segment of the row
        slots = np.broadcast_to(
            np.arange(batch.boundary.shape[1], dtype=np.int32), (len(rows), batch.boundary.shape[1])
        )
    n_seg = batch.boundary_table.shape[1]
    flat = rows[:, None].astype(np.intp) * n_seg + np.maximum(slots, 0)
    table = np.take(batch.boundary_table.reshape(-1, 6), flat, axis=0)  # [B, K, 6]
    kind = np.where(slots >= 0, table[..., 5], F32(NO_LINE))
    half = np.stack([table[..., 4], np.full_like(table[..., 4], config.lane_line_half_width)], axis=-1)
    touch = ego_overlaps(ego.xy, ego.cs, ego.half, table[..., 0:2], half, kind != NO_LINE, cs=table[..., 2:4])
    on_edge = (touch & (kind == EDGE)).any(axis=1)
    on_yellow = (touch & (kind == YELLOW)).any(axis=1)
    return (touch & (kind == WHITE)).any(axis=1) | on_edge, on_yellow, on_edge


def contacts(
    batch: ScenarioBatch,
    rows: NDArray[np.int32],
    frame: AgentFrame,
    present: NDArray[np.bool_],
    ego: Ego,
    config: SimConfig,
    dx: NDArray[np.float32],
    dy: NDArray[np.float32],
    d2: NDArray[np.float32],
    agents: AgentContacts | None = None,
) -> Contacts:
    """Ego box vs present agents (crashes, TTC) and vs boundary segments (lines, edges).

    `agents`: the agent half already computed (`agent_contacts`, e.g. before the contact response moved the ego)."""
    if agents is None:
        agents = agent_contacts(frame, present, ego, config, dx, dy, d2)
    a = agents
    nb = len(rows)
    on_white = on_yellow = on_edge = np.zeros(nb, dtype=bool)
    if config.on_lane_line_check or config.out_of_road_on_road_edge:
        on_white, on_yellow, on_edge = boundary_contacts(batch, rows, ego, config)
    return Contacts(a.crash_vehicle, a.crash_human, a.crash_object, a.collided, on_white, on_yellow, on_edge, a.ttc)


def road_edge_distance(
    batch: ScenarioBatch, state: SimState, config: SimConfig, *, box: bool = True
) -> NDArray[np.float32]:
    """Metres from each ego (its box, or its centre with box=False) to the nearest road edge of its map, inf if none.

    An on-demand query over all of the row's edges (not used by `step`; out-of-road follows ScenarioEnv's
    lateral rule, `out_of_road_on_road_edge` is the stricter per-step option).
    """
    rows = state.row
    segs, mask = batch.edges[rows], batch.edge_mask[rows]
    if not box:
        return distance_to_segments(state.ego_xy, segs, mask)
    size = 2.0 * ego_half_extent(batch, rows, config)
    dist = box_segment_distance(state.ego_xy[:, None], state.heading[:, None], size[:, None], segs)
    return np.min(np.where(mask, dist, np.inf), axis=1, initial=np.inf).astype(F32)
