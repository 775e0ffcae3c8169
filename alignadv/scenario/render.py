"""Render a scenario: a PNG at one frame (`render_scenario`) or a GIF of the log (`render_gif`).

Matplotlib through its object API only (`Figure` + the Agg canvas): no pyplot, no global state,
so rendering is safe in tests, threads and services. The look lives in `render_style`, the map in
`render_map` (drawn once, clipped to what any frame shows), the moving parts in `render_agents`,
the framing in `render_view`: a GIF follows the SDC with a window of `size_m` metres by default
(`view="follow"`; cars stay ~30 px long on any road), or shows the whole path at once
(`view="full"`, capped at 270 m). A fixed view draws the static map once, caches it as a bitmap
and blits the dynamic artists per frame; a moving window redraws the figure per frame (the map is
still built once). This module never changes a Scenario.
"""

from __future__ import annotations

import textwrap
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from numpy.typing import NDArray
from PIL import Image

from alignadv.errors import ScenarioValidationError
from alignadv.scenario import render_style as st
from alignadv.scenario.render_agents import DynamicLayer
from alignadv.scenario.render_map import draw_map
from alignadv.scenario.render_view import (
    DEFAULT_FOLLOW_M,
    Bounds,
    View,
    check_view,
    compute_view,
    follow_views,
    union_bounds,
)
from alignadv.scenario.stats import adversary_candidate
from alignadv.scenario.types import Scenario

Highlight = int | None | Callable[[Scenario], int | None]
"""An agent index, None (no highlight), or a function choosing one (default: the adversary candidate)."""

PNG_MAX_HALF_EXTENT_M = 90.0
"""Cap of a still's half side (180 m shown): huge nuScenes maps and 20 s logs stay readable."""

GIF_MAX_HALF_EXTENT_M = 135.0
"""Cap of a full-view animation's half side (270 m, enough for the whole SDC path of every shipped log)."""

TITLE_WIDTH = 78
"""Characters per title line before a caption wraps (monospace at the GIF's font size)."""

OVERLAY = "overlay"
"""gid of the artists that never move (title, legend, scale bar): a moving window pastes them from
one cached render instead of re-rasterising their text every frame (text is most of a frame's cost)."""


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


def _new_figure(style: st.Style, title_lines: int = 2) -> tuple[Figure, FigureCanvasAgg, Axes]:
    fig = Figure(figsize=(style.size_in, style.size_in), dpi=style.dpi, facecolor="white")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.01, 0.01, 0.98, 0.905 - 0.03 * max(0, title_lines - 2)))
    ax.set_facecolor(st.BACKGROUND)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_aspect("equal")
    return fig, canvas, ax


def _scale_bar(ax: Axes, view: View, style: st.Style) -> None:
    """A 'N m' bar in the lower-left corner (10, 20, 50 or 100 m depending on the view), in axes
    coordinates so that it stays put while a follow window moves."""
    length = next((x for x in (10.0, 20.0, 50.0, 100.0, 200.0) if x >= view.half / 4.0), 500.0)
    x0, y0, frac = 0.035, 0.035, length / (2.0 * view.half)
    backing = Rectangle((x0 - 0.012, y0 - 0.015), frac + 0.024, 0.075, transform=ax.transAxes, fc=st.BACKGROUND,
                        ec="none", alpha=0.85, zorder=10.9, gid=OVERLAY)  # fmt: skip
    ax.add_patch(backing)
    ax.plot([x0, x0 + frac], [y0, y0], color="white", lw=style.lw(2.5), solid_capstyle="butt", zorder=11,
            transform=ax.transAxes, gid=OVERLAY)  # fmt: skip
    ax.text(x0 + frac / 2, y0 + 0.015, f"{length:.0f} m", color="white", ha="center", va="bottom",
            fontsize=style.font(8), zorder=11, transform=ax.transAxes, gid=OVERLAY)  # fmt: skip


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
    legend = ax.legend(handles=handles, loc="upper right", fontsize=style.font(7.5), framealpha=0.92,
                       facecolor="#2a2c30", edgecolor="#777", labelcolor="white", borderpad=0.5,
                       fancybox=False)  # fmt: skip
    legend.set_zorder(12)
    legend.set_gid(OVERLAY)


def candidate_caption(s: Scenario, highlight: int | None) -> str:
    """'adversary candidate <id> (why it was chosen)', or that the scenario has none."""
    if highlight is None:
        return "no adversary candidate (no other vehicle valid at the current frame)"
    why = "objects_of_interest" if highlight in s.objects_of_interest else "closest to the SDC path"
    return f"adversary candidate {s.agents.ids[highlight]} ({why})"


