"""Draw the static map of a scenario onto a matplotlib Axes, clipped to the view.

Only polylines whose bounding box meets the view are handed to matplotlib (huge nuScenes maps
carry ~1,000 lanes, most far off-screen). Everything is drawn as a few collections, one per style,
so a frame of an animation never redraws the map (it is blitted from a cached background).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection, PolyCollection
from numpy.typing import NDArray

from alignadv.scenario import render_style as st
from alignadv.scenario.types import Polylines, RoadMap

Bounds = tuple[float, float, float, float]
"""(xmin, xmax, ymin, ymax), metres, scenario frame."""


def visible(lines: Polylines, bounds: Bounds) -> NDArray[np.int64]:
    """Indices int64[M] of the non-empty polylines whose bounding box intersects `bounds`."""
    lengths = lines.lengths()
    nonempty = np.flatnonzero(lengths > 0)
    if len(nonempty) == 0:
        return nonempty.astype(np.int64)
    starts = lines.offsets[:-1][nonempty]
    lo = np.minimum.reduceat(lines.points, starts, axis=0)  # [M, 2]
    hi = np.maximum.reduceat(lines.points, starts, axis=0)
    xmin, xmax, ymin, ymax = bounds
    meets = (hi[:, 0] >= xmin) & (lo[:, 0] <= xmax) & (hi[:, 1] >= ymin) & (lo[:, 1] <= ymax)
    return nonempty[meets].astype(np.int64)


def _parts(lines: Polylines, indices: NDArray[np.int64]) -> list[NDArray[np.float32]]:
    return [lines[int(i)] for i in indices]


def _add_lines(ax: Axes, parts: list[NDArray[Any]], z: float, **kwargs: Any) -> None:
    if parts:
        ax.add_collection(LineCollection(parts, zorder=z, capstyle="round", joinstyle="round", **kwargs))


def _add_polygons(ax: Axes, parts: list[NDArray[Any]], z: float, **kwargs: Any) -> None:
    parts = [p for p in parts if len(p) >= 3]
    if parts:
        ax.add_collection(PolyCollection(parts, zorder=z, **kwargs))


def draw_map(ax: Axes, road_map: RoadMap, bounds: Bounds, style: st.Style) -> None:
    """Draw lane outlines, areas, lane centres, road lines and road edges inside `bounds`.

    z-order (bottom to top): lane outlines 1, areas 2, lane centres 3, road lines 4, road edges 5.
    """
    outlines = road_map.lane_outlines
    _add_polygons(
        ax,
        _parts(outlines, visible(outlines, bounds)),
        1.0,
        facecolors=st.LANE_OUTLINE_FILL,
        edgecolors=st.LANE_OUTLINE_EDGE,
        linewidths=style.lw(0.4),
        alpha=0.6,
    )
    areas = road_map.areas
    shown = visible(areas, bounds)
    for area_type, colour in st.AREA_COLORS.items():
        picked = shown[areas.types[shown] == area_type]
        _add_polygons(
            ax, _parts(areas, picked), 2.0, facecolors=colour, edgecolors=colour, alpha=0.25, linewidths=style.lw(0.6)
        )
    lanes = road_map.lanes
    _add_lines(ax, _parts(lanes, visible(lanes, bounds)), 3.0, colors=st.LANE_CENTRE, linewidths=style.lw(0.5))
    lines = road_map.road_lines
    shown = visible(lines, bounds)
    for line_type, (colour, dash, width) in st.ROAD_LINE_STYLE.items():
        picked = shown[lines.types[shown] == line_type]
        _add_lines(ax, _parts(lines, picked), 4.0, colors=colour, linestyles=dash, linewidths=style.lw(width))
    edges = road_map.road_edges
    _add_lines(ax, _parts(edges, visible(edges, bounds)), 5.0, colors=st.ROAD_EDGE, linewidths=style.lw(1.6))
    if len(road_map.stop_signs):
        ax.scatter(
            road_map.stop_signs[:, 0],
            road_map.stop_signs[:, 1],
            marker="8",
            s=(7 * style.scale) ** 2,
            c=st.STOP_SIGN_COLOR,
            edgecolors="white",
            linewidths=style.lw(0.6),
            zorder=6,
        )
