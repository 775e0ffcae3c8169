"""`ScenarioBatch`: B scenarios as padded, read-only arrays, the static input of the simulator.

Built once per set of scenarios (`ScenarioBatch.from_scenarios`), then read by every step; the
step never touches a `Scenario` again. Per-scenario preprocessing (adversarial variant, MetaDrive
reference line, map segments, corridor filter) is cached per (scenario id, variant id, start,
corridor) in an explicit `RowCache`, so rebuilding batches over a scenario library is cheap.

Episode start: MetaDrive ScenarioEnv spawns the ego at frame 0 of the log (its velocity, heading
and position there) and the reference runs end at frame T − 1; `start="first"` (default) does the
same, `start="current"` uses `Scenario.current_index`, and an int names the frame. When the SDC
is not valid at that frame, the first valid frame after it is used.

Background agents are every track except the SDC valid at or after the start frame, padded to N;
agent arrays are stored frame-major (`agent_xy[B, T, N, 2]`, `agent_heading[B, T, N]`,
`agent_vel[B, T, N, 2]`, `agent_valid[B, T, N]`) so one frame of all agents is one contiguous read;
`position`, `heading`, `velocity`, `valid` are [B, N, T, ...] views of them, and `agents_at` gathers
one frame. Lines and road edges are
resampled every 2 m exactly as MetaDrive's ScenarioBlock builds its contact boxes, and indexed by
a uniform grid (`spatial.py`). This module must never run simulation logic.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import ScenarioValidationError
from alignadv.scenario.types import AdversarialVariant, AgentType, Scenario, apply_variant
from alignadv.sim.geometry import segments_as_boxes
from alignadv.sim.map_segments import BoundaryKind, boundary_segments, polyline_segments
from alignadv.sim.route import Route, checkpoints, metadrive_reference_line
from alignadv.sim.spatial import SegmentGrid, cell_members

F32 = np.float32
StartSpec = Literal["first", "current"] | int


@dataclass(frozen=True, eq=False)
class RowData:
    """One scenario's arrays before padding (see `ScenarioBatch` for meanings)."""

    id: str
    num_frames: int
    start: int
    agent_index: NDArray[np.int32]
    agent_type: NDArray[np.int8]
    agent_spawnable: NDArray[np.bool_]
    agent_size: NDArray[np.float32]
    agent_xy: NDArray[np.float32]
    agent_heading: NDArray[np.float32]
    agent_vel: NDArray[np.float32]
    agent_valid: NDArray[np.bool_]
    ego_position: NDArray[np.float32]
    ego_heading: NDArray[np.float32]
    ego_velocity: NDArray[np.float32]
    ego_valid: NDArray[np.bool_]
    ego_log_size: NDArray[np.float32]
    line: NDArray[np.float64]
    marks: NDArray[np.float64]
    edges: NDArray[np.float32]
    edge_type: NDArray[np.int16]
    lines: NDArray[np.float32]
    line_type: NDArray[np.int16]
    lanes: NDArray[np.float32]
    lane_id: NDArray[np.int32]
    boundary: NDArray[np.float32]
    boundary_kind: NDArray[np.int8]
    boundary_cells: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int32]]


class RowCache:
    """Explicit LRU cache of `RowData` keyed by (scenario id, variant id, start, corridor, lanes).

    A scenario id must name one content (Scenario is immutable; ids are unique in a library).
    """

    def __init__(self, max_rows: int = 4096) -> None:
        self.max_rows = max_rows
        self._rows: OrderedDict[tuple[Any, ...], RowData] = OrderedDict()

    def get(self, key: tuple[Any, ...]) -> RowData | None:
        row = self._rows.get(key)
        if row is not None:
            self._rows.move_to_end(key)
        return row

    def put(self, key: tuple[Any, ...], row: RowData) -> None:
        self._rows[key] = row
        self._rows.move_to_end(key)
        while len(self._rows) > self.max_rows:
            self._rows.popitem(last=False)

    def __len__(self) -> int:
        return len(self._rows)


# --------------------------------------------------------------------------------------------
# one row


SPAWNED_OBJECT_KINDS = frozenset({"TRAFFIC_CONE", "TRAFFIC_BARRIER"})
"""Static-object kinds ScenarioTrafficManager spawns (others log "Do not support")."""


