"""The per-frame layer of a scenario render: agents, trails, futures, traffic lights, labels.

`DynamicLayer` creates its artists once and `update(frame)` only changes their data, so an
animation redraws these few artists over a cached map background (blitting). Every array
operation is vectorised over agents; nothing loops over frames.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import to_rgba
from numpy.typing import NDArray

from alignadv.scenario import render_style as st
from alignadv.scenario.types import AgentType, Scenario


def box_corners(xy: NDArray[Any], yaw: NDArray[Any], length: NDArray[Any], width: NDArray[Any]) -> NDArray[np.float64]:
    """Corners of oriented boxes, float64[M, 4, 2] (front-left, rear-left, rear-right, front-right).

    xy: [M, 2] centres, metres; yaw: [M] radians; length, width: [M] metres.
    """
    half = np.stack([np.asarray(length) / 2.0, np.asarray(width) / 2.0], axis=-1)  # [M, 2]
    signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # [4, 2]
    local = signs[None] * half[:, None, :]  # [M, 4, 2]
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    world_x = local[..., 0] * c - local[..., 1] * s
    world_y = local[..., 0] * s + local[..., 1] * c
    return np.stack([world_x, world_y], axis=-1) + np.asarray(xy, dtype=np.float64)[:, None, :]


def short_id(agent_id: str, width: int = 10) -> str:
    """`agent_id` cut to `width` characters with an ellipsis (nuScenes ids are 32 hex digits)."""
    return agent_id if len(agent_id) <= width else agent_id[: width - 1] + "…"


class DynamicLayer:
    """Artists that change with the frame; `artists` lists them in drawing order.

    highlight: agent index of the adversary candidate (orange, thick outline, label) or None.
    trace:     draw the SDC's path so far (animations).
    """

    def __init__(self, ax: Axes, s: Scenario, highlight: int | None, style: st.Style, trace: bool = False) -> None:
        self.s, self.highlight, self.style, self.trace = s, highlight, style, trace
        n = s.num_agents
        rgba = st.AGENT_RGBA[np.clip(s.agents.type.astype(np.int64), 0, len(st.AGENT_RGBA) - 1)].copy()
        rgba[s.sdc_index] = to_rgba(st.SDC_COLOR)
        edge = np.tile(to_rgba("#15171a"), (n, 1))
        width = np.full(n, style.lw(0.6))
        edge[s.sdc_index], width[s.sdc_index] = to_rgba("white"), style.lw(1.0)
        if highlight is not None:
            rgba[highlight], edge[highlight] = to_rgba(st.CANDIDATE_COLOR), to_rgba("white")
            width[highlight] = style.lw(2.2)
        self.rgba, self.edge, self.width = rgba, edge, width
        # draw order: ordinary agents by index, then the candidate, then the SDC on top
        first = [i for i in (highlight, s.sdc_index) if i is not None]
        self.order = np.array([i for i in range(n) if i not in first] + first, dtype=np.int64)
        self.small = np.isin(s.agents.type, (AgentType.PEDESTRIAN, AgentType.CYCLIST))
        self._make_artists(ax)

    def _make_artists(self, ax: Axes) -> None:
        style, lw = self.style, self.style.lw
        self.trails = LineCollection([], linewidths=lw(1.2), alpha=0.55, zorder=6.0)
        future: dict[str, Any] = {"lw": lw(3.5), "solid_capstyle": "round"}
        self.sdc_future = ax.plot([], [], color=st.SDC_COLOR, alpha=0.35, zorder=6.2, **future)[0]
        self.cand_future = ax.plot([], [], color=st.CANDIDATE_COLOR, alpha=0.45, zorder=6.3, **future)[0]
        self.sdc_trace = ax.plot([], [], color=st.SDC_COLOR, lw=lw(1.6), alpha=0.95, zorder=6.4)[0]
        self.boxes = PolyCollection([], zorder=8.0)
        self.ticks = LineCollection([], colors="#15171a", linewidths=lw(0.9), zorder=8.5)
        for collection in (self.trails, self.boxes, self.ticks):
            ax.add_collection(collection)
        self.dots = ax.scatter(np.empty(0), np.empty(0), s=(3.2 * style.scale) ** 2, linewidths=lw(0.5), zorder=8.7)
        self.dots.set_edgecolor("#15171a")
        lights = self.s.traffic_lights
        self.lights = ax.scatter(
            lights.stop_point[:, 0],
            lights.stop_point[:, 1],
            s=(5.5 * style.scale) ** 2,
            edgecolors="#111111",
            linewidths=lw(0.8),
            zorder=7.0,
        )
        label: dict[str, Any] = {
            "fontsize": style.font(8.0),
            "fontweight": "bold",
            "textcoords": "offset points",
            "zorder": 10.0,
            "annotation_clip": True,
            "bbox": {"boxstyle": "round,pad=0.2", "fc": "#141619", "ec": "none", "alpha": 0.75},
        }
        self.sdc_label = ax.annotate("SDC", (0, 0), xytext=(7, 7), color="white", **label)
        name = "" if self.highlight is None else f"ADV {short_id(self.s.agents.ids[self.highlight])}"
        self.cand_label = ax.annotate(name, (0, 0), xytext=(7, -14), color=st.CANDIDATE_COLOR, **label)

    @property
    def artists(self) -> list[Artist]:
        return [
            self.trails,
            self.sdc_future,
            self.cand_future,
            self.sdc_trace,
            self.lights,
            self.boxes,
            self.ticks,
            self.dots,
            self.sdc_label,
            self.cand_label,
        ]

    def update(self, frame: int) -> None:
        """Show the scenario at `frame` (0 <= frame < T)."""
        self._update_agents(frame)
        self._update_paths(frame)
        lights = self.s.traffic_lights
        if len(lights):
            self.lights.set_facecolor(_colors(st.LIGHT_RGBA[lights.state[:, frame].astype(np.int64)]))

    def _update_agents(self, frame: int) -> None:
        a = self.s.agents
        shown = self.order[a.valid[self.order, frame]]
        xy, yaw, size = a.position[shown, frame], a.heading[shown, frame], a.size[shown]
        corners = box_corners(xy, yaw, size[:, 0], size[:, 1])
        self.boxes.set_verts(list(corners))
        self.boxes.set_facecolor(_colors(self.rgba[shown]))
        self.boxes.set_edgecolor(_colors(self.edge[shown]))
        self.boxes.set_linewidth(self.width[shown])
        front = (corners[:, 0] + corners[:, 3]) / 2.0
        self.ticks.set_segments(list(np.stack([xy.astype(np.float64), front], axis=1)))
        small = shown[self.small[shown]]
        self.dots.set_offsets(a.position[small, frame].reshape(-1, 2))
        self.dots.set_facecolor(_colors(self.rgba[small]))
        self._update_trails(frame, shown)
        for text, idx in ((self.sdc_label, self.s.sdc_index), (self.cand_label, self.highlight)):
            on = idx is not None and bool(a.valid[idx, frame])
            text.set_visible(on)
            if on:
                text.xy = (float(a.position[idx, frame, 0]), float(a.position[idx, frame, 1]))

    def _update_trails(self, frame: int, shown: NDArray[np.int64]) -> None:
        """Faint lines over the last `history_frames` frames of every agent shown (NaN at gaps)."""
        lo = max(0, frame - self.style.history_frames)
        a = self.s.agents
        pos = a.position[shown, lo : frame + 1].astype(np.float64)  # [M, H, 2]
        pos[~a.valid[shown, lo : frame + 1]] = np.nan  # matplotlib breaks a line at NaN
        self.trails.set_segments(list(pos))
        self.trails.set_color(_colors(self.rgba[shown]) if len(shown) else "none")

    def _update_paths(self, frame: int) -> None:
        a, sdc = self.s.agents, self.s.sdc_index
        self.sdc_future.set_data(*_valid_xy(a.position[sdc, frame:], a.valid[sdc, frame:]))
        if self.trace:
            self.sdc_trace.set_data(*_valid_xy(a.position[sdc, : frame + 1], a.valid[sdc, : frame + 1]))
        if self.highlight is not None:
            h = self.highlight
            self.cand_future.set_data(*_valid_xy(a.position[h, frame:], a.valid[h, frame:]))


def _colors(rgba: NDArray[np.float64]) -> Any:
    """float64[M, 4] RGBA rows as matplotlib accepts them (its stubs do not list arrays)."""
    return rgba


def _valid_xy(position: NDArray[Any], valid: NDArray[np.bool_]) -> tuple[NDArray[Any], NDArray[Any]]:
    """x [K], y [K] of the valid rows of position [T, 2]."""
    pts = position[valid]
    return pts[:, 0], pts[:, 1]
