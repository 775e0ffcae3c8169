"""The ego's vehicle dynamics: MetaDrive's Bullet raycast vehicle on flat ground, batched and compiled.

MetaDrive 0.4.3 drives its `DefaultVehicle` as a Bullet `btRaycastVehicle`: a 1100 kg rigid box
(4.515 × 1.852 × 1.19 m) on four suspended wheels, stepped 5 times per 0.1 s action at 0.02 s. This
module reimplements that step for B vehicles at once on a flat ground plane (z = 0), following
Bullet's code path (`btDiscreteDynamicsWorld::internalSingleStepSimulation` then
`btRaycastVehicle::updateVehicle`):

1. gravity is added to the linear velocity; the pose is integrated (position += v dt; orientation by
   Bullet's exponential map of ω dt);
2. each wheel casts a ray from its hard point down the chassis' −z axis (length rest + radius) to the
   ground; the suspension force is stiffness · compression · mass − damping · (relative speed) ·
   mass, clamped at 6000 N when applied, and applied as an impulse at the contact point;
3. friction (`updateFriction`): the side impulse of each wheel cancels 20 % of the velocity along its
   (steered) axle at the contact point through the chassis' effective mass there (Bullet's
   `resolveSingleBilateral`, contact damping 0.2); the forward impulse is the engine force · dt, or,
   without throttle, the rolling/brake impulse that stops the contact point, clipped at the brake
   force; when (0.5 · forward)² + side² exceeds (friction · suspension force · dt)², both impulses
   of that wheel are scaled back to the friction circle (skidding);
4. the impulses are applied (the side impulse's lever arm along the chassis' up axis scaled by the
   roll influence 0.5).

MetaDrive reports the vehicle's pose through Bullet's motion state, which lags the body by one
physics step (`m_latencyMotionStateInterpolation`); the pose this module returns is that reported
pose (the body's pose before its last sub-step), while the speed and velocity are the body's own,
as `BaseVehicle.speed` / `.velocity` read them. The wheels' spin is cosmetic in Bullet and is not
modelled. Not reproduced: the chassis box touching the ground in the first ~0.1 s after MetaDrive's
spawn (it drops the ego at z = 0, and the solver's contact pushes it up a little faster than the
suspension alone), Bullet's gyroscopic term (zero for rotation about a principal axis) and
float32 rounding inside Bullet; `benchmarks/bench_vehicle.py` measures what remains against MetaDrive's
recorded responses.

State per vehicle, float32[13] (`CHASSIS_*` slices): body centre of mass x, y, z (m, world frame,
z up), orientation quaternion (w, x, y, z; body frame x right, y forward, z up), linear velocity
(m/s, world), angular velocity (rad/s, world). Arithmetic is float64 inside the kernel. The module
is pure: `step` writes only its outputs and never looks at scenarios or agents.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import astuple, fields

import numpy as np
from numba import njit, prange
from numpy.typing import NDArray

from alignadv.sim.config import RaycastVehicle

F32 = np.float32
CHASSIS_SIZE = 13
POS, QUAT, VEL, ANG = slice(0, 3), slice(3, 7), slice(7, 10), slice(10, 13)

KernelParams = namedtuple("KernelParams", [f.name for f in fields(RaycastVehicle)])  # type: ignore[misc]
"""The kernel's constants: RaycastVehicle's fields, by name, as floats (numba reads namedtuples natively)."""
_WORK = 40  # float64 scratch values per row: ten per-wheel arrays of 4
PARALLEL_MIN_ROWS = 1 << 30
"""Batches at least this large would step on all cores (`_step_parallel`, numba `prange`): 1.7x faster on an idle
2-core machine, but 2–4x slower when another process holds a core (measured here with a test run or a second
training beside it), so it is off by default; set it (e.g. 256) on a dedicated machine."""
FASTMATH = True
"""The kernel compiles with fastmath (contractions, reciprocals): ~35 % faster, float32 results unchanged on the
probe runs and the tests (`benchmarks/bench_vehicle.py`); deterministic for a given machine and numba build."""


_PARAMS: dict[int, tuple[RaycastVehicle, tuple[float, ...]]] = {}


def kernel_params(p: RaycastVehicle) -> tuple[float, ...]:
    """`p` as the kernel's KernelParams, cached per config object (configs are frozen)."""
    hit = _PARAMS.get(id(p))
    if hit is None or hit[0] is not p:
        hit = (p, KernelParams(*(float(x) for x in astuple(p))))
        if len(_PARAMS) > 64:
            _PARAMS.clear()
        _PARAMS[id(p)] = hit
    return hit[1]