def _title(s: Scenario, highlight: int | None, caption: str | None = None) -> list[str]:
    """Title lines: id, source / road family, frames; then `caption` (default: the candidate and why)."""
    family = s.metadata.get("road_family", "real")
    head = f"{s.id}  ·  {s.source} / {family}  ·  {s.num_frames} frames ({s.duration:.1f} s)"
    text = candidate_caption(s, highlight) if caption is None else caption
    return [head, *textwrap.wrap(text, TITLE_WIDTH)[:2]]


def clock_text(s: Scenario, frame: int) -> str:
    """Per-frame caption: frame number and time since the log start."""
    now = "  (current)" if frame == s.current_index else ""
    return f"frame {frame}/{s.num_frames - 1}   t = {frame * s.dt:4.1f} s{now}"


def draw_scene(
    s: Scenario,
    highlight: int | None,
    view: View,
    style: st.Style,
    trace: bool,
    *,
    map_bounds: Bounds | None = None,
    caption: str | None = None,
) -> tuple[Any, ...]:
    """Figure with map, route, title, legend and scale bar drawn; returns (fig, canvas, layer, clock).

    view: what the axes show first; map_bounds: what the map must cover (a moving window's union,
    default the view); caption: the title's second line (default `candidate_caption`).
    """
    title = _title(s, highlight, caption)
    fig, canvas, ax = _new_figure(style, len(title))
    xmin, xmax, ymin, ymax = view.bounds
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    bounds = map_bounds or view.bounds
    draw_map(ax, s.map, bounds, style)
    ax.plot(s.route[:, 0], s.route[:, 1], color=st.ROUTE_COLOR, lw=style.lw(1.4), ls=(0, (4, 2)), zorder=6.1)
    _scale_bar(ax, view, style)
    cover = View(
        (bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, max(bounds[1] - bounds[0], bounds[3] - bounds[2]) / 2
    )
    _legend(ax, s, highlight, cover, style)
    fig.text(0.5, 0.985, "\n".join(title), ha="center", va="top", fontsize=style.font(9.5), family="monospace",
             gid=OVERLAY)  # fmt: skip
    layer = DynamicLayer(ax, s, highlight, style, trace=trace)
    clock = ax.text(0.015, 0.985, "", transform=ax.transAxes, ha="left", va="top", color="white", zorder=12,
                    fontsize=style.font(9), family="monospace",
                    bbox={"boxstyle": "round,pad=0.3", "fc": "#141619", "ec": "#777", "alpha": 0.85})  # fmt: skip
    return fig, canvas, layer, clock


def play(
    fig: Figure,
    canvas: FigureCanvasAgg,
    moving: Sequence[Artist],
    frames: Iterable[int],
    update: Callable[[int], None],
    views: Sequence[View] | None = None,
) -> list[Image.Image]:
    """One RGB image per frame: `update(frame)` changes the `moving` artists' data.

    views: None keeps the first view and blits the moving artists over a cached background;
    a view per frame (indexed by frame) moves the axes and redraws the figure.
    """
    ax = fig.axes[0]
    images: list[Image.Image] = []

    def grab() -> None:
        images.append(Image.fromarray(np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[..., :3])))

    if views is None:
        for artist in moving:
            artist.set_animated(True)
        canvas.draw()
        background = canvas.copy_from_bbox(fig.bbox)
        for frame in frames:
            canvas.restore_region(background)
            update(frame)
            for artist in moving:
                fig.draw_artist(artist)
            grab()
        return images
    canvas.draw()  # once with everything: the fixed overlay's pixels are cut from this render
    full = np.asarray(canvas.buffer_rgba())[..., :3].copy()
    patches = _overlay_regions(fig, canvas, full.shape[0])
    for artist in fig.findobj(lambda a: a.get_gid() == OVERLAY):
        artist.set_visible(False)
    for frame in frames:
        xmin, xmax, ymin, ymax = views[frame].bounds
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        update(frame)
        canvas.draw()
        rgb = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        for rows, cols in patches:
            rgb[rows, cols] = full[rows, cols]
        images.append(Image.fromarray(rgb))
    return images


