"""Render a scenario: a PNG at one frame (`render_scenario`) or a GIF of the log (`render_gif`).

Matplotlib through its object API only (`Figure` + the Agg canvas): no pyplot, no global state,
so rendering is safe in tests, threads and services. The look lives in `render_style`, the map in
`render_map` (drawn once, clipped to the view), the moving parts in `render_agents`. An animation
draws the static map once, caches it as a bitmap and blits the dynamic artists per frame, so 91
frames take about a second. This module never changes a Scenario.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from numpy.typing import NDArray
from PIL import Image

from alignadv.errors import ScenarioValidationError
from alignadv.scenario import render_style as st
from alignadv.scenario.render_agents import DynamicLayer
from alignadv.scenario.render_map import Bounds, draw_map
from alignadv.scenario.stats import adversary_candidate
from alignadv.scenario.types import Scenario

Highlight = int | None | Callable[[Scenario], int | None]
"""An agent index, None (no highlight), or a function choosing one (default: the adversary candidate)."""

MARGIN_M = 12.0
"""Metres of space around everything the view must show."""

MIN_HALF_EXTENT_M = 30.0
"""Half side of the square view, metres: at least 60 m are shown."""

PNG_MAX_HALF_EXTENT_M = 90.0
"""Cap of a still's half side (180 m shown): huge nuScenes maps and 20 s logs stay readable."""

GIF_MAX_HALF_EXTENT_M = 135.0
"""Cap of an animation's half side (270 m, enough for the whole SDC path of every shipped log)."""


@dataclass(frozen=True)
class View:
    """A square window onto the scenario frame: centre (x, y) and half side, metres."""

    cx: float
    cy: float
    half: float

    @property
    def bounds(self) -> Bounds:
        return (self.cx - self.half, self.cx + self.half, self.cy - self.half, self.cy + self.half)


def compute_view(must: NDArray[Any], cover: NDArray[Any], max_half: float = PNG_MAX_HALF_EXTENT_M) -> View:
    """Square view of `must` and `cover` with `MARGIN_M` around them, half side capped at `max_half`.

    must:  float[A, 2], metres, points that stay in view when the cap crops (the SDC and the
           candidate at the frame shown), A >= 1.
    cover: float[P, 2], metres, points to show if they fit (their future paths, the route ahead).
    When cropped, the view is the one closest to centring everything that keeps `must` inside.
    """
    must = np.reshape(must, (-1, 2)).astype(np.float64)
    pts = np.vstack([must, np.reshape(cover, (-1, 2))]).astype(np.float64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    half = float(np.clip((hi - lo).max() / 2.0 + MARGIN_M, MIN_HALF_EXTENT_M, max_half))
    slack = half - MARGIN_M
    m_lo, m_hi = must.min(axis=0), must.max(axis=0)
    low, high = m_hi - slack, m_lo + slack  # centres that keep every `must` point inside
    centre = np.where(low <= high, np.clip((lo + hi) / 2.0, low, high), (m_lo + m_hi) / 2.0)
    return View(float(centre[0]), float(centre[1]), half)


def _resolve_highlight(s: Scenario, highlight: Highlight) -> int | None:
    index = highlight(s) if callable(highlight) else highlight
    if index is not None and not 0 <= int(index) < s.num_agents:
        raise ScenarioValidationError("highlight", f"agent index {index} outside [0, {s.num_agents}) in '{s.id}'")
    return None if index is None else int(index)


def _check_frame(s: Scenario, frame: int) -> int:
    if not 0 <= frame < s.num_frames:
        raise ScenarioValidationError("frame", f"{frame} outside [0, {s.num_frames}) in '{s.id}'")
    return int(frame)


def _valid_positions(s: Scenario, agent: int | None, frames: slice) -> NDArray[np.float32]:
    """float32[K, 2], metres: positions of `agent` at its valid frames within `frames` (none if None)."""
    if agent is None:
        return np.zeros((0, 2), dtype=np.float32)
    return s.agents.position[agent, frames][s.agents.valid[agent, frames]]


def _route_ahead(s: Scenario, xy: NDArray[Any]) -> NDArray[np.float32]:
    """The part of the route from its point nearest `xy` (float[2], m) on."""
    nearest = int(np.argmin(np.linalg.norm(s.route - np.asarray(xy, dtype=np.float32), axis=1)))
    return s.route[nearest:]


def _new_figure(style: st.Style) -> tuple[Figure, FigureCanvasAgg, Axes]:
    fig = Figure(figsize=(style.size_in, style.size_in), dpi=style.dpi, facecolor="white")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.01, 0.01, 0.98, 0.905))
    ax.set_facecolor(st.BACKGROUND)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("equal")
    return fig, canvas, ax


