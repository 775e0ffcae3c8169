"""Ego dynamics: MetaDrive-order action -> the next ego pose, by the raycast vehicle or a kinematic bicycle.

`advance` is what the simulator calls: with `SimConfig.dynamics == "raycast"` (the default) the ego is
MetaDrive's Bullet raycast vehicle (`sim/vehicle.py`, sideslip, load transfer, tyre friction, the
reported pose one physics sub-step behind the body); with `"kinematic"` it is the bicycle below (the
model of earlier versions, kept for comparison and as the expert's self-forecast). `spawn` gives the
ego's initial speed, velocity and chassis as MetaDrive's reset does.

The kinematic model:

Action a = [steering, throttle_brake] in [-1, 1]^2 (MetaDrive's order; values outside are clipped,
as `BaseVehicle._preprocess_action` does). The mapping and its measured MetaDrive counterpart are
the table in `config.py`: steering · 40 deg front-wheel angle; throttle > 0 accelerates linearly up
to 2.91 m/s² and never above 80 km/h; throttle = 0 coasts at −0.36 m/s²; throttle < 0 brakes at
23.6 m/s² per unit up to 11.2 m/s²; speed never goes below 0 (no reverse).

Kinematic bicycle referenced at the box centre (MetaDrive reports the chassis centre): slip angle
tan β = (lr / L) tan δ, path curvature κ = cos β tan δ / L, capped so that v²|κ| <= the lateral
grip limit (κ and tan β scaled together). One step of dt: the speed changes linearly (stopping
exactly at 0 mid-step when braking), the heading by κ · distance, and the centre moves along the
exact chord of that constant-curvature arc, in direction ψ + Δψ/2 + β. This module is pure
arithmetic on arrays [B]; it must never look at scenarios or agents.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import wrap_angle
from alignadv.sim import vehicle
from alignadv.sim.config import SimConfig, VehicleLimits

F32 = np.float32
Array = NDArray[np.float32]


def clip_action(action: NDArray[np.floating]) -> Array:
    """float32[B, 2] in [-1, 1]; NaN becomes 0 (a NaN action must not poison the state)."""
    a = np.asarray(action, dtype=F32).reshape(-1, 2)
    return np.clip(np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)


def longitudinal_acceleration(throttle: Array, speed: Array, limits: VehicleLimits) -> Array:
    """m/s² for throttle_brake [B] at speed [B] m/s (module docstring)."""
    engine = np.where(
        speed < limits.max_speed, throttle * F32(limits.max_acceleration), -F32(limits.coast_deceleration)
    )
    brake = -np.minimum(-throttle * F32(limits.brake_gain), F32(limits.max_deceleration))
    coast = np.full_like(throttle, -limits.coast_deceleration)
    return np.where(throttle > 0, engine, np.where(throttle < 0, brake, coast)).astype(F32)


def steering_angle(steering: Array, limits: VehicleLimits) -> Array:
    """Front-wheel angle, radians, for normalised steering [B]."""
    return (steering * F32(limits.max_steering)).astype(F32)


def bicycle_step(
    xy: Array, heading: Array, speed: Array, accel: Array, delta: Array, dt: float, limits: VehicleLimits
) -> tuple[Array, Array, Array]:
    """One dt step of the centre-referenced kinematic bicycle: (xy [B, 2] m, heading [B] rad, speed [B] m/s)."""
    v_cap = np.maximum(F32(limits.max_speed), speed)  # a log may start faster than max_speed
    stops = speed + accel * dt < 0
    t_move = np.where(stops, speed / np.maximum(-accel, F32(1e-6)), F32(dt))
    v1 = np.where(stops, F32(0.0), np.minimum(speed + accel * dt, v_cap))
    dist = np.where(stops, 0.5 * speed * t_move, 0.5 * (speed + v1) * dt).astype(F32)
    tan_d = np.tan(delta)
    tan_b = F32(limits.rear_to_center / limits.wheelbase) * tan_d
    kappa = tan_d / (F32(limits.wheelbase) * np.sqrt(1.0 + tan_b * tan_b))  # cos β tan δ / L
    if limits.max_lateral_acceleration is not None:
        v_hi = np.maximum(speed, v1)
        demand = v_hi * v_hi * np.abs(kappa)
        scale = np.where(
            demand > limits.max_lateral_acceleration, limits.max_lateral_acceleration / np.maximum(demand, 1e-9), 1.0
        )
        kappa, tan_b = kappa * scale, tan_b * scale
    dpsi = kappa * dist
    chord = dist * np.sinc(dpsi / (2.0 * np.pi))  # exact chord 2 sin(Δψ/2)/κ of the arc
    direction = heading + 0.5 * dpsi + np.arctan(tan_b)
    new_xy = xy + np.stack([chord * np.cos(direction), chord * np.sin(direction)], axis=-1)
    return new_xy.astype(F32), wrap_angle(heading + dpsi).astype(F32), v1.astype(F32)


def apply_action(
    xy: Array, heading: Array, speed: Array, action: NDArray[np.floating], dt: float, limits: VehicleLimits
) -> tuple[Array, Array, Array, Array]:
    """The kinematic model: clip `action` [B, 2] and advance the bicycle: (xy, heading, speed, clipped action)."""
    a = clip_action(action)
    accel = longitudinal_acceleration(a[:, 1], speed, limits)
    new_xy, new_heading, new_speed = bicycle_step(
        xy, heading, speed, accel, steering_angle(a[:, 0], limits), dt, limits
    )
    return new_xy, new_heading, new_speed, a


@dataclass(frozen=True)
class EgoMotion:
    """The ego after one step of its dynamics, [B] each (float32).

    xy [B, 2] m and heading rad: the reported pose; speed m/s (>= 0); velocity [B, 2] m/s, world frame (with
    sideslip under "raycast"; speed × heading direction under "kinematic"); chassis [B, 13] the raycast body
    (`sim/vehicle.py`; under "kinematic" only the pose and velocity slots are kept up to date); action [B, 2]
    the clipped action that was applied.
    """

    xy: Array
    heading: Array
    speed: Array
    velocity: Array
    chassis: Array
    action: Array


class EgoState(Protocol):
    """What `advance` reads of a state (SimState or the decoupled rollout's view)."""

    @property
    def ego_xy(self) -> Array: ...
    @property
    def heading(self) -> Array: ...
    @property
    def speed(self) -> Array: ...
    @property
    def velocity(self) -> Array: ...
    @property
    def chassis(self) -> Array: ...


def advance(state: EgoState, action: NDArray[np.floating], config: SimConfig) -> EgoMotion:
    """One dt step of every ego under `action` float[B, 2] = [steering, throttle_brake] (module docstring)."""
    if config.dynamics == "raycast":
        a = clip_action(action)
        chassis, xy, heading, speed, velocity = vehicle.step(state.chassis, a, config.raycast)
        return EgoMotion(xy, heading, speed, velocity, chassis, a)
    xy, heading, speed, a = apply_action(state.ego_xy, state.heading, state.speed, action, config.dt, config.vehicle)
    velocity = heading_velocity(heading, speed)
    chassis = state.chassis.copy()
    chassis[:, vehicle.POS.start : vehicle.POS.start + 2] = xy
    chassis[:, vehicle.VEL.start : vehicle.VEL.start + 2] = velocity
    return EgoMotion(xy, heading, speed, velocity, chassis, a)


def spawn(xy: Array, heading: Array, logged_velocity: Array, config: SimConfig) -> tuple[Array, Array, Array]:
    """(speed [B], velocity [B, 2], chassis [B, 13]) of egos placed at xy / heading with the SDC's logged velocity.

    "raycast": ScenarioEnv's reset — the body takes the logged velocity vector whole (`set_velocity`), so the
    speed is its norm. "kinematic": the forward component, clipped at 0 (no reverse), along the heading.
    """
    if config.dynamics == "raycast":
        velocity = np.asarray(logged_velocity, F32)
        speed = np.hypot(velocity[:, 0], velocity[:, 1]).astype(F32)
    else:
        cs = np.stack([np.cos(heading), np.sin(heading)], axis=-1).astype(F32)
        speed = np.maximum(np.sum(logged_velocity * cs, axis=-1), 0.0).astype(F32)
        velocity = heading_velocity(heading, speed)
    return speed, velocity, vehicle.spawn_chassis(xy, heading, velocity, config.raycast)


def heading_velocity(heading: Array, speed: Array) -> Array:
    """float32[B, 2]: speed [B] m/s along heading [B] rad (the velocity of a vehicle without sideslip)."""
    return (speed[:, None] * np.stack([np.cos(heading), np.sin(heading)], axis=-1)).astype(F32)


# --------------------------------------------------------------------------------------------
# inverse mapping (for controllers)


def throttle_for_acceleration(accel: Array, speed: Array, limits: VehicleLimits) -> Array:
    """Action[1] in [-1, 1] that produces `accel` m/s² at `speed` (clipped to what is reachable)."""
    up = np.clip(accel / F32(limits.max_acceleration), 1e-6, 1.0)  # > 0: exactly 0 would coast
    down = np.clip(accel / F32(limits.brake_gain), -1.0, -1e-7)  # < 0: exactly 0 would coast
    return np.where(accel >= 0, up, down).astype(F32)


def steering_for_curvature(kappa: Array, limits: VehicleLimits) -> Array:
    """Action[0] in [-1, 1] whose bicycle curvature is `kappa` 1/m (inverse of κ = cos β tan δ / L)."""
    lr_k = np.clip(F32(limits.rear_to_center) * kappa, -0.99, 0.99)
    tan_d = kappa * F32(limits.wheelbase) / np.sqrt(1.0 - lr_k * lr_k)
    return np.clip(np.arctan(tan_d) / F32(limits.max_steering), -1.0, 1.0).astype(F32)
