"""The look of scenario renders: colours, line styles and sizes in one place.

A dark-grey canvas (the world off the painted lines), black road edges, white/yellow painted lines
(dashed when broken), light-grey lane centre lines, translucent crosswalks and areas, and agents
as filled oriented boxes coloured by role and type. Line widths and fonts are in points and
scale with the figure (`Style.scale`), never with the metres shown. No drawing happens here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.colors import to_rgba
from numpy.typing import NDArray

from alignadv.scenario.types import AgentType, LightState, RoadLineType

BACKGROUND = "#4a4d52"
"""Canvas colour (off-road and road alike: real maps carry no road-surface polygons)."""

LANE_CENTRE = "#9ea3a8"
LANE_OUTLINE_FILL = "#5a5e63"
LANE_OUTLINE_EDGE = "#6c7075"
ROAD_EDGE = "#101010"
AREA_COLORS = {1: "#ffffff", 2: "#e0a040", 3: "#8aa0b8"}
"""AreaType -> fill colour (crosswalk white, speed bump amber, driveway steel); drawn translucent."""

WHITE = "#f2f2f2"
YELLOW = "#f5c518"
ROAD_LINE_STYLE: dict[int, tuple[str, str, float]] = {
    RoadLineType.UNKNOWN: ("#c8c8c8", "dotted", 0.8),
    RoadLineType.BROKEN_SINGLE_WHITE: (WHITE, "dashed", 1.0),
    RoadLineType.SOLID_SINGLE_WHITE: (WHITE, "solid", 1.0),
    RoadLineType.SOLID_DOUBLE_WHITE: (WHITE, "solid", 2.0),
    RoadLineType.BROKEN_SINGLE_YELLOW: (YELLOW, "dashed", 1.0),
    RoadLineType.BROKEN_DOUBLE_YELLOW: (YELLOW, "dashed", 2.0),
    RoadLineType.SOLID_SINGLE_YELLOW: (YELLOW, "solid", 1.0),
    RoadLineType.SOLID_DOUBLE_YELLOW: (YELLOW, "solid", 2.0),
    RoadLineType.PASSING_DOUBLE_YELLOW: (YELLOW, "dashdot", 2.0),
}
"""RoadLineType -> (colour, line style, width in points at scale 1)."""

STOP_SIGN_COLOR = "#c01010"
SDC_COLOR = "#e8302a"
CANDIDATE_COLOR = "#ff3dff"
"""Magenta: unlike orange, never confused with the yellow centre lines its trail often runs along."""
ROUTE_COLOR = "#ff8a80"
AGENT_COLORS: dict[int, str] = {
    AgentType.UNSET: "#b0b0b0",
    AgentType.VEHICLE: "#3d8bfd",
    AgentType.PEDESTRIAN: "#3ddc4a",
    AgentType.CYCLIST: "#b76cff",
    AgentType.OTHER: "#b0b0b0",
}
AGENT_LABELS: dict[int, str] = {
    AgentType.VEHICLE: "vehicle",
    AgentType.PEDESTRIAN: "pedestrian",
    AgentType.CYCLIST: "cyclist",
    AgentType.OTHER: "other",
}

LIGHT_RED, LIGHT_YELLOW, LIGHT_GREEN, LIGHT_UNKNOWN = "#ff2020", "#ffd21f", "#2bd94a", "#8c8c8c"
_LIGHT_COLOR = {
    LightState.UNKNOWN: LIGHT_UNKNOWN,
    LightState.ARROW_STOP: LIGHT_RED,
    LightState.STOP: LIGHT_RED,
    LightState.FLASHING_STOP: LIGHT_RED,
    LightState.ARROW_CAUTION: LIGHT_YELLOW,
    LightState.CAUTION: LIGHT_YELLOW,
    LightState.FLASHING_CAUTION: LIGHT_YELLOW,
    LightState.ARROW_GO: LIGHT_GREEN,
    LightState.GO: LIGHT_GREEN,
}
LIGHT_RGBA: NDArray[np.float64] = np.array([to_rgba(_LIGHT_COLOR[LightState(i)]) for i in range(len(LightState))])
"""float64[9, 4]: RGBA per LightState code."""

AGENT_RGBA: NDArray[np.float64] = np.array([to_rgba(AGENT_COLORS[AgentType(i)]) for i in range(len(AgentType))])
"""float64[5, 4]: RGBA per AgentType code."""


KEY_COLORS: tuple[str, ...] = (
    BACKGROUND, LANE_CENTRE, LANE_OUTLINE_FILL, ROAD_EDGE, WHITE, YELLOW, SDC_COLOR, CANDIDATE_COLOR, ROUTE_COLOR,
    *AGENT_COLORS.values(), LIGHT_RED, LIGHT_YELLOW, LIGHT_GREEN, LIGHT_UNKNOWN, "#ffffff", "#000000", "#141619",
)  # fmt: skip
"""Colours an animation's palette keeps exactly (GIF frames have 256 colours)."""


@dataclass(frozen=True)
class Style:
    """Sizes of one render (points); `scale` multiplies every line width and font size.

    size_in: figure side in inches (square); dpi: pixels per inch.
    """

    size_in: float = 8.0
    dpi: int = 110
    scale: float = 1.0
    history_frames: int = 10

    def lw(self, points: float) -> float:
        """A line width in points at this scale."""
        return points * self.scale

    def font(self, points: float) -> float:
        """A font size in points at this scale."""
        return points * self.scale


PNG_STYLE = Style()
"""880 x 880 px still images."""

GIF_STYLE = Style(size_in=6.0, dpi=90, scale=0.85)
"""540 x 540 px animation frames."""