def _scale_bar(ax: Axes, view: View, style: st.Style) -> None:
    """A 'N m' bar in the lower-left corner (10, 20 or 50 m depending on the view)."""
    length = next(x for x in (10.0, 20.0, 50.0, 100.0) if x >= view.half / 4.0)
    x0, y0 = view.cx - view.half * 0.93, view.cy - view.half * 0.93
    ax.plot([x0, x0 + length], [y0, y0], color="white", lw=style.lw(2.5), solid_capstyle="butt", zorder=11)
    ax.text(x0 + length / 2, y0 + view.half * 0.03, f"{length:.0f} m", color="white", ha="center", va="bottom",
            fontsize=style.font(8), zorder=11,
            bbox={"boxstyle": "round,pad=0.15", "fc": st.BACKGROUND, "ec": "none", "alpha": 0.8})  # fmt: skip


def _inside(points: NDArray[Any], view: View) -> bool:
    """Whether any of points float[K, 2] (m) lies in the view."""
    xmin, xmax, ymin, ymax = view.bounds
    x, y = points[:, 0], points[:, 1]
    return bool(np.any((x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)))


def _legend(ax: Axes, s: Scenario, highlight: int | None, view: View, style: st.Style) -> None:
    """Legend of what the picture can show: agent types of the log, lights and stop signs in view."""
    handles: list[Any] = [Patch(facecolor=st.SDC_COLOR, edgecolor="white", label="SDC")]
    if highlight is not None:
        handles.append(Patch(facecolor=st.CANDIDATE_COLOR, edgecolor="white", lw=1.5, label="adversary candidate"))
    present = set(np.unique(s.agents.type).tolist())
    for code, name in st.AGENT_LABELS.items():
        if code in present:
            handles.append(Patch(facecolor=st.AGENT_COLORS[code], edgecolor="#15171a", label=name))
    handles.append(Line2D([], [], color=st.ROUTE_COLOR, ls=(0, (4, 2)), lw=1.4, label="SDC route"))
    if _inside(s.traffic_lights.stop_point, view):
        handles.append(Line2D([], [], ls="", marker="o", mfc=st.LIGHT_GREEN, mec="#111", label="traffic light"))
    if _inside(s.map.stop_signs, view):
        handles.append(Line2D([], [], ls="", marker="8", mfc=st.STOP_SIGN_COLOR, mec="white", label="stop sign"))
    legend = ax.legend(handles=handles, loc="upper right", fontsize=style.font(7.5), framealpha=0.85,
                       facecolor="#2a2c30", edgecolor="#777", labelcolor="white", borderpad=0.5)  # fmt: skip
    legend.set_zorder(12)


def _title(s: Scenario, highlight: int | None) -> str:
    """Static two-line title: id, source / road family, frames; the candidate and why it was chosen."""
    family = s.metadata.get("road_family", "real")
    head = f"{s.id}  ·  {s.source} / {family}  ·  {s.num_frames} frames ({s.duration:.1f} s)"
    if highlight is None:
        return head + "\nno adversary candidate"
    why = "objects_of_interest" if highlight in s.objects_of_interest else "closest to the SDC path"
    return head + f"\nadversary candidate {s.agents.ids[highlight]} ({why})"


def clock_text(s: Scenario, frame: int) -> str:
    """Per-frame caption: frame number and time since the log start."""
    now = "  (current)" if frame == s.current_index else ""
    return f"frame {frame}/{s.num_frames - 1}   t = {frame * s.dt:4.1f} s{now}"


def draw_scene(s: Scenario, highlight: int | None, view: View, style: st.Style, trace: bool) -> tuple[Any, ...]:
    """Figure with map, route, title, legend and scale bar drawn; returns (fig, canvas, layer, clock)."""
    fig, canvas, ax = _new_figure(style)
    xmin, xmax, ymin, ymax = view.bounds
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    draw_map(ax, s.map, view.bounds, style)
    ax.plot(s.route[:, 0], s.route[:, 1], color=st.ROUTE_COLOR, lw=style.lw(1.4), ls=(0, (4, 2)), zorder=6.1)
    _scale_bar(ax, view, style)
    _legend(ax, s, highlight, view, style)
    fig.text(0.5, 0.985, _title(s, highlight), ha="center", va="top", fontsize=style.font(9.5), family="monospace")
    layer = DynamicLayer(ax, s, highlight, style, trace=trace)
    clock = ax.text(0.015, 0.985, "", transform=ax.transAxes, ha="left", va="top", color="white", zorder=12,
                    fontsize=style.font(9), family="monospace",
                    bbox={"boxstyle": "round,pad=0.3", "fc": "#141619", "ec": "#777", "alpha": 0.85})  # fmt: skip
    return fig, canvas, layer, clock


