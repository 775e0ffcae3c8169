"""φ_his: what the forecaster sees of one agent in one scenario, as fixed-size arrays (paper §4.2 input).

A sample is (scenario, agent a). Everything is expressed in a's frame at `current_index` c (origin at its
position, x along its heading) and positions are divided by `FeatureConfig.scale`:

- agent:      float32[H, 7], a's history, frames c − H + 1 ... c: x, y, cos h, sin h, vx / 10, vy / 10, valid;
- neighbours: float32[Nn, H, 7] + neighbour_type int64[Nn] + neighbour_mask bool[Nn]: the Nn nearest other
  agents at frame c within `radius` (the SDC first when it is in range, its type slot 4 = "ego");
- lanes:      float32[L, P, 4] + lane_mask bool[L]: the L lane-centre pieces nearest to a (P points every
  2 m: x, y, unit direction), from every lane polyline of the map;
- future:     float32[F, 2] (metres, not scaled) frames c + 1 ... c + F, and future_valid bool[F] — the training
  target (absent at generation time).

`Features` stacks B samples; `to_world` maps predicted trajectories back to the scenario frame. Pure NumPy,
no torch, no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.generator.config import FeatureConfig
from alignadv.scenario.types import AgentType, Scenario

F32 = np.float32
EGO_TYPE = 4
"""neighbour_type of the SDC (agent types are 0–3: UNSET, VEHICLE, PEDESTRIAN, CYCLIST / OTHER folded)."""


@dataclass(frozen=True, eq=False)
class Features:
    """B samples' φ_his (module docstring) plus where they came from."""

    agent: NDArray[np.float32]
    neighbours: NDArray[np.float32]
    neighbour_type: NDArray[np.int64]
    neighbour_mask: NDArray[np.bool_]
    lanes: NDArray[np.float32]
    lane_mask: NDArray[np.bool_]
    future: NDArray[np.float32]
    future_valid: NDArray[np.bool_]
    origin: NDArray[np.float64]
    """float64[B, 2] m, the agent's position at c (scenario frame)."""
    heading: NDArray[np.float64]
    """float64[B] rad, its heading at c."""
    speed: NDArray[np.float32]
    """float32[B] m/s at c (NMS scales its radius with it)."""
    scenario: tuple[str, ...]
    agent_index: NDArray[np.int64]

    @property
    def size(self) -> int:
        return len(self.agent_index)

    def take(self, idx: NDArray[np.intp] | Sequence[int]) -> Features:
        idx = np.asarray(idx, np.intp)
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        out: dict[str, Any] = {
            k: (tuple(v[i] for i in idx) if isinstance(v, tuple) else v[idx]) for k, v in values.items()
        }
        return Features(**out)

    def to_world(self, traj: NDArray[np.floating]) -> NDArray[np.float64]:
        """[B, ..., F, 2] trajectories in each sample's agent frame (m) -> the scenario frame."""
        c, s = np.cos(self.heading), np.sin(self.heading)
        shape = (len(c),) + (1,) * (traj.ndim - 2)
        c, s = c.reshape(shape), s.reshape(shape)
        x, y = traj[..., 0], traj[..., 1]
        wx = c * x - s * y + self.origin[:, 0].reshape(shape)
        wy = s * x + c * y + self.origin[:, 1].reshape(shape)
        return np.stack([wx, wy], axis=-1)


def concat(parts: Sequence[Features]) -> Features:
    """One Features of several (in order)."""
    values: dict[str, Any] = {}
    for f in fields(Features):
        items = [getattr(p, f.name) for p in parts]
        values[f.name] = tuple(x for t in items for x in t) if f.name == "scenario" else np.concatenate(items)
    return Features(**values)


