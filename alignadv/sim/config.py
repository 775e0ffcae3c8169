"""Simulator constants: MetaDrive ScenarioEnv defaults and the ego vehicle's physical limits.

Every number the simulator uses lives here, with its unit, as a frozen dataclass (STYLE habit 4).
Defaults reproduce MetaDrive 0.4.3 `ScenarioEnv` (`SCENARIO_ENV_CONFIG`, `BaseVehicle`,
`DefaultVehicle`, `TrajectoryNavigation`; see `shared/reference/METADRIVE_SCENARIOENV.md`), so a
reward, a cost or a verdict computed here means what ScenarioEnv's means. This module must never
import MetaDrive or read the environment.

Ego vehicle: MetaDrive's `DefaultVehicle` is a Bullet raycast vehicle, and so is ours by default
(`dynamics="raycast"`, `RaycastVehicle`: Bullet's suspension, friction-circle and impulse code on flat
ground, batched in `sim/vehicle.py`; it reproduces MetaDrive's recorded step, ramp and random-action
responses within 0.11 m after 3 s and its yaw-rate response within 1 %, where the kinematic model is off
by up to 18 m and a factor 0.26–2.1: `benchmarks/bench_vehicle.py`, probe data recorded by
`benchmarks/metadrive/vehicle_probe.py grid` on 2026-12-16). `dynamics="kinematic"` keeps the earlier
kinematic bicycle (`VehicleLimits`), referenced at the box centre, with the action mapped so that its
straight-line step response matches the DefaultVehicle's (engine/brake forces are drawn per vehicle
from BoxSpace(750, 850) N and BoxSpace(80, 180) N·s; both models use the means). The kinematic mapping
also serves the expert's self-forecast and the controllers' inverse dynamics:

| quantity     | MetaDrive source                     | measured (MetaDrive 0.4.3)           | kinematic model         |
|--------------|--------------------------------------|--------------------------------------|-------------------------|
| action       | [steering, throttle_brake], clipped  | —                                    | same order, clipped     |
| steering     | steering × max_steering (40 deg)     | κ = 0.055, 0.137, 0.27 1/m at        | δ = 40 deg × steering;  |
|              | on the front wheels                  | steering 0.2, 0.5, 1.0 (1–4 m/s)     | κ = 0.057, 0.144, 0.306 |
| wheelbase    | FRONT 1.05234 m + REAR 1.4166 m      | —                                    | L 2.469 m, lr 1.4166 m  |
| throttle > 0 | 800 N (750–850) × 4 wheels / 1100 kg | +2.76 m/s² (engine 759 N), linear    | +2.909 m/s² × throttle  |
| throttle = 0 | rolling brake 2 N·s/wheel/0.02 s     | −0.36 m/s²                           | −0.364 m/s² (coast)     |
| throttle < 0 | brake 130 N·s (80–180) × abs(b)      | −1.63 (b −0.1), −4.88 (b −0.3) m/s²  | −min(23.64 × abs(b),    |
|              | per wheel per 0.02 s; no reverse     | (brake 89), linear; floor −11.2 m/s² | 11.2) m/s²              |
| max speed    | max_speed_km_h 80: engine cut        | saturates at 22.2–22.4 m/s           | v ≤ 22.22 m/s           |
| grip         | wheel_friction 0.9                   | a_lat saturates ≈ 8.5 m/s² at 15 m/s | v²κ ≤ 8.5 m/s²          |
| box          | DEFAULT_LENGTH/WIDTH 4.515 × 1.852   | env.agent.LENGTH/WIDTH 4.515/1.852   | ego_box "metadrive";    |
|              | m (the SDC's logged box is unused)   | in ScenarioEnv on every file         | "log": the SDC's box    |

The kinematic model has no steering scrub (MetaDrive loses speed in hard turns), no yaw-rate
build-up, no sideslip and no load transfer; the raycast model has all four. Neither reverses
(ScenarioEnv's `enable_reverse` is False). After a contact with a vehicle the ego is blocked and pushed
(`contact_response`, `sim/contact_response.py`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

from alignadv.scenario.types import DT


@dataclass(frozen=True)
class VehicleLimits:
    """Ego kinematic-bicycle parameters (module table): the MetaDrive DefaultVehicle, measured."""

    wheelbase: float = 1.05234 + 1.4166
    """L, metres between the axles (DefaultVehicle FRONT_WHEELBASE + REAR_WHEELBASE)."""
    rear_to_center: float = 1.4166
    """lr, metres from the rear axle to the reference point (box centre)."""
    max_steering_deg: float = 40.0
    """Front-wheel angle at |steering| = 1, degrees (`max_steering`)."""
    max_acceleration: float = 4 * 800.0 / 1100.0
    """m/s² at throttle = 1 (4 wheels × 800 N engine force / 1100 kg)."""
    brake_gain: float = 4 * 130.0 / (1100.0 * 0.02)
    """m/s² of deceleration per unit of brake (4 wheels × 130 N·s per 0.02 s sub-step / 1100 kg)."""
    max_deceleration: float = 11.2
    """m/s², the tyre-friction limit of braking measured in MetaDrive 0.4.3 (action −1)."""
    coast_deceleration: float = 4 * 2.0 / (1100.0 * 0.02)
    """m/s² when throttle_brake is exactly 0 (MetaDrive's rolling brake of 2 N·s per wheel)."""
    max_speed: float = 80.0 / 3.6
    """m/s (`max_speed_km_h` = 80): no engine force above it; we clip the speed to it."""
    max_lateral_acceleration: float | None = 8.5
    """m/s², grip limit v²·κ; None turns the limit off (pure kinematic bicycle)."""
    metadrive_length: float = 4.515
    """m, DefaultVehicle DEFAULT_LENGTH: the ego box ScenarioEnv actually collides with."""
    metadrive_width: float = 1.852
    """m, DefaultVehicle DEFAULT_WIDTH."""

    @property
    def max_steering(self) -> float:
        """Front-wheel angle at |steering| = 1, radians."""
        return math.radians(self.max_steering_deg)


@dataclass(frozen=True)
class RaycastVehicle:
    """MetaDrive 0.4.3's DefaultVehicle as the Bullet raycast vehicle it is (`sim/vehicle.py`).

    Every value is read from MetaDrive's source (`component/vehicle/base_vehicle.py`, `vehicle_type.py`,
    `component/pg_space.py`, `engine/core/physics_world.py`, `envs/base_env.py`) or Bullet's
    (`btRaycastVehicle.cpp`, `btVehicleRaycaster`; panda3d's `BulletVehicle` defaults), and was checked
    against the live body in the MetaDrive venv (mass, inertia, wheel hard points, suspension forces,
    sub-step states: `benchmarks/metadrive/vehicle_probe.py`, 2026-12-16). Engine and brake forces are the
    means of MetaDrive's per-vehicle draws (BoxSpace(750, 850) N, BoxSpace(80, 180) N·s).
    """

    mass: float = 1100.0
    """kg, DefaultVehicle MASS."""
    length: float = 4.515
    """m, chassis box (DEFAULT_LENGTH); the inertia is the box's, as Bullet computes it."""
    width: float = 1.852
    """m, DEFAULT_WIDTH."""
    height: float = 1.19
    """m, DEFAULT_HEIGHT."""
    front_axle: float = 1.05234
    """m ahead of the centre of mass, the front wheels' hard points (FRONT_WHEELBASE)."""
    rear_axle: float = 1.4166
    """m behind the centre of mass (REAR_WHEELBASE)."""
    half_track: float = 0.815
    """m, lateral offset of each wheel (LATERAL_TIRE_TO_CENTER)."""
    hardpoint_height: float = 0.313 - 0.2
    """m above the centre of mass: TIRE_RADIUS − CHASSIS_TO_WHEEL_AXIS."""
    wheel_radius: float = 0.313
    """m, TIRE_RADIUS."""
    suspension_rest: float = 0.4
    """m, suspension rest length (panda3d BulletVehicle's default; MetaDrive does not set it)."""
    suspension_travel: float = 0.15
    """m, ± travel around the rest length (SUSPENSION_LENGTH 15 cm)."""
    suspension_stiffness: float = 40.0
    """1/s², per unit chassis mass (SUSPENSION_STIFFNESS)."""
    damping_compression: float = 1.2
    """1/s, per unit chassis mass (setWheelsDampingCompression)."""
    damping_relaxation: float = 4.8
    """1/s, per unit chassis mass (setWheelsDampingRelaxation)."""
    max_suspension_force: float = 6000.0
    """N, Bullet's default cap on one wheel's applied suspension force."""
    wheel_friction: float = 0.9
    """Friction-circle radius per unit suspension force (wheel_friction → setFrictionSlip)."""
    roll_influence: float = 0.5
    """Fraction of the side impulse's lever arm along the chassis up axis that is kept (setRollInfluence)."""
    side_damping: float = 0.2
    """Share of the axle-direction contact velocity a side impulse cancels per sub-step (Bullet's contactDamping)."""
    forward_friction_factor: float = 0.5
    """Weight of the forward impulse in the friction circle (Bullet's fwdFactor)."""
    gravity: float = 9.81
    """m/s² (physics_world.py)."""
    substep: float = 0.02
    """s, physics_world_step_size."""
    substeps: float = 5.0
    """Physics steps per action (decision_repeat); substep × substeps = dt."""
    engine_force: float = 800.0
    """N per wheel at throttle 1 (max_engine_force, mean of BoxSpace(750, 850)); all four wheels drive."""
    brake_force: float = 130.0
    """N·s per wheel per sub-step at brake 1 (max_brake_force, mean of BoxSpace(80, 180))."""
    rolling_brake: float = 2.0
    """N·s per wheel per sub-step when throttle_brake >= 0 (setBrake(2.0))."""
    max_speed_kmh: float = 80.0
    """km/h; above it the engine force is 0 (checked once per action, max_speed_km_h)."""
    max_steering_deg: float = 40.0
    """Front-wheel angle at |steering| = 1, degrees (max_steering)."""
    spawn_height: float = 0.0
    """m, height of the centre of mass at reset: ScenarioMapManager sets the spawn z to 0 ("a fake Z axis"),
    so the ego starts with its wheels in the ground and the suspension lifts it in the first second."""


@dataclass(frozen=True)
class SimConfig:
    """Every simulator constant, ScenarioEnv defaults (METADRIVE_SCENARIOENV.md) unless noted.

    Reward (per step, `reward.py`): dense = driving·Δlong − lateral·|lat|/max_lateral_dist −
    heading·Δψ/π + steering_range·min(1/max(v, 0.01) − |steer|, 0), clipped at 0 when
    `no_negative_reward`; then *replaced* by −crash penalty, by −on_lane_line_penalty, and finally
    by +success_reward or −out_of_road_penalty (ScenarioEnv's order). Cost: the sum of the crash
    and out-of-road costs that occur (1 each by default).
    """

    dt: float = DT
    """Seconds per step: one log frame (ScenarioEnv: decision_repeat 5 × 0.02 s)."""

    # ---- success and out-of-road (ScenarioEnv._is_arrive_destination / done_function)
    success_route_completion: float = 0.95
    """Success when the raw route completion exceeds this (unitless)."""
    min_route_length: float = 2.0
    """m; a reference path shorter than this counts as arrived (a static ego succeeds at once)."""
    max_lateral_dist: float = 4.0
    """m; out of road when |lateral offset from the reference path| exceeds it; also the /4 of the lateral penalty."""
    min_route_completion: float = -0.1
    """Out of road (termination only, no penalty or cost) when the raw route completion is below it."""

    # ---- reward values (SCENARIO_ENV_CONFIG)
    driving_reward: float = 1.0
    """Reward per metre of progress along the reference path."""
    lateral_penalty: float = 0.5
    """Penalty at |lat| = max_lateral_dist (scaled linearly)."""
    heading_penalty: float = 1.0
    """Penalty at a heading error of pi."""
    steering_range_penalty: float = 0.5
    """Weight of min(1/max(speed, 0.01) − |steering|, 0) (speed in m/s, steering in [-1, 1])."""
    min_speed_for_steering: float = 0.01
    """m/s, the floor in 1/max(speed, ·) of the steering-range term."""
    on_lane_line_penalty: float = 1.0
    """Reward is replaced by −this while the ego box touches a solid line or a road edge."""
    success_reward: float = 5.0
    out_of_road_penalty: float = 5.0
    crash_vehicle_penalty: float = 1.0
    crash_object_penalty: float = 1.0
    crash_human_penalty: float = 1.0
    no_negative_reward: bool = True
    """Clip the dense reward at 0 before the event replacements."""
    heading_penalty_metadrive_wrap: bool = True
    """Reproduce ScenarioEnv's `wrap_to_pi(abs(ψ − ψ_ref)) / pi`, which turns negative (a bonus) when the
    raw difference passes pi (e.g. driving west, ψ ≈ ±pi). False: the true |wrap(ψ − ψ_ref)| / pi."""

    # ---- cost (SCENARIO_ENV_CONFIG)
    crash_vehicle_cost: float = 1.0
    crash_object_cost: float = 1.0
    crash_human_cost: float = 1.0
    out_of_road_cost: float = 1.0
    """Charged when |lat| > max_lateral_dist (not for route completion < min_route_completion)."""

    # ---- termination and truncation
    success_done: bool = True
    """Success terminates (ScenarioEnv: always). False lets replay/eval run to the end of the log."""
    out_of_road_done: bool = True
    """Out-of-road terminates (ScenarioEnv: always)."""
    crash_vehicle_done: bool = False
    crash_object_done: bool = False
    crash_human_done: bool = False
    truncate_at_log_end: bool = True
    """Truncate at the last logged frame (T − 1 steps after frame 0), as the reference runs do."""

    # ---- collisions and background traffic (ScenarioTrafficManager)
    ego_box: Literal["metadrive", "log"] = "metadrive"
    """Ego box size: MetaDrive's DefaultVehicle 4.515 × 1.852 m, or the SDC's logged box."""
    filter_overlapping_car: bool = True
    """A log VEHICLE does not appear while its centre is within ±spawn_forward × ±spawn_side of the
    ego centre (ego frame) at the frame it would first appear; once present it stays until invalid.
    ScenarioEnv disables this when the ego replays its log (`replay_config` does the same)."""
    spawn_forward: float = 8.0
    """m, GENERATION_FORWARD_CONSTRAINT."""
    spawn_side: float = 2.0
    """m, GENERATION_SIDE_CONSTRAINT."""
    min_object_valid_frames: int = 20
    """OTHER objects (cones, barriers) valid on fewer frames are noise and never appear (MIN_VALID_FRAME_LEN)."""

    # ---- lane lines and road edges
    on_lane_line_check: bool = True
    """Test the ego box against solid lines and road edges each step (ScenarioEnv's continuous-line contact)."""
    lane_line_half_width: float = 0.0375
    """m, half width of a line's contact box (LANE_LINE_WIDTH / 4)."""
    out_of_road_on_road_edge: bool = False
    """Stricter option: the ego box touching a road edge also counts as out-of-road (not ScenarioEnv's default)."""

    # ---- time to collision (metric only; never affects reward)
    compute_ttc: bool = True
    """Compute the per-step time-to-collision (for min_ttc); off saves time in training rollouts."""
    ttc_horizon: float = 10.0
    """s; a first contact later than this counts as no collision (TTC = inf)."""
    ttc_radius: float = 50.0
    """m; only agents whose centre is within this distance of the ego centre are considered (the lidar range)."""

    # ---- ego dynamics
    dynamics: Literal["raycast", "kinematic"] = "raycast"
    """"raycast": MetaDrive's Bullet raycast vehicle (`sim/vehicle.py`, fields in `raycast`); "kinematic": the
    kinematic bicycle of `vehicle` (no sideslip, no load transfer; the model before 2026-12-16)."""
    raycast: RaycastVehicle = field(default_factory=RaycastVehicle)
    contact_response: bool = True
    """The ego is blocked and pushed by a vehicle it hits (`sim/contact_response.py`), as MetaDrive's rigid bodies
    are; False: it passes through (the behaviour before 2026-12-16). The crash counts either way."""
    contact_other_mass: float = 2200.0
    """kg, the effective mass the contact impulse assigns to the vehicle hit (inf: the log is immovable).
    MetaDrive's traffic cars weigh 800–1600 kg but are put back on their log every step, so they push harder
    than their mass; 2200 kg fits the speeds and positions after the four vehicle crashes of the constant-action
    transfer runs best (mean position gap 15 steps after the crash 1.1 m, against 2.3 m for 1100 kg and 1.6 m for
    an immovable log; grid 1100, 2200, 4400, inf × friction 0.25, 0.5; 2026-12-16,
    `benchmarks/metadrive/transfer_check.sh`)."""
    contact_friction: float = 0.25
    """Coulomb friction of a vehicle–vehicle contact: Bullet's product of the two bodies' frictions, 0.5 × 0.5
    (also the better of 0.25 and 0.5 in the fit of `contact_other_mass`)."""
    vehicle: VehicleLimits = field(default_factory=VehicleLimits)
    """Action mapping and the kinematic bicycle; also the expert's self-forecast and the controllers' inverse
    mapping (`dynamics.throttle_for_acceleration`, `steering_for_curvature`)."""


def replay_config(config: SimConfig) -> SimConfig:
    """`config` as ScenarioEnv runs a replayed ego: no overlap filter for log vehicles, and no contact response
    (ReplayEgoCarPolicy places the ego on its log every step, so nothing it touches can move it)."""
    from dataclasses import replace

    return replace(config, filter_overlapping_car=False, contact_response=False)