def spawnable_kinds(s: Scenario, index: NDArray[np.int32]) -> NDArray[np.bool_]:
    """bool[len(index)]: the agents' kinds are ones ScenarioEnv spawns (see `ScenarioBatch.agent_spawnable`)."""
    kinds = json.loads(s.metadata.get("object_kinds", "{}"))
    types = s.agents.type[index]
    movers = np.isin(types, (AgentType.VEHICLE, AgentType.PEDESTRIAN, AgentType.CYCLIST))
    objects = np.array([kinds.get(s.agents.ids[i], "TRAFFIC_CONE") in SPAWNED_OBJECT_KINDS for i in index], dtype=bool)
    return movers | ((types == AgentType.OTHER) & objects)


def resolve_start(s: Scenario, start: StartSpec) -> int:
    """Start frame for `start` ("first" = 0, "current" = current_index, or an int).

    Moved forward to the SDC's first valid frame when the SDC is not valid there.
    """
    frame = 0 if start == "first" else s.current_index if start == "current" else int(start)
    if not 0 <= frame < s.num_frames - 1:
        raise ScenarioValidationError("start", f"start frame {frame} outside [0, {s.num_frames - 1}) of '{s.id}'")
    valid = np.flatnonzero(s.agents.valid[s.sdc_index, frame:])
    if not len(valid):
        raise ScenarioValidationError("agents.valid", f"SDC of '{s.id}' is never valid from frame {frame}")
    return frame + int(valid[0])


def build_row(
    s: Scenario, start: StartSpec = "first", corridor: float | None = 15.0, include_lanes: bool = True
) -> RowData:
    """Preprocess one scenario (no padding); `corridor` m: radius of the boundary-segment filter (None: whole map)."""
    a, sdc = s.agents, s.sdc_index
    frame0 = resolve_start(s, start)
    others = np.array([i for i in range(len(a)) if i != sdc], dtype=np.int32)
    others = others[a.valid[others, frame0:].any(axis=1)] if len(others) else others
    line = metadrive_reference_line(s.route)
    ego_size = a.size[sdc, :2].copy()
    if ego_size[1] > ego_size[0]:  # MetaDrive swaps a width > length SDC box (nuScenes)
        ego_size = ego_size[::-1].copy()
    edges, edge_owner = polyline_segments(s.map.road_edges)
    lines, line_owner = polyline_segments(s.map.road_lines)
    lanes, lane_owner = (
        polyline_segments(s.map.lanes) if include_lanes else (np.zeros((0, 2, 2), F32), np.zeros(0, np.int32))
    )
    boundary, kind = boundary_segments(s, line, corridor)
    return RowData(
        id=s.id,
        num_frames=s.num_frames,
        start=frame0,
        agent_index=others,
        agent_type=a.type[others],
        agent_spawnable=spawnable_kinds(s, others),
        agent_size=a.size[others, :2].astype(F32),
        agent_xy=np.ascontiguousarray(a.position[others].transpose(1, 0, 2), dtype=F32),
        agent_heading=np.ascontiguousarray(a.heading[others].T, dtype=F32),
        agent_vel=np.ascontiguousarray(a.velocity[others].transpose(1, 0, 2), dtype=F32),
        agent_valid=np.ascontiguousarray(a.valid[others].T),
        ego_position=a.position[sdc].astype(F32),
        ego_heading=a.heading[sdc].astype(F32),
        ego_velocity=a.velocity[sdc].astype(F32),
        ego_valid=a.valid[sdc].copy(),
        ego_log_size=ego_size.astype(F32),
        line=line,
        marks=checkpoints(line),
        edges=edges,
        edge_type=s.map.road_edges.types[edge_owner].astype(np.int16),
        lines=lines,
        line_type=s.map.road_lines.types[line_owner].astype(np.int16),
        lanes=lanes,
        lane_id=lane_owner,
        boundary=boundary,
        boundary_kind=kind,
        boundary_cells=cell_members(boundary),
    )


# --------------------------------------------------------------------------------------------
# the batch


def _stack(parts: Sequence[NDArray[Any]], fill: Any, length: int | None = None) -> NDArray[Any]:
    """Stack arrays along a new axis 0, padding their axis 0 with `fill` to `length` (default: the longest, >= 1)."""
    size = length if length is not None else max(1, max(len(p) for p in parts))
    shape = (len(parts), size, *parts[0].shape[1:])
    out = np.zeros(shape, dtype=parts[0].dtype) if not fill else np.full(shape, fill, dtype=parts[0].dtype)
    for i, p in enumerate(parts):
        out[i, : len(p)] = p
    return out


def _pad_frames(rows: Sequence[RowData], attr: str, t: int, n: int) -> NDArray[Any]:
    """Stack per-row [T_i, N_i, ...] arrays into zero-padded [B, t, n, ...]."""
    parts = [getattr(r, attr) for r in rows]
    out = np.zeros((len(rows), t, n, *parts[0].shape[2:]), dtype=parts[0].dtype)
    for i, p in enumerate(parts):
        out[i, : p.shape[0], : p.shape[1]] = p
    return out


