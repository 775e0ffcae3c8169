"""Navigation and ego-state values of MetaDrive's observation, batched over B egos.

The reference path is the simulator's `Route` (route.py: MetaDrive's PointLane, its checkpoints
every 2 m, and the ego's localisation `long`/`lat`, lat positive to the right). On top of it this
module writes the values of `TrajectoryNavigation.update_localization` (`navigation_features`) and
of `StateObservation.vehicle_state` (`ego_features`), keeping MetaDrive 0.4.3's quirks: only
NUM_WAY_POINT - 1 way-points are written, the last two navigation slots stay 0, and the lane-line
slot / heading difference use the PointLane segment picked by `segment(long)` (first segment whose
end + 0.1 m reaches long), one rule away from `heading_theta_at`'s. Everything is float32.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.route import CHECKPOINT_SPACING_M, Route


def lateral_direction(route: Route, rows: NDArray[np.integer], long: NDArray[np.float32]) -> NDArray[np.float32]:
    """`InterpolatingLine.lateral_direction(long)`: right-hand unit normal of `segment(long)`, [B, 2].

    rows: the route row of each ego.
    """
    reach = route.seg_mask[rows] & (route.seg_cum[rows] + route.seg_len[rows] + np.float32(0.1) >= long[:, None])
    last = np.maximum(route.count[rows].astype(np.intp) - 2, 0)
    idx = np.where(reach.any(axis=1), np.argmax(reach, axis=1), last)
    d = route.seg_dir[rows, idx]
    return np.stack([d[:, 1], -d[:, 0]], axis=1)


def _unit(x: NDArray[Any]) -> NDArray[np.float32]:
    """clip(x, 0, 1) without np.clip's per-call overhead."""
    return np.minimum(np.maximum(x, np.float32(0.0)), np.float32(1.0))


def navigation_features(
    route: Route,
    rows: NDArray[np.integer],
    pos: NDArray[np.float32],
    heading: NDArray[np.float32],
    long: NDArray[np.float32],
    lat: NDArray[np.float32],
    heading_at_long: NDArray[np.float32],
    *,
    num_waypoints: int,
    navi_point_dist: float,
    max_lateral_dist: float,
    waypoint_lateral: bool,
) -> NDArray[np.float32]:
    """`TrajectoryNavigation._navi_info` of B egos on route rows `rows`, float32[B, 2 * num_waypoints + 2].

    Way-point k (0 <= k < num_waypoints - 1) is checkpoint next + 1 + k, next = int(long / 2) + 1
    (clamped to the checkpoints): its offset from the ego, cut to `navi_point_dist` m, in the ego
    frame as clip((x / navi_point_dist + 1) / 2) for forward, then for left (`waypoint_lateral`)
    or forward again (MetaDrive 0.4.3, whose tuple assignment broadcasts the forward value). Then
    clip((lat / max_lateral_dist + 1) / 2), clip((wrap(heading_at_long - heading) / pi + 1) / 2), 0, 0.
    """
    bsz = len(pos)
    out = np.zeros((bsz, 2 * num_waypoints + 2), dtype=np.float32)
    last = route.num_checkpoints[rows].astype(np.int64) - 1
    nxt = np.minimum(np.maximum(np.trunc(long / CHECKPOINT_SPACING_M).astype(np.int64) + 1, 0), last)
    idx = np.minimum(nxt[:, None] + np.arange(1, num_waypoints)[None, :], last[:, None])
    vec = route.checkpoints[np.asarray(rows)[:, None], idx] - pos[:, None, :]  # [B, W-1, 2]
    norm = np.hypot(vec[..., 0], vec[..., 1])
    vec = vec * np.where(norm > navi_point_dist, navi_point_dist / np.maximum(norm, 1e-9), 1.0)[..., None]
    ch, sh = np.cos(heading)[:, None], np.sin(heading)[:, None]
    fwd = _unit(((ch * vec[..., 0] + sh * vec[..., 1]) / navi_point_dist + 1.0) / 2.0)
    left = _unit(((-sh * vec[..., 0] + ch * vec[..., 1]) / navi_point_dist + 1.0) / 2.0) if waypoint_lateral else fwd
    w = num_waypoints - 1
    out[:, 0 : 2 * w : 2] = fwd
    out[:, 1 : 2 * w : 2] = left
    out[:, 2 * w] = _unit((lat / max_lateral_dist + 1.0) / 2.0)
    err = (heading_at_long - heading + np.pi) % (2.0 * np.pi) - np.pi
    out[:, 2 * w + 1] = _unit((err / np.pi + 1.0) / 2.0)
    return out


def ego_features(
    heading: NDArray[np.float32],
    speed: NDArray[np.float32],
    last_action: NDArray[np.float32],
    prev_heading: NDArray[np.float32],
    lateral_dir: NDArray[np.float32],
    *,
    max_speed_km_h: float,
    max_steering: float,
    dt: float,
) -> NDArray[np.float32]:
    """`StateObservation.vehicle_state`'s six ego values, float32[B, 6].

    0 heading_diff: cos(ego heading, the path's right normal) / 2 + 0.5 (0.5 = parallel to the path);
    1 speed: clip((km/h + 1) / (max_speed_km_h + 1)); 2 steering: clip((steer / MAX_STEERING + 1) / 2),
    steer the last normalised command, MAX_STEERING = 60 (so it stays within 0.5 +- 0.0083);
    3-4 the last action (steer, throttle) as clip((a + 1) / 2); 5 yaw rate: arccos(clip(cos dpsi, 0, 1)) / dt
    clipped to [0, 1] (unsigned).
    """
    out = np.empty((len(heading), 6), dtype=np.float32)
    cos = np.cos(heading) * lateral_dir[:, 0] + np.sin(heading) * lateral_dir[:, 1]
    out[:, 0] = np.minimum(np.maximum(cos, -1.0), 1.0) * np.float32(0.5) + np.float32(0.5)
    out[:, 1] = _unit((np.abs(speed) * np.float32(3.6) + np.float32(1.0)) / np.float32(max_speed_km_h + 1.0))
    act = np.minimum(np.maximum(last_action, -1.0), 1.0)
    out[:, 2] = _unit((act[:, 0] / np.float32(max_steering) + np.float32(1.0)) * np.float32(0.5))
    out[:, 3:5] = _unit((act + np.float32(1.0)) * np.float32(0.5))
    out[:, 5] = _unit(np.arccos(_unit(np.cos(heading - prev_heading))) / np.float32(dt))
    return out