def adversary_of(s: Scenario, cfg: FeatureConfig) -> int | None:
    """The scenario's adversary candidate (`scenario.stats.adversary_candidate`) when it has the full history
    φ_his needs (valid over the `cfg.history` frames up to `current_index`), else None."""
    from alignadv.scenario.stats import adversary_candidate

    a, c = adversary_candidate(s), s.current_index
    lo = c - cfg.history + 1
    if a is None or lo < 0 or not s.agents.valid[a, lo : c + 1].all():
        return None
    return a


def _type_slot(t: int) -> int:
    return {int(AgentType.VEHICLE): 1, int(AgentType.PEDESTRIAN): 2, int(AgentType.CYCLIST): 3}.get(int(t), 0)


def lane_pieces(s: Scenario, cfg: FeatureConfig) -> NDArray[np.float32]:
    """float32[M, P, 4] every lane centre line of `s` cut into pieces of P points every `chunk_spacing` m
    (x, y, unit direction; scenario frame, metres)."""
    pl = s.map.lanes
    out = []
    for i in range(len(pl)):
        pts = np.asarray(pl.points[pl.offsets[i] : pl.offsets[i + 1]], np.float64)
        if len(pts) < 2:
            continue
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        if arc[-1] < 1e-3:
            continue
        grid = np.arange(0.0, arc[-1] + 1e-6, cfg.chunk_spacing)
        r = np.stack([np.interp(grid, arc, pts[:, 0]), np.interp(grid, arc, pts[:, 1])], axis=1)
        d = np.diff(r, axis=0, append=r[-1:] + (r[-1:] - r[-2:-1] if len(r) > 1 else 0.0))
        d = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        for start in range(0, max(len(r) - 1, 1), cfg.chunk_points - 1):
            piece = np.concatenate([r[start : start + cfg.chunk_points], d[start : start + cfg.chunk_points]], 1)
            if len(piece) < cfg.chunk_points:  # pad a short tail by repeating its last point
                piece = np.concatenate([piece, np.repeat(piece[-1:], cfg.chunk_points - len(piece), 0)])
            out.append(piece)
    return np.asarray(out, F32).reshape(-1, cfg.chunk_points, 4)


def candidates(s: Scenario, cfg: FeatureConfig, *, need_future: bool) -> NDArray[np.int64]:
    """Agents that can be predicted: non-SDC vehicles valid over the whole history (and future, if asked)."""
    a, c = s.agents, s.current_index
    lo = c - cfg.history + 1
    if lo < 0:
        return np.zeros(0, np.int64)
    ok = (a.type == int(AgentType.VEHICLE)) & a.valid[:, lo : c + 1].all(axis=1)
    if need_future:
        if c + cfg.future >= a.valid.shape[1]:
            return np.zeros(0, np.int64)
        ok &= a.valid[:, c + 1 : c + 1 + cfg.future].all(axis=1)
    ok[s.sdc_index] = False
    return np.flatnonzero(ok).astype(np.int64)


def _history(s: Scenario, rows: NDArray[np.int64], c: int, h: int, rot: NDArray, origin: NDArray, hd: float) -> NDArray:
    """float64[len(rows), h, 7] histories in the frame (origin, rot = world -> agent, heading hd)."""
    a = s.agents
    frames = slice(c - h + 1, c + 1)
    pos = np.asarray(a.position[rows, frames], np.float64) - origin
    vel = np.asarray(a.velocity[rows, frames], np.float64)
    head = np.asarray(a.heading[rows, frames], np.float64)
    x = pos @ rot.T
    v = vel @ rot.T
    rel = head - hd
    valid = a.valid[rows, frames].astype(np.float64)
    feat = np.concatenate([x, np.cos(rel)[..., None], np.sin(rel)[..., None], v / 10.0, valid[..., None]], -1)
    return feat * valid[..., None]