def _still_view(s: Scenario, frame: int, highlight: int | None) -> View:
    """View of a still: must show the SDC (else the route start) and the candidate at `frame`."""
    now, ahead = slice(frame, frame + 1), slice(frame, None)
    sdc_now = _valid_positions(s, s.sdc_index, now)
    sdc_xy = sdc_now[0] if len(sdc_now) else s.route[0]
    must = np.vstack([sdc_xy[None], _valid_positions(s, highlight, now)])
    cover = [_route_ahead(s, sdc_xy), _valid_positions(s, s.sdc_index, ahead), _valid_positions(s, highlight, ahead)]
    return compute_view(must, np.vstack(cover))


def render_scenario(
    s: Scenario, path_png: Path | str, frame: int | None = None, highlight: Highlight = adversary_candidate
) -> Path:
    """Draw `s` at `frame` (default `current_index`) to a PNG; returns the path written.

    highlight: agent index to mark as the adversary candidate, None for none, or a function of the
    scenario (default `adversary_candidate`). The view (`_still_view`) shows the SDC and the
    candidate at `frame` and, as far as a 180 m square allows, their futures and the route ahead.
    Raises ScenarioValidationError for a frame or highlight outside the scenario.
    """
    frame = _check_frame(s, s.current_index if frame is None else frame)
    index = _resolve_highlight(s, highlight)
    _, canvas, layer, clock = draw_scene(s, index, _still_view(s, frame, index), st.PNG_STYLE, trace=False)
    layer.update(frame)
    clock.set_text(clock_text(s, frame))
    path = Path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    canvas.print_png(str(path))
    return path


def render_gif(
    s: Scenario, path_gif: Path | str, fps: int = 10, every: int = 2, highlight: Highlight = adversary_candidate
) -> Path:
    """Animate the logged motion to a GIF; returns the path written.

    Frames 0, every, 2*every, ... < T are shown, `fps` per second of playback (so the log plays at
    fps * every * dt times real time: 2x with the defaults), with the SDC's trace so far. The fixed
    view covers the SDC's whole logged path (capped at 270 m) and, if it fits, the candidate's.
    The static map is drawn once and blitted; only the agent layer is redrawn per frame.
    """
    if fps < 1 or every < 1:
        raise ScenarioValidationError("render_gif", f"fps and every must be >= 1 (got {fps}, {every})")
    index = _resolve_highlight(s, highlight)
    every_frame = slice(None)
    sdc_path = _valid_positions(s, s.sdc_index, every_frame)
    cover = np.vstack([s.route, _valid_positions(s, index, every_frame)])
    view = compute_view(sdc_path, cover, max_half=GIF_MAX_HALF_EXTENT_M)
    fig, canvas, layer, clock = draw_scene(s, index, view, st.GIF_STYLE, trace=True)
    moving = [*layer.artists, clock]
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    images: list[Image.Image] = []
    for frame in range(0, s.num_frames, every):  # frames of the output, each a blit of a few artists
        canvas.restore_region(background)
        layer.update(frame)
        clock.set_text(clock_text(s, frame))
        for artist in moving:
            fig.draw_artist(artist)
        rgb = np.asarray(canvas.buffer_rgba())[..., :3]
        images.append(Image.fromarray(np.ascontiguousarray(rgb)))
    return write_gif(images, Path(path_gif), fps)


def _gif_palette(images: list[Image.Image]) -> Image.Image:
    """A 256-colour palette: the style's key colours exactly, the rest adapted to sample frames."""
    key = [tuple(int(c * 255) for c in to_rgb(colour)) for colour in dict.fromkeys(st.KEY_COLORS)]
    picks = sorted({0, len(images) // 2, len(images) - 1})
    sample = Image.fromarray(np.concatenate([np.asarray(images[i]) for i in picks], axis=0))
    adaptive = sample.quantize(colors=256 - len(key), method=Image.Quantize.MEDIANCUT).getpalette() or []
    palette = Image.new("P", (1, 1))
    palette.putpalette([v for rgb in key for v in rgb] + adaptive[: 3 * (256 - len(key))])
    return palette


def write_gif(images: list[Image.Image], path: Path, fps: int) -> Path:
    """Map every frame onto one shared palette (stable colours) and save a looping GIF."""
    palette = _gif_palette(images)
    frames = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(
        path, save_all=True, append_images=frames[1:], duration=round(1000 / fps), loop=0, optimize=False, disposal=1
    )
    return path


__all__ = ["View", "compute_view", "render_gif", "render_scenario"]