def spawn_chassis(xy: NDArray, heading: NDArray, velocity: NDArray, p: RaycastVehicle) -> NDArray[np.float32]:
    """float32[B, 13]: MetaDrive's spawn (`BaseVehicle.reset`): at rest on z = spawn_height, heading [B] rad,
    horizontal velocity [B, 2] m/s world (ScenarioEnv sets the SDC's logged velocity), no rotation."""
    b = len(heading)
    out = np.zeros((b, CHASSIS_SIZE), F32)
    out[:, 0:2] = xy
    out[:, 2] = p.spawn_height
    half = 0.5 * (np.asarray(heading, np.float64) - 0.5 * math.pi)  # body +y is the heading direction
    out[:, 3] = np.cos(half)
    out[:, 6] = np.sin(half)
    out[:, 7:9] = velocity
    return out


def step(
    chassis: NDArray[np.float32], action: NDArray[np.float32], p: RaycastVehicle
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32], NDArray[np.float32], NDArray[np.float32]]:
    """One 0.1 s action of B vehicles: (chassis [B, 13], xy [B, 2], heading [B], speed [B], velocity [B, 2]).

    `action` float32[B, 2] = [steering, throttle_brake], already clipped to [-1, 1]. The pose is the reported
    one (module docstring); speed = |horizontal velocity| (m/s), velocity in the world frame.
    """
    b = chassis.shape[0]
    out = np.empty((b, CHASSIS_SIZE), F32)
    pose = np.empty((b, 5), F32)
    work = np.empty((b, _WORK))
    chassis, action = np.ascontiguousarray(chassis, F32), np.ascontiguousarray(action, F32)
    kernel = _step_parallel if b >= PARALLEL_MIN_ROWS else _step_serial
    kernel(chassis, action, kernel_params(p), out, pose, work)
    speed = np.hypot(pose[:, 3], pose[:, 4]).astype(F32)
    return out, pose[:, 0:2].copy(), pose[:, 2].copy(), speed, pose[:, 3:5].copy()


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def _impulse(vx, vy, vz, wx, wy, wz, inv_mass, jx, jy, jz, rx, ry, rz, i00, i01, i02, i11, i12, i22):
    """Bullet's `applyImpulse` (J at lever arm r): v + J / m, ω + I_world⁻¹ (r × J)."""
    tx, ty, tz = ry * jz - rz * jy, rz * jx - rx * jz, rx * jy - ry * jx
    return (
        vx + jx * inv_mass,
        vy + jy * inv_mass,
        vz + jz * inv_mass,
        wx + i00 * tx + i01 * ty + i02 * tz,
        wy + i01 * tx + i11 * ty + i12 * tz,
        wz + i02 * tx + i12 * ty + i22 * tz,
    )


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def _denominator(inv_mass, rx, ry, rz, nx, ny, i00, i01, i02, i11, i12, i22):
    """1/m + (r × n)ᵀ I_world⁻¹ (r × n) for a horizontal unit n: the inverse effective mass along n at r."""
    cx, cy, cz = -rz * ny, rz * nx, rx * ny - ry * nx
    tx, ty, tz = i00 * cx + i01 * cy + i02 * cz, i01 * cx + i11 * cy + i12 * cz, i02 * cx + i12 * cy + i22 * cz
    return inv_mass + cx * tx + cy * ty + cz * tz


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)  # every divisor is guarded or positive; see FASTMATH
def _row(chassis, b, steer_action, throttle, p, out, pose, work):
    """One vehicle through `p.substeps` physics steps (module docstring, steps 1–4); `work` [48] is scratch."""
    px, py, pz = float(chassis[b, 0]), float(chassis[b, 1]), float(chassis[b, 2])
    qw, qx, qy, qz = float(chassis[b, 3]), float(chassis[b, 4]), float(chassis[b, 5]), float(chassis[b, 6])
    vx, vy, vz = float(chassis[b, 7]), float(chassis[b, 8]), float(chassis[b, 9])
    wx, wy, wz = float(chassis[b, 10]), float(chassis[b, 11]), float(chassis[b, 12])
    m = p.mass
    inv_mass = 1.0 / m
    jxx = 12.0 / (m * (p.length * p.length + p.height * p.height))  # inverse principal moments, 1/(kg m²)
    jyy = 12.0 / (m * (p.width * p.width + p.height * p.height))
    jzz = 12.0 / (m * (p.width * p.width + p.length * p.length))
    dt = p.substep
    # MetaDrive's `_set_action` / `_apply_throttle_brake`, once per action, the engine cut on the speed then
    speed_kmh = 3.6 * math.sqrt(vx * vx + vy * vy)
    steer = math.radians(steer_action * p.max_steering_deg)
    cos_st, sin_st = math.cos(steer), math.sin(steer)
    if throttle >= 0.0:
        brake = p.rolling_brake
        engine = 0.0 if speed_kmh > p.max_speed_kmh else p.engine_force * throttle
    else:
        brake = -throttle * p.brake_force
        engine = 0.0
    contact, cpx, cpy, force = work[0:4], work[4:8], work[8:12], work[12:16]
    side, fwd, axx, axy, hx, hy = work[16:20], work[20:24], work[24:28], work[28:32], work[32:36], work[36:40]
    hx[0], hx[1], hx[2], hx[3] = p.half_track, -p.half_track, p.half_track, -p.half_track
    hy[0], hy[1], hy[2], hy[3] = p.front_axle, p.front_axle, -p.rear_axle, -p.rear_axle
    hz = p.hardpoint_height
    raylen = p.suspension_rest + p.wheel_radius
    lo, hi = p.suspension_rest - p.suspension_travel, p.suspension_rest + p.suspension_travel
    ox, oy, ow, ozq, oxq, oyq = px, py, qw, qz, qx, qy
    for _ in range(int(p.substeps)):
        ox, oy, ow, oxq, oyq, ozq = px, py, qw, qx, qy, qz
        # 1. gravity, then Bullet's integrateTransform: p += v dt, q = exp(ω dt / 2) q
        vz -= p.gravity * dt
        px, py, pz = px + vx * dt, py + vy * dt, pz + vz * dt
        angle = math.sqrt(wx * wx + wy * wy + wz * wz)
        if angle * dt > 0.25 * math.pi:  # ANGULAR_MOTION_THRESHOLD
            angle = 0.25 * math.pi / dt
        if angle < 0.001:
            sc = 0.5 * dt - dt * dt * dt * 0.020833333333 * angle * angle
        else:
            sc = math.sin(0.5 * angle * dt) / angle
        dw, dx, dy, dz_ = math.cos(0.5 * angle * dt), wx * sc, wy * sc, wz * sc
        nw = dw * qw - dx * qx - dy * qy - dz_ * qz
        nx = dw * qx + dx * qw + dy * qz - dz_ * qy
        ny = dw * qy - dx * qz + dy * qw + dz_ * qx
        nz = dw * qz + dx * qy - dy * qx + dz_ * qw
        norm = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        qw, qx, qy, qz = nw / norm, nx / norm, ny / norm, nz / norm
        # rotation matrix (columns: body x, y, z in the world) and the world inverse inertia R J Rᵀ
        r00, r01, r02 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qz * qw), 2.0 * (qx * qz + qy * qw)
        r10, r11, r12 = 2.0 * (qx * qy + qz * qw), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qx * qw)
        r20, r21, r22 = 2.0 * (qx * qz - qy * qw), 2.0 * (qy * qz + qx * qw), 1.0 - 2.0 * (qx * qx + qy * qy)
        i00 = r00 * r00 * jxx + r01 * r01 * jyy + r02 * r02 * jzz
        i01 = r00 * r10 * jxx + r01 * r11 * jyy + r02 * r12 * jzz
        i02 = r00 * r20 * jxx + r01 * r21 * jyy + r02 * r22 * jzz
        i11 = r10 * r10 * jxx + r11 * r11 * jyy + r12 * r12 * jzz
        i12 = r10 * r20 * jxx + r11 * r21 * jyy + r12 * r22 * jzz
        i22 = r20 * r20 * jxx + r21 * r21 * jyy + r22 * r22 * jzz
        dirz = -r22  # the wheel direction (body −z) in the world, its z component
        inv_dirz = 1.0 / dirz if dirz != 0.0 else 0.0
        # 2. ray casts to the ground z = 0 and the suspension forces (rayCast, updateSuspension)
        for i in range(4):
            contact[i] = 0.0
            force[i] = 0.0
            if dirz >= 0.0:
                continue
            hpz = pz + r20 * hx[i] + r21 * hy[i] + r22 * hz
            s = -hpz * inv_dirz
            if s < 0.0 or s > raylen:
                continue
            contact[i] = 1.0
            cpx[i] = px + r00 * hx[i] + r01 * hy[i] + r02 * hz - r02 * s
            cpy[i] = py + r10 * hx[i] + r11 * hy[i] + r12 * hz - r12 * s
            length = min(max(s - p.wheel_radius, lo), hi)
            rx, ry = cpx[i] - px, cpy[i] - py
            vcz = vz + wx * ry - wy * rx  # (v + ω × r)·z
            if dirz >= -0.1:
                inv, rel = 10.0, 0.0
            else:
                inv = -inv_dirz
                rel = vcz * inv
            f = p.suspension_stiffness * (p.suspension_rest - length) * inv
            f -= (p.damping_compression if rel < 0.0 else p.damping_relaxation) * rel
            force[i] = max(f * m, 0.0)
        for i in range(4):
            if contact[i] != 0.0:
                jz = min(force[i], p.max_suspension_force) * dt
                vx, vy, vz, wx, wy, wz = _impulse(
                    vx, vy, vz, wx, wy, wz, inv_mass, 0.0, 0.0, jz, cpx[i] - px, cpy[i] - py, -pz,
                    i00, i01, i02, i11, i12, i22,
                )  # fmt: skip
        # 3. friction (updateFriction): side impulses from one velocity state, forward impulses, the circle
        # the axles: body x rotated by the steering about body z (Rodrigues; front pair), flattened on the ground
        dot = r02 * r00 + r12 * r10 + r22 * r20
        ax = r00 * cos_st + (r12 * r20 - r22 * r10) * sin_st + r02 * dot * (1.0 - cos_st)
        ay = r10 * cos_st + (r22 * r00 - r02 * r20) * sin_st + r12 * dot * (1.0 - cos_st)
        norm = 1.0 / math.sqrt(ax * ax + ay * ay)
        front_x, front_y = ax * norm, ay * norm
        norm = 1.0 / math.sqrt(r00 * r00 + r10 * r10)
        rear_x, rear_y = r00 * norm, r10 * norm
        n_ground = 0
        for i in range(4):
            side[i] = 0.0
            if contact[i] == 0.0:
                continue
            n_ground += 1
            axx[i], axy[i] = (front_x, front_y) if i < 2 else (rear_x, rear_y)
            rx, ry, rz = cpx[i] - px, cpy[i] - py, -pz
            cvx = vx + wy * rz - wz * ry
            cvy = vy + wz * rx - wx * rz
            den = _denominator(inv_mass, rx, ry, rz, axx[i], axy[i], i00, i01, i02, i11, i12, i22)
            side[i] = -p.side_damping * (axx[i] * cvx + axy[i] * cvy) / den
        for i in range(4):
            fwd[i] = 0.0
            if contact[i] == 0.0:
                continue
            fx, fy = -axy[i], axx[i]  # ground normal × axle
            if engine != 0.0:
                roll = engine * dt
            else:
                rx, ry, rz = cpx[i] - px, cpy[i] - py, -pz
                cvx = vx + wy * rz - wz * ry
                cvy = vy + wz * rx - wx * rz
                den = _denominator(inv_mass, rx, ry, rz, fx, fy, i00, i01, i02, i11, i12, i22)
                roll = min(max(-(fx * cvx + fy * cvy) / den / n_ground, -brake), brake)
            fwd[i] = roll
            maximp = force[i] * dt * p.wheel_friction
            x, y = roll * p.forward_friction_factor, side[i]
            if x * x + y * y > maximp * maximp:
                skid = maximp / math.sqrt(x * x + y * y)
                if side[i] != 0.0:  # Bullet scales only wheels with a side impulse
                    fwd[i] *= skid
                    side[i] *= skid
        # 4. apply them; the side impulse's lever arm along the chassis up axis scaled by the roll influence
        for i in range(4):
            if contact[i] == 0.0:
                continue
            rx, ry, rz = cpx[i] - px, cpy[i] - py, -pz
            if fwd[i] != 0.0:
                vx, vy, vz, wx, wy, wz = _impulse(
                    vx, vy, vz, wx, wy, wz, inv_mass, -axy[i] * fwd[i], axx[i] * fwd[i], 0.0, rx, ry, rz,
                    i00, i01, i02, i11, i12, i22,
                )  # fmt: skip
            if side[i] != 0.0:
                d = (r02 * rx + r12 * ry + r22 * rz) * (1.0 - p.roll_influence)
                vx, vy, vz, wx, wy, wz = _impulse(
                    vx, vy, vz, wx, wy, wz, inv_mass, axx[i] * side[i], axy[i] * side[i], 0.0,
                    rx - r02 * d, ry - r12 * d, rz - r22 * d, i00, i01, i02, i11, i12, i22,
                )  # fmt: skip
    out[b, 0], out[b, 1], out[b, 2] = px, py, pz
    out[b, 3], out[b, 4], out[b, 5], out[b, 6] = qw, qx, qy, qz
    out[b, 7], out[b, 8], out[b, 9] = vx, vy, vz
    out[b, 10], out[b, 11], out[b, 12] = wx, wy, wz
    # the reported pose: the body before its last sub-step; heading of the body +y axis on the ground
    pose[b, 0] = ox
    pose[b, 1] = oy
    pose[b, 2] = math.atan2(1.0 - 2.0 * (oxq * oxq + ozq * ozq), 2.0 * (oxq * oyq - ozq * ow))
    pose[b, 3] = vx
    pose[b, 4] = vy


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _step_serial(chassis, action, p, out, pose, work):
    for b in range(chassis.shape[0]):
        _row(chassis, b, action[b, 0], action[b, 1], p, out, pose, work[b])


@njit(cache=True, error_model="numpy", fastmath=FASTMATH, parallel=True)
def _step_parallel(chassis, action, p, out, pose, work):
    for b in prange(chassis.shape[0]):
        _row(chassis, b, action[b, 0], action[b, 1], p, out, pose, work[b])
