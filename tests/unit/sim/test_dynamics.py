"""Ego dynamics: the action mapping of config.py's table, the bicycle step and its inverse."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alignadv.sim.config import VehicleLimits
from alignadv.sim.dynamics import (
    apply_action,
    clip_action,
    longitudinal_acceleration,
    steering_for_curvature,
    throttle_for_acceleration,
)

F32 = np.float32
LIM = VehicleLimits()


def run(action: tuple[float, float], steps: int, speed: float = 0.0, limits: VehicleLimits = LIM) -> tuple:
    xy, heading, v = np.zeros((1, 2), F32), np.zeros(1, F32), np.array([speed], F32)
    path = [xy[0].copy()]
    for _ in range(steps):
        xy, heading, v, _ = apply_action(xy, heading, v, np.array([action], F32), 0.1, limits)
        path.append(xy[0].copy())
    return np.array(path), heading[0], v[0]


def test_action_mapping_matches_the_measured_table() -> None:
    throttle = np.array([1.0, 0.5, 0.0, -0.1, -0.3, -1.0], F32)
    a = longitudinal_acceleration(throttle, np.full(6, 10.0, F32), LIM)
    assert np.allclose(a, [2.909, 1.4545, -0.3636, -2.364, -7.091, -11.2], atol=2e-3)
    assert longitudinal_acceleration(np.array([1.0], F32), np.array([23.0], F32), LIM)[0] < 0  # engine cut at 80 km/h


def test_speed_is_capped_and_never_negative() -> None:
    _, _, v = run((0.0, 1.0), 150)
    assert 80 / 3.6 - 0.05 < v <= 80 / 3.6 + 1e-5  # at the cap the engine cuts and it coasts a step (as MetaDrive)
    path, _, v = run((0.0, -1.0), 20, speed=5.0)
    assert v == 0.0
    assert path[-1, 0] == pytest.approx(5.0**2 / (2 * 11.2), abs=1e-3)  # stops exactly at v²/2a
    assert np.all(np.diff(path[:, 0]) >= 0)  # no reverse


def test_straight_line_and_circle() -> None:
    path, heading, v = run((0.0, 0.5), 30)
    assert np.allclose(path[:, 1], 0.0) and heading == 0.0
    assert path[-1, 0] == pytest.approx(0.5 * 1.4545 * 3.0**2, rel=1e-3)
    # steady turn at 3 m/s, steering 0.5: the centre follows a circle of radius 1 / κ
    lim = VehicleLimits(max_lateral_acceleration=None)
    delta = np.radians(20.0)
    tan_b = 1.4166 / lim.wheelbase * np.tan(delta)
    kappa = np.cos(np.arctan(tan_b)) * np.tan(delta) / lim.wheelbase
    xy, h, v = np.zeros((1, 2), F32), np.zeros(1, F32), np.array([3.0], F32)
    pts = []
    for _ in range(100):
        xy, h, v, _ = apply_action(xy, h, v, np.array([[0.5, 0.0]], F32), 0.1, lim)
        v = np.array([3.0], F32)  # hold the speed
        pts.append(xy[0])
    pts = np.array(pts, dtype=np.float64)
    centre = np.linalg.lstsq(np.c_[2 * pts, np.ones(len(pts))], (pts**2).sum(1), rcond=None)[0]
    radius = np.sqrt(centre[2] + centre[0] ** 2 + centre[1] ** 2)
    assert radius == pytest.approx(1.0 / kappa, rel=2e-3)


def test_lateral_acceleration_is_capped() -> None:
    xy, h, v = np.zeros((1, 2), F32), np.zeros(1, F32), np.array([15.0], F32)
    _, h1, _, _ = apply_action(xy, h, v, np.array([[1.0, 0.0]], F32), 0.1, LIM)
    yaw_rate = float(h1[0]) / 0.1
    assert yaw_rate * 15.0 <= 8.5 * 1.01  # v·ψ' = a_lat
    _, h2, _, _ = apply_action(xy, h, v, np.array([[1.0, 0.0]], F32), 0.1, VehicleLimits(max_lateral_acceleration=None))
    assert h2[0] > h1[0]


def test_actions_are_clipped_and_nan_safe() -> None:
    a = clip_action(np.array([[2.0, -3.0], [np.nan, np.inf]]))
    assert np.array_equal(a, np.array([[1.0, -1.0], [0.0, 1.0]], F32))


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.3, 0.3), st.floats(-11.0, 2.9), st.floats(0.5, 20.0))
def test_inverse_mapping_round_trips(kappa: float, accel: float, speed: float) -> None:
    steer = steering_for_curvature(np.array([kappa], F32), LIM)
    throttle = throttle_for_acceleration(np.array([accel], F32), np.array([speed], F32), LIM)
    a = longitudinal_acceleration(throttle, np.array([speed], F32), LIM)[0]
    assert a == pytest.approx(accel, abs=1e-3) or (accel < 0 and abs(accel) > 11.2 - 1e-3)
    delta = steer[0] * LIM.max_steering
    tan_b = LIM.rear_to_center / LIM.wheelbase * np.tan(delta)
    k = np.tan(delta) / (LIM.wheelbase * np.sqrt(1 + tan_b**2))
    if abs(steer[0]) < 1.0:
        assert k == pytest.approx(kappa, abs=1e-4)
