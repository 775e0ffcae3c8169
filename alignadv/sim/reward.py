"""ScenarioEnv's reward and cost, as small named terms (MetaDrive 0.4.3 `ScenarioEnv.reward_function`).

Per step, with the ego localised after its move (`route.localize`):

    dense  = driving + lateral + heading + steering_range        (`no_negative_reward`: max(dense, 0))
    total  = dense, replaced in this order by  −crash_vehicle / −crash_object / −crash_human penalty
             (whichever happened, the last listed wins), then −on_lane_line_penalty, then
             +success_reward, or else −out_of_road_penalty (|lat| > max_lateral_dist only).

So `total` is *not* the sum of the terms: each event term holds the value it replaces the reward
with (0 when the event did not happen), and `total` applies ScenarioEnv's replacement order.
Cost = Σ over {crash_vehicle, crash_object, crash_human, |lat| > max_lateral_dist} of its cost
(1 each by default; touching a line costs nothing). Every function is vectorised over [B] and
must never read simulator state beyond its arguments.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.config import SimConfig

F32 = np.float32
Array = NDArray[np.float32]
Mask = NDArray[np.bool_]

REWARD_TERMS = (
    "driving",
    "lateral",
    "heading",
    "steering_range",
    "dense",
    "crash",
    "on_lane_line",
    "success",
    "out_of_road",
    "total",
)
"""Keys of `StepInfo.reward_terms` (and of gymnasium `info["reward_terms"]`)."""


def metadrive_wrap(angle: Array) -> Array:
    """MetaDrive's `wrap_to_pi`: radians to (-pi, pi]."""
    a = np.mod(angle, 2.0 * np.pi)
    return np.where(a > np.pi, a - 2.0 * np.pi, a).astype(F32)


def driving_term(long_now: Array, long_prev: Array, cfg: SimConfig) -> Array:
    """driving_reward × metres of progress along the reference line since the last step."""
    return (F32(cfg.driving_reward) * (long_now - long_prev)).astype(F32)


def lateral_term(lat: Array, cfg: SimConfig) -> Array:
    """−lateral_penalty × |lat| / max_lateral_dist (lat in metres)."""
    return (-F32(cfg.lateral_penalty) * np.abs(lat) / F32(cfg.max_lateral_dist)).astype(F32)


def heading_error(heading: Array, ref_heading: Array, cfg: SimConfig) -> Array:
    """Heading error / pi as ScenarioEnv computes it (config `heading_penalty_metadrive_wrap`)."""
    if cfg.heading_penalty_metadrive_wrap:
        return (metadrive_wrap(np.abs(metadrive_wrap(heading) - ref_heading)) / np.pi).astype(F32)
    return (np.abs(metadrive_wrap(heading - ref_heading)) / np.pi).astype(F32)


def heading_term(heading: Array, ref_heading: Array, cfg: SimConfig) -> Array:
    """−heading_penalty × heading error / pi."""
    return (-F32(cfg.heading_penalty) * heading_error(heading, ref_heading, cfg)).astype(F32)


def steering_range_term(speed: Array, steering: Array, cfg: SimConfig) -> Array:
    """steering_range_penalty × min(1 / max(speed m/s, 0.01) − |steering|, 0): <= 0."""
    allowed = 1.0 / np.maximum(speed, F32(cfg.min_speed_for_steering))
    return (F32(cfg.steering_range_penalty) * np.minimum(allowed - np.abs(steering), 0.0)).astype(F32)


def crash_term(crash_vehicle: Mask, crash_object: Mask, crash_human: Mask, cfg: SimConfig) -> Array:
    """The crash replacement value (−penalty of the last crash kind in ScenarioEnv's order), 0 if none."""
    value = np.zeros(crash_vehicle.shape, dtype=F32)
    value = np.where(crash_vehicle, -F32(cfg.crash_vehicle_penalty), value)
    value = np.where(crash_object, -F32(cfg.crash_object_penalty), value)
    return np.where(crash_human, -F32(cfg.crash_human_penalty), value).astype(F32)


def on_lane_line_term(on_line: Mask, cfg: SimConfig) -> Array:
    """−on_lane_line_penalty where the ego box touches a continuous line or road edge, else 0."""
    return np.where(on_line, -F32(cfg.on_lane_line_penalty), F32(0.0)).astype(F32)


def success_term(success: Mask, cfg: SimConfig) -> Array:
    return np.where(success, F32(cfg.success_reward), F32(0.0)).astype(F32)


def out_of_road_term(out_of_road_lateral: Mask, cfg: SimConfig) -> Array:
    return np.where(out_of_road_lateral, -F32(cfg.out_of_road_penalty), F32(0.0)).astype(F32)


def step_reward(
    *,
    long_now: Array,
    long_prev: Array,
    lat: Array,
    heading: Array,
    ref_heading: Array,
    speed: Array,
    steering: Array,
    crash_vehicle: Mask,
    crash_object: Mask,
    crash_human: Mask,
    on_line: Mask,
    success: Mask,
    out_of_road_lateral: Mask,
    cfg: SimConfig,
) -> dict[str, Array]:
    """All REWARD_TERMS for one step; "total" is the reward (module docstring)."""
    terms = {
        "driving": driving_term(long_now, long_prev, cfg),
        "lateral": lateral_term(lat, cfg),
        "heading": heading_term(heading, ref_heading, cfg),
        "steering_range": steering_range_term(speed, steering, cfg),
    }
    dense = terms["driving"] + terms["lateral"] + terms["heading"] + terms["steering_range"]
    terms["dense"] = np.maximum(dense, 0.0).astype(F32) if cfg.no_negative_reward else dense.astype(F32)
    terms["crash"] = crash_term(crash_vehicle, crash_object, crash_human, cfg)
    terms["on_lane_line"] = on_lane_line_term(on_line, cfg)
    terms["success"] = success_term(success, cfg)
    terms["out_of_road"] = out_of_road_term(out_of_road_lateral & ~success, cfg)
    total = np.where(crash_vehicle | crash_object | crash_human, terms["crash"], terms["dense"])
    total = np.where(on_line, terms["on_lane_line"], total)
    total = np.where(success, terms["success"], np.where(out_of_road_lateral, terms["out_of_road"], total))
    terms["total"] = total.astype(F32)
    return terms


def step_cost(
    crash_vehicle: Mask, crash_object: Mask, crash_human: Mask, out_of_road_lateral: Mask, cfg: SimConfig
) -> Array:
    """ScenarioEnv's cost: the sum of the costs of the events of this step."""
    cost = (
        crash_vehicle * F32(cfg.crash_vehicle_cost)
        + crash_object * F32(cfg.crash_object_cost)
        + crash_human * F32(cfg.crash_human_cost)
        + out_of_road_lateral * F32(cfg.out_of_road_cost)
    )
    return cost.astype(F32)