@dataclass(frozen=True, eq=False)
class ScenarioBatch:
    """B scenarios, padded. N agents (SDC excluded), T frames, per-row sizes in the count fields.

    ids:              tuple[str, ...] of length B.
    num_frames:       int32[B], T of each row; frames >= T are padding (never valid).
    start:            int32[B], episode start frame; last_frame = num_frames − 1 ends the episode.
    agent_index:      int32[B, N], index of each slot in its `Scenario.agents`, −1 for padding.
    agent_type:       int8[B, N], AgentType (UNSET for padding).
    agent_spawnable:  bool[B, N], a kind ScenarioEnv spawns: VEHICLE, PEDESTRIAN, CYCLIST, and OTHER objects
                      that are TRAFFIC_CONE / TRAFFIC_BARRIER (metadata["object_kinds"]) or of unknown kind.
    agent_size:       float32[B, N, 2], metres, (length, width).
    agent_half:       float32[B, N, 2], metres, half (length, width).
    agent_radius:     float32[B, N], metres, half diagonal of each box.
    agent_valid_count:int32[B, N], frames on which each agent is valid.
    agent_xy:         float32[B, T, N, 2] metres; agent_heading float32[B, T, N] rad; agent_vel float32[B, T, N, 2]
                      m/s; all 0 where not valid.
    agent_valid:      bool[B, T, N].
    ego_position/heading/velocity/valid: the SDC's log, float32[B, T, 2] m / [B, T] rad / [B, T, 2] m/s / bool[B, T].
    ego_fill:         int32[B, T], latest valid SDC frame <= t (the first valid one before it): replay pose index.
    ego_log_size:     float32[B, 2], the SDC's (length, width), width <= length.
    route:            Route, MetaDrive reference lines (route.py).
    edges, lines, lanes: float32[B, S, 2, 2] map segments (road edges, painted lines, lane centres), with
                      masks bool[B, S], types int16 (RoadEdgeType / RoadLineType) and lane_id int32 (map lane index).
    boundary:         float32[B, P, 2, 2], continuous lines and road edges within the corridor of the route;
                      boundary_kind int8[B, P] (BoundaryKind, NONE for padding); boundary_center/cs/half their
                      thin boxes (`geometry.segments_as_boxes`, half width 0 — the caller adds the line width);
                      boundary_table float32[B, P, 6] = (centre x, y, cos, sin, half length, kind) packed
                      for one gather per step; boundary_grid the SegmentGrid of their slots.
    """

    ids: tuple[str, ...]
    num_frames: NDArray[np.int32]
    start: NDArray[np.int32]
    agent_index: NDArray[np.int32]
    agent_type: NDArray[np.int8]
    agent_spawnable: NDArray[np.bool_]
    agent_size: NDArray[np.float32]
    agent_half: NDArray[np.float32]
    agent_radius: NDArray[np.float32]
    agent_valid_count: NDArray[np.int32]
    agent_xy: NDArray[np.float32]
    agent_heading: NDArray[np.float32]
    agent_vel: NDArray[np.float32]
    agent_valid: NDArray[np.bool_]
    ego_position: NDArray[np.float32]
    ego_heading: NDArray[np.float32]
    ego_velocity: NDArray[np.float32]
    ego_valid: NDArray[np.bool_]
    ego_fill: NDArray[np.int32]
    ego_log_size: NDArray[np.float32]
    route: Route
    edges: NDArray[np.float32]
    edge_mask: NDArray[np.bool_]
    edge_type: NDArray[np.int16]
    lines: NDArray[np.float32]
    line_mask: NDArray[np.bool_]
    line_type: NDArray[np.int16]
    lanes: NDArray[np.float32]
    lane_mask: NDArray[np.bool_]
    lane_id: NDArray[np.int32]
    boundary: NDArray[np.float32]
    boundary_kind: NDArray[np.int8]
    boundary_center: NDArray[np.float32]
    boundary_cs: NDArray[np.float32]
    boundary_half: NDArray[np.float32]
    boundary_table: NDArray[np.float32]
    boundary_grid: SegmentGrid

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    # views ------------------------------------------------------------------------------
    @property
    def size(self) -> int:
        """B, the number of rows."""
        return len(self.ids)

    @property
    def nbytes(self) -> int:
        """Bytes held by the batch's arrays (route and grids included)."""
        total = 0
        for value in (getattr(self, f.name) for f in fields(self)):
            if isinstance(value, np.ndarray):
                total += value.nbytes
            elif isinstance(value, (Route, SegmentGrid)):
                total += sum(v.nbytes for v in vars(value).values() if isinstance(v, np.ndarray))
        return total

    @property
    def last_frame(self) -> NDArray[np.int32]:
        """int32[B], num_frames − 1: the episode is truncated on reaching it."""
        return self.num_frames - 1

    @property
    def position(self) -> NDArray[np.float32]:
        """float32[B, N, T, 2] metres (a view of `agent_xy`)."""
        return self.agent_xy.transpose(0, 2, 1, 3)

    @property
    def heading(self) -> NDArray[np.float32]:
        """float32[B, N, T] radians (a view)."""
        return self.agent_heading.transpose(0, 2, 1)

    @property
    def velocity(self) -> NDArray[np.float32]:
        """float32[B, N, T, 2] m/s (a view)."""
        return self.agent_vel.transpose(0, 2, 1, 3)

    @property
    def valid(self) -> NDArray[np.bool_]:
        """bool[B, N, T] (a view)."""
        return self.agent_valid.transpose(0, 2, 1)

    # construction -----------------------------------------------------------------------
    @classmethod
    def from_rows(cls, rows: Sequence[RowData]) -> ScenarioBatch:
        """Pad and stack preprocessed rows."""
        if not rows:
            raise ScenarioValidationError("scenarios", "a batch needs at least one scenario")
        t = max(r.num_frames for r in rows)
        n = max(max(len(r.agent_index) for r in rows), 1)
        valid = _pad_frames(rows, "agent_valid", t, n)
        ego_valid = _stack([r.ego_valid for r in rows], False, t)
        segs = {k: _stack([getattr(r, k) for r in rows], 0.0) for k in ("edges", "lines", "lanes", "boundary")}
        masks = {k: _stack([np.ones(len(getattr(r, k)), bool) for r in rows], False, segs[k].shape[1]) for k in segs}
        boundary_kind = _stack([r.boundary_kind for r in rows], int(BoundaryKind.NONE), segs["boundary"].shape[1])
        boundary_center, boundary_cs, boundary_half = segments_as_boxes(segs["boundary"], 0.0)
        return cls(
            ids=tuple(r.id for r in rows),
            num_frames=np.array([r.num_frames for r in rows], dtype=np.int32),
            start=np.array([r.start for r in rows], dtype=np.int32),
            agent_index=_stack([r.agent_index for r in rows], -1, n),
            agent_type=_stack([r.agent_type for r in rows], int(AgentType.UNSET), n),
            agent_spawnable=_stack([r.agent_spawnable for r in rows], False, n),
            agent_size=_stack([r.agent_size for r in rows], 0.0, n),
            agent_half=_stack([r.agent_size * F32(0.5) for r in rows], 0.0, n),
            agent_radius=_stack([0.5 * np.hypot(r.agent_size[:, 0], r.agent_size[:, 1]) for r in rows], 0.0, n),
            agent_valid_count=valid.sum(axis=1, dtype=np.int32),
            agent_xy=_pad_frames(rows, "agent_xy", t, n),
            agent_heading=_pad_frames(rows, "agent_heading", t, n),
            agent_vel=_pad_frames(rows, "agent_vel", t, n),
            agent_valid=valid,
            ego_position=_stack([r.ego_position for r in rows], 0.0, t),
            ego_heading=_stack([r.ego_heading for r in rows], 0.0, t),
            ego_velocity=_stack([r.ego_velocity for r in rows], 0.0, t),
            ego_valid=ego_valid,
            ego_fill=_fill_index(ego_valid),
            ego_log_size=np.stack([r.ego_log_size for r in rows]),
            route=Route.stack([r.line for r in rows], [r.marks for r in rows]),
            edges=segs["edges"],
            edge_mask=masks["edges"],
            edge_type=_stack([r.edge_type for r in rows], 0, segs["edges"].shape[1]),
            lines=segs["lines"],
            line_mask=masks["lines"],
            line_type=_stack([r.line_type for r in rows], 0, segs["lines"].shape[1]),
            lanes=segs["lanes"],
            lane_mask=masks["lanes"],
            lane_id=_stack([r.lane_id for r in rows], -1, segs["lanes"].shape[1]),
            boundary=segs["boundary"],
            boundary_kind=boundary_kind,
            boundary_center=boundary_center,
            boundary_cs=boundary_cs,
            boundary_half=boundary_half,
            boundary_table=np.concatenate(
                [boundary_center, boundary_cs, boundary_half[..., :1], boundary_kind[..., None].astype(F32)], axis=-1
            ),
            boundary_grid=SegmentGrid.stack([r.boundary_cells for r in rows]),
        )

    @classmethod
    def from_scenarios(
        cls,
        scenarios: Sequence[Scenario],
        variants: Sequence[AdversarialVariant | None] | None = None,
        start: StartSpec = "first",
        *,
        corridor: float | None = 15.0,
        include_lanes: bool = True,
        cache: RowCache | None = None,
    ) -> ScenarioBatch:
        """Batch `scenarios` (row i = scenarios[i] with variants[i] applied via `apply_variant`).

        corridor: m, boundary segments farther than this from the reference line (extended by
        0.1 × its length + 5 m backwards and 5 m forwards) are left out of the lane-line test; the
        ego cannot leave that corridor alive while out-of-road terminates (|lat| <= 4 m). None keeps
        the whole map (exact anywhere, more memory).
        """
        if variants is not None and len(variants) != len(scenarios):
            raise ScenarioValidationError("variants", f"{len(variants)} variants for {len(scenarios)} scenarios")
        rows = []
        for i, s in enumerate(scenarios):
            v = variants[i] if variants is not None else None
            key = (s.id, v.id if v is not None else None, start, corridor, include_lanes)
            row = cache.get(key) if cache is not None else None
            if row is None:
                row = build_row(apply_variant(s, v) if v is not None else s, start, corridor, include_lanes)
                if cache is not None:
                    cache.put(key, row)
            rows.append(row)
        return cls.from_rows(rows)

    def take(self, rows: NDArray[np.integer]) -> ScenarioBatch:
        """A new batch of the given rows (copies; padding sizes are kept)."""
        rows = np.asarray(rows)
        values: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "ids":
                values[f.name] = tuple(self.ids[int(i)] for i in rows)
            elif isinstance(value, Route):
                values[f.name] = value.take(rows)
            elif isinstance(value, SegmentGrid):
                values[f.name] = value.take_rows(rows)
            else:
                values[f.name] = value[rows]
        return ScenarioBatch(**values)