def extract(
    s: Scenario, agents: NDArray[np.int64] | Sequence[int], cfg: FeatureConfig, pieces: NDArray | None = None
) -> Features:
    """φ_his of the given agents of `s` (module docstring); the future only where it is logged."""
    agents = np.asarray(agents, np.int64)
    pieces = lane_pieces(s, cfg) if pieces is None else pieces
    a, c, h = s.agents, s.current_index, cfg.history
    b = len(agents)
    out_agent = np.zeros((b, h, 7), F32)
    out_nb = np.zeros((b, cfg.neighbours, h, 7), F32)
    out_nt = np.zeros((b, cfg.neighbours), np.int64)
    out_nm = np.zeros((b, cfg.neighbours), bool)
    out_lanes = np.zeros((b, cfg.lane_chunks, cfg.chunk_points, 4), F32)
    out_lm = np.zeros((b, cfg.lane_chunks), bool)
    out_fut = np.zeros((b, cfg.future, 2), F32)
    out_fv = np.zeros((b, cfg.future), bool)
    origin = np.zeros((b, 2))
    heading = np.zeros(b)
    speed = np.zeros(b, F32)
    valid_now = a.valid[:, c]
    for k, i in enumerate(agents):
        o = np.asarray(a.position[i, c], np.float64)
        hd = float(a.heading[i, c])
        rot = np.array([[np.cos(hd), np.sin(hd)], [-np.sin(hd), np.cos(hd)]])  # world -> agent frame
        origin[k], heading[k] = o, hd
        speed[k] = float(np.hypot(*a.velocity[i, c]))
        out_agent[k] = _history(s, np.array([i]), c, h, rot, o, hd)[0] / _scale(cfg)
        dist = np.hypot(*(np.asarray(a.position[:, c], np.float64) - o).T)
        others = np.flatnonzero(valid_now & (dist <= cfg.radius))
        others = others[others != i]
        order = others[np.argsort(dist[others], kind="stable")]
        if s.sdc_index in order:  # the ego first
            order = np.concatenate([[s.sdc_index], order[order != s.sdc_index]])
        order = order[: cfg.neighbours]
        if len(order):
            out_nb[k, : len(order)] = _history(s, order, c, h, rot, o, hd) / _scale(cfg)
            out_nt[k, : len(order)] = [EGO_TYPE if j == s.sdc_index else _type_slot(a.type[j]) for j in order]
            out_nm[k, : len(order)] = True
        if len(pieces):
            d = np.linalg.norm(pieces[:, :, :2] - o, axis=2).min(axis=1)
            near = np.flatnonzero(d <= cfg.radius)
            near = near[np.argsort(d[near], kind="stable")][: cfg.lane_chunks]
            p = pieces[near].astype(np.float64)
            xy = (p[..., :2] - o) @ rot.T / cfg.scale
            dd = p[..., 2:] @ rot.T
            out_lanes[k, : len(near)] = np.concatenate([xy, dd], -1)
            out_lm[k, : len(near)] = True
        stop = min(c + 1 + cfg.future, a.valid.shape[1])
        n = stop - (c + 1)
        if n > 0:
            fut = (np.asarray(a.position[i, c + 1 : stop], np.float64) - o) @ rot.T
            out_fut[k, :n] = fut
            out_fv[k, :n] = a.valid[i, c + 1 : stop]
    return Features(out_agent, out_nb, out_nt, out_nm, out_lanes, out_lm, out_fut, out_fv, origin, heading, speed,
                    tuple([s.id] * b), agents)  # fmt: skip


def _scale(cfg: FeatureConfig) -> NDArray[np.float32]:
    """Per-channel divisors of a history row: positions by `scale`, the rest as they are."""
    return np.array([cfg.scale, cfg.scale, 1, 1, 1, 1, 1], F32)


def training_features(scenarios: Sequence[Scenario], cfg: FeatureConfig) -> Features:
    """Every agent with a full history and future in `scenarios` (the pretraining samples)."""
    parts = []
    for s in scenarios:
        rows = candidates(s, cfg, need_future=True)
        if len(rows):
            parts.append(extract(s, rows, cfg))
    if not parts:
        raise ValueError("no agent with a full history and future in these scenarios")
    return concat(parts)
