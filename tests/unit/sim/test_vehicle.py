"""The raycast vehicle (sim/vehicle.py): MetaDrive's recorded response, physical invariants, batching."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from alignadv.sim import vehicle
from alignadv.sim.config import RaycastVehicle, SimConfig
from benchmarks.bench_vehicle import PROBE, compare, load_probe, replay_raycast

F32 = np.float32
P = RaycastVehicle()


def settled(b: int = 1, heading: float = 0.3, steps: int = 20) -> np.ndarray:
    chassis = vehicle.spawn_chassis(np.zeros((b, 2), F32), np.full(b, heading, F32), np.zeros((b, 2), F32), P)
    for _ in range(steps):
        chassis, *_ = vehicle.step(chassis, np.zeros((b, 2), F32), P)
    return chassis


def drive(chassis: np.ndarray, action: tuple[float, float], steps: int) -> tuple[np.ndarray, ...]:
    a = np.tile(np.array([action], F32), (len(chassis), 1))
    out = None
    for _ in range(steps):
        out = vehicle.step(chassis, a, P)
        chassis = out[0]
    assert out is not None
    return out


def with_speed(chassis: np.ndarray, v: float) -> np.ndarray:
    c = chassis.copy()
    q = c[:, 3:7].astype(np.float64)
    heading = np.arctan2(1 - 2 * (q[:, 1] ** 2 + q[:, 3] ** 2), 2 * (q[:, 1] * q[:, 2] - q[:, 3] * q[:, 0]))
    c[:, 7], c[:, 8] = v * np.cos(heading), v * np.sin(heading)
    return c


@pytest.mark.skipif(not PROBE.exists(), reason="MetaDrive probe data not in this checkout")
def test_reproduces_metadrive_probe_runs() -> None:
    """Every recorded MetaDrive run (step inputs, ramps, random sequences; 0-25 m/s) within 0.15 m after 3 s and
    the yaw-rate response within 2 % (measured: max 0.11 m, ratio 0.9998-1.006; the kinematic bicycle: 18 m)."""
    probe = load_probe()
    report = compare(probe, replay_raycast(probe["runs"], probe["settle_steps"]))
    assert report["position_error_m"]["step_30"]["max"] < 0.15, report["position_error_m"]
    yaw = report["yaw_rate_ratio"]
    assert yaw["cells"] >= 100 and yaw["min"] > 0.98 and yaw["max"] < 1.02, yaw
    assert report["speed_loss_3s_mps"]["mean_abs_diff"] < 0.05


def test_settles_at_rest_on_its_suspension() -> None:
    """Dropped at z = 0 (MetaDrive's spawn), the body rises to where four springs carry m g, and stays."""
    c = settled(steps=40)
    rest = P.suspension_rest - P.gravity / (4 * P.suspension_stiffness)  # compression g / (4 k) per wheel
    z_expected = rest + P.wheel_radius - P.hardpoint_height
    assert c[0, 2] == pytest.approx(z_expected, abs=2e-3)
    assert np.abs(c[0, [7, 8, 10, 11, 12]]).max() < 1e-3  # at rest: no horizontal velocity, no rotation
    # Bullet's stored vertical velocity after the suspension impulse is the + g dt that the next sub-step's
    # gravity takes away before integrating the pose
    assert c[0, 9] == pytest.approx(P.gravity * P.substep, abs=1e-3)


def test_straight_driving_does_not_turn_and_mirrored_steering_mirrors() -> None:
    c = with_speed(settled(3, heading=0.0), 10.0)
    a = np.array([[0.0, 0.3], [0.4, 0.3], [-0.4, 0.3]], F32)
    xy0 = c[:, 0:2].copy()
    for _ in range(30):
        c, xy, heading, speed, _ = vehicle.step(c, a, P)
    assert abs(heading[0]) < 1e-4 and abs(xy[0, 1] - xy0[0, 1]) < 1e-3
    assert heading[1] == pytest.approx(-heading[2], abs=1e-4) and heading[1] > 0.5  # left turn for steering > 0
    assert xy[1, 1] - xy0[1, 1] == pytest.approx(-(xy[2, 1] - xy0[2, 1]), abs=1e-3)
    assert speed[1] == pytest.approx(speed[2], abs=1e-4) and speed[1] < speed[0]  # speed lost in the turn


def test_brake_stops_without_reversing_and_engine_cuts_at_80_kmh() -> None:
    _, _, _, speed, _ = drive(with_speed(settled(), 15.0), (0.0, -1.0), 40)
    assert speed[0] < 0.05
    fast = with_speed(settled(), 25.0)  # above max_speed_kmh: no engine force, the car slows down
    _, _, _, speed, _ = drive(fast, (0.0, 1.0), 10)
    assert speed[0] < 25.0


def test_sideslip_in_a_turn_and_grip_saturates() -> None:
    """The body's velocity points inside the heading in a turn; the lateral acceleration never exceeds the
    friction limit (μ g ≈ 8.8 m/s²), unlike the kinematic bicycle's v² κ."""
    c, _, heading, speed, velocity = drive(with_speed(settled(), 15.0), (1.0, 0.0), 20)
    slip = math.atan2(velocity[0, 1], velocity[0, 0]) - float(heading[0])
    slip = (slip + math.pi) % (2 * math.pi) - math.pi
    assert abs(slip) > math.radians(3)
    yaw_rate = float(c[0, 12])
    assert abs(yaw_rate) * float(speed[0]) < P.wheel_friction * P.gravity * 1.1


def test_batched_rows_equal_one_at_a_time() -> None:
    rng = np.random.default_rng(0)
    c = with_speed(settled(6, heading=0.7), 8.0)
    c[:, 7:9] *= rng.uniform(0.2, 1.5, (6, 1)).astype(F32)
    a = rng.uniform(-1, 1, (6, 2)).astype(F32)
    batched = vehicle.step(c, a, P)
    for i in range(6):
        single = vehicle.step(c[i : i + 1], a[i : i + 1], P)
        for x, y in zip(batched, single, strict=True):
            np.testing.assert_array_equal(x[i : i + 1], y)


def test_reported_pose_is_the_body_before_its_last_substep() -> None:
    c0 = with_speed(settled(), 10.0)
    c1, xy, _, speed, _ = vehicle.step(c0, np.zeros((1, 2), F32), P)
    lead = np.hypot(*(c1[0, 0:2] - xy[0]))
    assert lead == pytest.approx(float(speed[0]) * P.substep, rel=0.02)


def test_params_follow_the_config() -> None:
    """The kernel's constants are RaycastVehicle's fields by name; a changed field changes the response."""
    params = vehicle.kernel_params(P)
    assert params._fields == tuple(f.name for f in dataclasses.fields(RaycastVehicle))
    light = dataclasses.replace(P, engine_force=400.0)
    c = settled()
    fast = vehicle.step(c, np.array([[0.0, 1.0]], F32), P)[3]
    slow = vehicle.step(c, np.array([[0.0, 1.0]], F32), light)[3]
    assert fast[0] > slow[0] > 0
    assert SimConfig().dynamics == "raycast" and SimConfig().raycast == P


def test_threaded_kernel_equals_one_thread() -> None:
    """The threaded kernel (`prange`, for large batches on a dedicated machine) gives every row's one-thread result
    bit for bit."""
    rng = np.random.default_rng(3)
    b = 263
    c = with_speed(settled(b, heading=0.2), 9.0)
    a = rng.uniform(-1, 1, (b, 2)).astype(F32)
    out_p, pose_p = np.empty_like(c), np.empty((b, 5), F32)
    out_s, pose_s = np.empty_like(c), np.empty((b, 5), F32)
    work = np.empty((b, vehicle._WORK))
    vehicle._step_parallel(c, a, vehicle.kernel_params(P), out_p, pose_p, work)
    vehicle._step_serial(c, a, vehicle.kernel_params(P), out_s, pose_s, work)
    np.testing.assert_array_equal(out_p, out_s)
    np.testing.assert_array_equal(pose_p, pose_s)