def _fill_index(valid: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Per row, the latest valid frame <= t, or the first valid frame for t before it: int32[B, T]."""
    t = valid.shape[1]
    idx = np.where(valid, np.arange(t)[None, :], -1)
    filled = np.maximum.accumulate(idx, axis=1)
    first = np.argmax(valid, axis=1)
    return np.where(filled < 0, first[:, None], filled).astype(np.int32)


@dataclass(frozen=True, eq=False)
class AgentFrame:
    """Background agents of B environments, each at its own frame; every array is C-contiguous.

    xy:      float32[B, N, 2] metres (x, y are [B, N] views); heading float32[B, N] rad.
    vel:     float32[B, N, 2] m/s (vx, vy are [B, N] views).
    valid:   bool[B, N], logged at that frame.
    half:    float32[B, N, 2], half (length, width) metres; radius float32[B, N] half diagonal.
    type:    int8[B, N], AgentType.
    """

    xy: NDArray[np.float32]
    heading: NDArray[np.float32]
    vel: NDArray[np.float32]
    valid: NDArray[np.bool_]
    half: NDArray[np.float32]
    radius: NDArray[np.float32]
    type: NDArray[np.int8]

    @property
    def x(self) -> NDArray[np.float32]:
        return self.xy[..., 0]

    @property
    def y(self) -> NDArray[np.float32]:
        return self.xy[..., 1]

    @property
    def vx(self) -> NDArray[np.float32]:
        return self.vel[..., 0]

    @property
    def vy(self) -> NDArray[np.float32]:
        return self.vel[..., 1]


def agents_at(
    batch: ScenarioBatch, rows: NDArray[np.integer], frame: NDArray[np.integer], identity: bool = False
) -> AgentFrame:
    """Agents of batch rows `rows` [B] at frames `frame` [B] (clipped to each row's last frame).

    identity: `rows` is arange(batch.size) (the static per-agent arrays are then used without a copy).
    """
    rows = np.asarray(rows)
    frame = np.minimum(np.asarray(frame), batch.last_frame[rows])
    static = (batch.agent_half, batch.agent_radius, batch.agent_type)
    half, radius, kind = static if identity else tuple(a[rows] for a in static)
    return AgentFrame(
        xy=batch.agent_xy[rows, frame],
        heading=batch.agent_heading[rows, frame],
        vel=batch.agent_vel[rows, frame],
        valid=batch.agent_valid[rows, frame],
        half=half,
        radius=radius,
        type=kind,
    )
