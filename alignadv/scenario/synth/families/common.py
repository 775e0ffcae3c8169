"""Shared draws of the corridor families: road style (urban street, arterial or freeway), lengths, SDC start.

Numbers: urban limits 8-15 m/s (30-54 km/h), freeway 24-31 m/s (55-70 mph); lane widths 2.8-4.2 m
(`draw_lane_width`: narrow old city lanes to wide arterial lanes; freeways 3.5-3.9 m); urban roads
have 1-6 lanes per direction (3-6: arterials), freeways 2-5; demand 0.12-0.3 vehicles/s/lane urban,
0.2-0.45 freeway (430-1620 veh/h/lane, moderate to near capacity).
Draws from the generator it is given; never simulates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from alignadv.scenario.synth.network import Network
from alignadv.scenario.types import LaneType

SDC_START_U: tuple[float, float] = (50.0, 110.0)
"""Metres along the corridor where the SDC is at simulation start (before the warm-up)."""
LOG_SPAN_S: float = 16.0
"""Seconds a corridor must carry the SDC: warm-up + 9.1 s log + margin."""


@dataclass(frozen=True)
class RoadStyle:
    """freeway: bool; lanes: per direction; width m; limit m/s; rate veh/s/lane; urban extras."""

    freeway: bool
    lanes: int
    width: float
    limit: float
    rate: float
    parking: bool
    parking_occupancy: float
    pedestrian_rate: float

    def corridor_kwargs(self, rng: np.random.Generator) -> dict[str, Any]:
        return dict(
            lanes_fwd=self.lanes,
            lanes_bwd=self.lanes,
            width=self.width,
            limit=self.limit,
            rate=self.rate,
            lane_type=LaneType.FREEWAY if self.freeway else LaneType.SURFACE_STREET,
            median=float(rng.uniform(3.0, 12.0)) if self.freeway else 0.0,
            parking=self.parking,
            parking_occupancy=self.parking_occupancy,
            pedestrian_rate=self.pedestrian_rate,
            truck_share=(float(rng.uniform(0.08, 0.2)) if self.freeway else float(rng.uniform(0.0, 0.08)))
            * truck_factor(self.width),
            cyclist_share=0.0 if self.freeway else float(rng.uniform(0.0, 0.06)),
            lots=0 if self.freeway else int(rng.choice([0, 1, 2, 3], p=[0.3, 0.35, 0.25, 0.1])),
            lot_occupancy=float(rng.uniform(0.3, 0.9)),
        )

    def metadata(self) -> dict[str, str]:
        return {
            "road_type": "freeway" if self.freeway else "urban",
            "lanes_per_direction": str(self.lanes),
            "lane_width_m": f"{self.width:.2f}",
            "speed_limit_mps": f"{self.limit:.1f}",
            "demand_veh_per_s_lane": f"{self.rate:.3f}",
        }


URBAN_LANES: tuple[tuple[int, ...], tuple[float, ...]] = ((1, 2, 3, 4, 5, 6), (0.2, 0.25, 0.22, 0.17, 0.1, 0.06))
"""Lanes per direction of an urban corridor and their probabilities (3-6: arterials)."""
LANE_WIDTH_M: tuple[float, float, float] = (2.8, 3.3, 4.3)
"""Metres: (low, mode, high) of the triangular lane-width distribution of urban roads."""


def draw_lane_width(rng: np.random.Generator, freeway: bool = False) -> float:
    """Metres: a lane width (urban: triangular over LANE_WIDTH_M, below 4.2 m; freeway 3.5-3.9 m)."""
    if freeway:
        return float(rng.uniform(3.5, 3.9))
    return float(min(rng.triangular(*LANE_WIDTH_M), 4.2))


def truck_factor(width: float) -> float:
    """Share of the usual truck traffic a lane of `width` metres carries (none below 3.0 m: a 2.6 m truck
    beside a car would leave no room for either's lane keeping)."""
    return float(np.clip((width - 3.0) / 0.4, 0.0, 1.0))


def draw_style(rng: np.random.Generator, freeway_share: float) -> RoadStyle:
    freeway = bool(rng.random() < freeway_share)
    parking = (not freeway) and bool(rng.random() < 0.6)
    return RoadStyle(
        freeway=freeway,
        lanes=int(rng.integers(2, 6) if freeway else rng.choice(URBAN_LANES[0], p=URBAN_LANES[1])),
        width=draw_lane_width(rng, freeway),
        limit=float(rng.uniform(24.0, 31.0) if freeway else rng.uniform(8.0, 15.0)),
        rate=float(rng.uniform(0.2, 0.45) if freeway else rng.uniform(0.12, 0.3)),
        parking=parking,
        parking_occupancy=float(rng.uniform(0.3, 0.9)) if parking else 0.0,
        pedestrian_rate=0.0 if freeway else float(rng.uniform(0.0, 0.05)),
    )


def corridor_length(limit: float) -> float:
    """Metres of road so the SDC never runs off the end: start + limit x LOG_SPAN_S x 1.2 + 80 m."""
    return SDC_START_U[1] + limit * LOG_SPAN_S * 1.2 + 80.0


def sdc_on_corridor(net: Network, rng: np.random.Generator, routes: list[int], style: RoadStyle) -> None:
    """The SDC starts on one of the forward lanes (any lane equally likely)."""
    u = float(rng.uniform(*SDC_START_U))
    for r in routes:
        net.sdc_choices.append((r, u, 1.0))
