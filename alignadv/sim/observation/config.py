"""Observation configuration, named presets and the field layout of the observation vector.

`ObservationConfig` is data (STYLE habit 4): a frozen dataclass whose defaults are MetaDrive 0.4.3
ScenarioEnv's `LidarStateObservation` (161 values in [0, 1]); `OBSERVATION_PRESETS` names the
variants ("scenarioenv", "cat"). `layout(cfg)` gives every field's slice, in MetaDrive's order:
side detector, six ego values, lane-line detector, navigation, surrounding vehicles, lidar. The
table with units and normalisations is docs/observation.md. This module computes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache

from alignadv.errors import AlignADVError


class ObservationConfigError(AlignADVError):
    """An observation preset name or configuration value is invalid."""

    exit_code = 2


@dataclass(frozen=True)
class ObservationConfig:
    """What the ego observes and how each value is normalised (MetaDrive 0.4.3 names in brackets).

    lidar_beams / lidar_range_m: beams against agent boxes [lidar.num_lasers / distance], metres.
    lidar_num_others: nearest vehicles reported as 4 values each [lidar.num_others].
    side_beams / side_range_m: beams against continuous lines and road edges [side_detector], > 0.
    lane_line_beams / lane_line_range_m: beams against every road line [lane_line_detector]; with
        0 beams one value, the lateral offset on the reference path, takes the slot.
    num_waypoints: TrajectoryNavigation.NUM_WAY_POINT (2 * num_waypoints + 2 values).
    navi_point_dist_m: TrajectoryNavigation.NAVI_POINT_DIST, clip and scale of way-point offsets.
    waypoint_lateral: write each way-point's lateral offset into its second slot. MetaDrive 0.4.3
        writes the forward offset twice (`self._navi_info[a:b], lanes_heading = [fwd, left]`
        broadcasts fwd); False keeps that, so policies port to MetaDrive unchanged.
    max_lateral_dist_m: ScenarioEnv max_lateral_dist, scale of the lateral error (m).
    max_lane_width_m: BaseMap.MAX_LANE_WIDTH, scale of the 0-beam lane-line slot (m).
    max_speed_km_h: the default vehicle's max_speed_km_h, speed scale.
    max_steering: BaseVehicle.MAX_STEERING (60); MetaDrive divides the [-1, 1] command by it.
    metadrive_shapes: lidar targets take MetaDrive's shapes (vehicle classes by length, 0.35 m
        pedestrian discs, 1.75 x 0.4 m cyclists, cones and barriers frozen at their first pose)
        instead of the logged boxes.
    map_region_m: MetaDrive builds no line piece whose midpoint is outside this square around the
        SDC's first position (map_region_size 512); None keeps all.
    corridor_margin_m: lines farther than range + this from the route are dropped (an episode ends
        4 m from the route); None keeps all.
    merge_tolerance_m: straight runs of 2 m line pieces merge while within this distance.
    line_half_width_m: half width of a line piece's box (LANE_LINE_WIDTH / 4 = 0.0375 m); beams hit its face.
    dt: seconds per step, the yaw-rate denominator.
    """

    preset: str = "scenarioenv"
    lidar_beams: int = 120
    lidar_range_m: float = 50.0
    lidar_num_others: int = 0
    side_beams: int = 12
    side_range_m: float = 50.0
    lane_line_beams: int = 0
    lane_line_range_m: float = 50.0
    num_waypoints: int = 10
    navi_point_dist_m: float = 30.0
    waypoint_lateral: bool = False
    max_lateral_dist_m: float = 4.0
    max_lane_width_m: float = 4.5
    max_speed_km_h: float = 80.0
    max_steering: float = 60.0
    metadrive_shapes: bool = True
    map_region_m: float | None = 512.0
    corridor_margin_m: float | None = 30.0
    merge_tolerance_m: float = 0.01
    line_half_width_m: float = 0.0375
    dt: float = 0.1

    def __post_init__(self) -> None:
        counts = {
            "lidar_beams": self.lidar_beams,
            "lidar_num_others": self.lidar_num_others,
            "lane_line_beams": self.lane_line_beams,
        }
        for name, value in counts.items():
            if value < 0:
                raise ObservationConfigError(f"{name} must be >= 0, got {value}")
        if self.side_beams < 1:
            raise ObservationConfigError(f"side_beams must be >= 1, got {self.side_beams}")
        if self.num_waypoints < 2:
            raise ObservationConfigError(f"num_waypoints must be >= 2, got {self.num_waypoints}")
        ranges = (self.lidar_range_m, self.side_range_m, self.lane_line_range_m, self.navi_point_dist_m)
        if min(ranges) <= 0.0:
            raise ObservationConfigError("detector ranges and navi_point_dist_m must be positive")

    @property
    def dim(self) -> int:
        """Length of the observation vector."""
        return max(s.stop for s in layout(self).values())

    @property
    def corridor_m(self) -> float | None:
        """Distance from the route within which line pieces are kept (None: all)."""
        if self.corridor_margin_m is None:
            return None
        return max(self.side_range_m, self.lane_line_range_m) + self.corridor_margin_m


OBSERVATION_PRESETS: dict[str, ObservationConfig] = {
    "scenarioenv": ObservationConfig(),
    "cat": ObservationConfig(preset="cat", lidar_beams=30, lidar_num_others=3, side_beams=30, lane_line_beams=12),
}
"""Named observation configurations. "scenarioenv": MetaDrive 0.4.3 ScenarioEnv's default (161).
"cat": CAT's sensors (cat_RLtrain.py: 30-beam 50 m lidar with 3 nearest vehicles, 30-beam side
detector, 12-beam lane-line detector) in the same 0.4.3 layout (112 values)."""


def observation_preset(name: str, **overrides: object) -> ObservationConfig:
    """The named preset, optionally with fields replaced."""
    try:
        cfg = OBSERVATION_PRESETS[name]
    except KeyError:
        known = ", ".join(OBSERVATION_PRESETS)
        raise ObservationConfigError(f"unknown observation preset '{name}' (known: {known})") from None
    return replace(cfg, **overrides) if overrides else cfg  # type: ignore[arg-type]


@lru_cache(maxsize=64)
def layout(cfg: ObservationConfig) -> dict[str, slice]:
    """Field name -> slice of the observation vector, in MetaDrive's order."""
    w = cfg.num_waypoints - 1
    sizes = [
        ("side_detector", cfg.side_beams),
        ("heading_diff", 1),
        ("speed", 1),
        ("steering", 1),
        ("last_action", 2),
        ("yaw_rate", 1),
        ("lane_line", max(cfg.lane_line_beams, 1)),
        ("waypoints", 2 * w),
        ("nav_lateral", 1),
        ("nav_heading", 1),
        ("nav_unused", 2 * cfg.num_waypoints + 2 - 2 * w - 2),
        ("others", 4 * cfg.lidar_num_others if cfg.lidar_beams else 0),
        ("lidar", cfg.lidar_beams),
    ]
    out, start = {}, 0
    for name, n in sizes:
        if n > 0:
            out[name] = slice(start, start + n)
            start += n
    return out
