"""`SimState` and `StepInfo`: the typed, frozen values `core.step` maps from and to.

A `SimState` is everything that changes during an episode, for B environments at once; the static
scenario data lives in `ScenarioBatch` (`row[b]` says which batch row environment b plays). All
arrays are NumPy, float32 unless noted, leading dimension B, read-only; a new state is built every
step (waymax style) and no function mutates one. Episode flags (`crash_*`, `out_of_road`,
`success`) are sticky over the episode; the flags of one step are in `StepInfo`. This module
holds types only and must never compute simulation logic.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

F32 = NDArray[np.float32]
B8 = NDArray[np.bool_]
I32 = NDArray[np.int32]


@dataclass(frozen=True, eq=False)
class SimState:
    """State of B environments after `t - start` steps.

    row:           int32[B], the ScenarioBatch row each environment plays.
    t:             int32[B], current log frame (background agents are shown at this frame).
    ego_xy:        float32[B, 2], metres, ego box centre, scenario frame.
    heading:       float32[B], radians in [-pi, pi), counter-clockwise from +x.
    speed:         float32[B], m/s, >= 0: the norm of `velocity` (MetaDrive's `BaseVehicle.speed`).
    velocity:      float32[B, 2], m/s, world frame, the ego body's velocity (with sideslip: not along `heading`
                   in a turn under the raycast dynamics).
    chassis:       float32[B, 13], the raycast vehicle's rigid body (`sim/vehicle.py`: centre of mass xyz,
                   quaternion wxyz, linear and angular velocity); one physics sub-step ahead of the reported pose.
    steering:      float32[B], last steering action in [-1, 1] (front-wheel angle / max_steering).
    throttle:      float32[B], last throttle/brake action in [-1, 1].
    prev_heading:  float32[B], radians, heading before the last step (yaw rate = wrap(heading - prev) / dt).
    route_long:    float32[B], metres, arclength of the ego's projection on the reference line
                   at the last localisation (the "previous" position of the driving reward).
    route_lat:     float32[B], metres, signed lateral offset from the reference line (right +, MetaDrive).
    rc_raw:        float32[B], raw route completion (ScenarioEnv's `route_completion`, unclipped).
    rc:            float32[B], clip(rc_raw, 0, 1), the metric route completion.
    present:       bool[B, N], background agents in the scene at frame t (valid, eligible, spawned).
    eligible:      bool[B, N], agents MetaDrive would ever spawn (static per episode).
    done:          bool[B], the episode has ended (terminated or truncated); done rows no longer change.
    terminated:    bool[B], ended by success / out-of-road / a crash with its *_done flag.
    truncated:     bool[B], ended at the last logged frame without terminating.
    crash_vehicle: bool[B], the ego overlapped a VEHICLE at some step of this episode.
    crash_human:   bool[B], ... a PEDESTRIAN or CYCLIST.
    crash_object:  bool[B], ... an OTHER object (cone, barrier).
    out_of_road:   bool[B], out of road at some step (|lat| > max_lateral_dist or rc_raw < min_route_completion).
    success:       bool[B], arrived (rc_raw > 0.95 or a reference line shorter than 2 m) at some step.
    on_line_steps: int32[B], steps with the ego box on a continuous line or road edge.
    reward_sum:    float32[B], sum of step rewards.
    cost_sum:      float32[B], sum of step costs.
    min_ttc:       float32[B], seconds, minimum time-to-collision over the steps (inf: never within the horizon).
    steps:         int32[B], steps taken in this episode.
    trace:         float32[B, T, 3] or None, (x m, y m, heading rad) at each frame (NaN before start /
                   after the end); only when `reset(..., record_trace=True)`.
    identity_rows: bool, `row` is arange(B) over a batch of B rows (lets the step skip gathers).
    """

    row: I32
    t: I32
    ego_xy: F32
    heading: F32
    speed: F32
    velocity: F32
    chassis: F32
    steering: F32
    throttle: F32
    prev_heading: F32
    route_long: F32
    route_lat: F32
    rc_raw: F32
    rc: F32
    present: B8
    eligible: B8
    done: B8
    terminated: B8
    truncated: B8
    crash_vehicle: B8
    crash_human: B8
    crash_object: B8
    out_of_road: B8
    success: B8
    on_line_steps: I32
    reward_sum: F32
    cost_sum: F32
    min_ttc: F32
    steps: I32
    trace: F32 | None = None
    identity_rows: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def batch_size(self) -> int:
        return int(self.t.shape[0])

    @property
    def crash(self) -> B8:
        """bool[B], any crash this episode (ScenarioEnv's `crash`: vehicle, object or human)."""
        return self.crash_vehicle | self.crash_human | self.crash_object

    def replace(self, **changes: Any) -> SimState:
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class StepInfo:
    """What one `step` produced, [B] each (rows that were already done report zeros / False).

    reward, cost:        float32, this step's ScenarioEnv reward and cost.
    reward_terms:        dict name -> float32[B] (reward.REWARD_TERMS; "total" equals `reward`).
    terminated, truncated: bool, the episode ended at this step (for this reason).
    active:              bool, the row stepped (it was not done before).
    crash_vehicle, crash_human, crash_object, crash: bool, overlaps at this step.
    collided_agent:      int32, batch agent slot of the first overlapped agent, -1 if none.
    on_white_line, on_yellow_line: bool, ego box on a continuous white line / road edge, yellow line.
    out_of_road_lateral: bool, |lat| > max_lateral_dist (penalised and costed).
    out_of_road:         bool, out_of_road_lateral or rc_raw < min_route_completion (terminates).
    success:             bool, arrived at this step.
    rc_raw, rc:          float32, route completion after the step (raw, clipped).
    lateral:             float32 m, signed offset from the reference line (right +, MetaDrive).
    ttc:                 float32 s, minimum TTC to any present agent now (inf if none / not computed).
    """

    reward: F32
    cost: F32
    reward_terms: dict[str, F32]
    terminated: B8
    truncated: B8
    active: B8
    crash_vehicle: B8
    crash_human: B8
    crash_object: B8
    crash: B8
    collided_agent: I32
    on_white_line: B8
    on_yellow_line: B8
    out_of_road_lateral: B8
    out_of_road: B8
    success: B8
    rc_raw: F32
    rc: F32
    lateral: F32
    ttc: F32

    def row(self, i: int) -> dict[str, Any]:
        """Environment i's values as plain Python scalars (for gymnasium `info` dicts)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, dict):
                out[f.name] = {k: float(v[i]) for k, v in value.items()}
            else:
                out[f.name] = value[i].item()
        return out