def _overlay_regions(fig: Figure, canvas: FigureCanvasAgg, height: int) -> list[tuple[slice, slice]]:
    """Pixel rectangles (rows, cols) of the artists tagged OVERLAY in the last render."""
    renderer = canvas.get_renderer()
    out = []
    for artist in fig.findobj(lambda a: a.get_gid() == OVERLAY):
        box = artist.get_window_extent(renderer)
        x0, x1 = max(0, int(np.floor(box.x0)) - 1), int(np.ceil(box.x1)) + 1
        y0, y1 = max(0, height - int(np.ceil(box.y1)) - 1), height - int(np.floor(box.y0)) + 1
        out.append((slice(y0, max(y0, y1)), slice(x0, max(x0, x1))))
    return out


def sdc_follow_views(s: Scenario, size_m: float = DEFAULT_FOLLOW_M) -> list[View]:
    """The follow window of every frame of `s` (`render_view.follow_views` on the SDC's track)."""
    a, i = s.agents, s.sdc_index
    return follow_views(a.position[i], a.heading[i], a.valid[i], size_m)


def _still_view(s: Scenario, frame: int, highlight: int | None) -> View:
    """View of a still: must show the SDC (else the route start) and the candidate at `frame`."""
    now, ahead = slice(frame, frame + 1), slice(frame, None)
    sdc_now = _valid_positions(s, s.sdc_index, now)
    sdc_xy = sdc_now[0] if len(sdc_now) else s.route[0]
    must = np.vstack([sdc_xy[None], _valid_positions(s, highlight, now)])
    cover = [_route_ahead(s, sdc_xy), _valid_positions(s, s.sdc_index, ahead), _valid_positions(s, highlight, ahead)]
    return compute_view(must, np.vstack(cover), max_half=PNG_MAX_HALF_EXTENT_M)


def render_scenario(
    s: Scenario,
    path_png: Path | str,
    frame: int | None = None,
    highlight: Highlight = adversary_candidate,
    view: str = "full",
    size_m: float = DEFAULT_FOLLOW_M,
) -> Path:
    """Draw `s` at `frame` (default `current_index`) to a PNG; returns the path written.

    highlight: agent index to mark as the adversary candidate, None for none, or a function of the
    scenario (default `adversary_candidate`). view "full" (`_still_view`) shows the SDC and the
    candidate at `frame` and, as far as a 180 m square allows, their futures and the route ahead;
    "follow" a `size_m` window ahead of the SDC. Raises ScenarioValidationError for a frame,
    highlight or view outside what the scenario allows.
    """
    check_view(view, size_m)
    frame = _check_frame(s, s.current_index if frame is None else frame)
    index = _resolve_highlight(s, highlight)
    shown = sdc_follow_views(s, size_m)[frame] if view == "follow" else _still_view(s, frame, index)
    _, canvas, layer, clock = draw_scene(s, index, shown, st.PNG_STYLE, trace=False)
    layer.update(frame)
    clock.set_text(clock_text(s, frame))
    path = Path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    canvas.print_png(str(path))
    return path


def render_gif(
    s: Scenario,
    path_gif: Path | str,
    fps: int = 10,
    every: int = 2,
    highlight: Highlight = adversary_candidate,
    view: str = "follow",
    size_m: float = DEFAULT_FOLLOW_M,
) -> Path:
    """Animate the logged motion to a GIF; returns the path written.

    Frames 0, every, 2*every, ... < T are shown, `fps` per second of playback (so the log plays at
    fps * every * dt times real time: 2x with the defaults), with the SDC's trace so far. view
    "follow" (default): a `size_m` window that moves with the SDC; "full": one fixed view of the
    SDC's whole logged path (capped at 270 m) and, if it fits, the candidate's.
    """
    if fps < 1 or every < 1:
        raise ScenarioValidationError("render_gif", f"fps and every must be >= 1 (got {fps}, {every})")
    check_view(view, size_m)
    index = _resolve_highlight(s, highlight)
    views: list[View] | None = None
    if view == "follow":
        views = sdc_follow_views(s, size_m)
        first, bounds = views[0], union_bounds(views)
    else:
        every_frame = slice(None)
        sdc_path = _valid_positions(s, s.sdc_index, every_frame)
        cover = np.vstack([s.route, _valid_positions(s, index, every_frame)])
        first = compute_view(sdc_path, cover, max_half=GIF_MAX_HALF_EXTENT_M)
        bounds = first.bounds
    fig, canvas, layer, clock = draw_scene(s, index, first, st.GIF_STYLE, trace=True, map_bounds=bounds)

    def update(frame: int) -> None:
        layer.update(frame)
        clock.set_text(clock_text(s, frame))

    images = play(fig, canvas, [*layer.artists, clock], range(0, s.num_frames, every), update, views)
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
