"""Copies of the leaf maths (`alignadv.geometry`) that must stay where they are equal the leaf.

The numba expert kernel keeps compiled float64 scalar copies (`rule_kernel._wrap`, `rule_kernel._sat`); the
simulator's dynamics keep `VehicleLimits`-taking wrappers of the bicycle relations. Each is compared
with the leaf function on random and edge-case inputs, so a change to one side fails here.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from alignadv import geometry
from alignadv.expert import rule_kernel
from alignadv.sim import dynamics
from alignadv.sim.config import VehicleLimits

F32 = np.float32
angles = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(a=angles)
def test_kernel_wrap_equals_leaf(a: float) -> None:
    assert rule_kernel._wrap(a) == float(geometry.wrap_angle(a))


def test_kernel_wrap_edge_cases_equal_leaf() -> None:
    for a in (-math.pi, math.pi, 0.0, 2 * math.pi, -2 * math.pi, 3 * math.pi, 1e-12, -1e-12):
        assert rule_kernel._wrap(a) == float(geometry.wrap_angle(a)), a


def test_kernel_sat_equals_leaf_on_random_boxes() -> None:
    rng = np.random.default_rng(0)
    n = 4000
    dx, dy = rng.uniform(-4, 4, (2, n))
    h1, h2 = rng.uniform(-np.pi, np.pi, (2, n))
    hl1, hl2 = rng.uniform(0.2, 3.0, (2, n))
    hw1, hw2 = rng.uniform(0.2, 1.5, (2, n))
    c1, s1, c2, s2 = np.cos(h1), np.sin(h1), np.cos(h2), np.sin(h2)
    want = geometry.sat_overlap(dx, dy, c1, s1, hl1, hw1, c2, s2, hl2, hw2)
    got = np.array(
        [rule_kernel._sat(dx[i], dy[i], c1[i], s1[i], hl1[i], hw1[i], c2[i], s2[i], hl2[i], hw2[i]) for i in range(n)]
    )
    assert 0.2 < want.mean() < 0.8, "the sample should hold both overlapping and separate pairs"
    np.testing.assert_array_equal(got, want)


def test_kernel_sat_touching_boxes_do_not_overlap_like_leaf() -> None:
    # two 4 x 2 axis-aligned boxes, centres exactly 4 m apart: touching, not overlapping (strict)
    args = (4.0, 0.0, 1.0, 0.0, 2.0, 1.0, 1.0, 0.0, 2.0, 1.0)
    assert rule_kernel._sat(*args) is False
    assert not geometry.sat_overlap(*(np.float64(x) for x in args))


def test_dynamics_inverse_mappings_equal_leaf() -> None:
    lim = VehicleLimits()
    rng = np.random.default_rng(1)
    kappa = rng.uniform(-0.4, 0.4, 500).astype(F32)
    accel = rng.uniform(-15.0, 5.0, 500).astype(F32)
    accel[:3] = [0.0, -0.0, 1e-9]
    speed = rng.uniform(0.0, 25.0, 500).astype(F32)
    np.testing.assert_array_equal(
        dynamics.steering_for_curvature(kappa, lim),
        geometry.steering_for_curvature(kappa, lim.wheelbase, lim.rear_to_center, lim.max_steering).astype(F32),
    )
    np.testing.assert_array_equal(
        dynamics.throttle_for_acceleration(accel, speed, lim),
        geometry.throttle_for_acceleration(accel, lim.max_acceleration, lim.brake_gain).astype(F32),
    )


def test_dynamics_bicycle_step_uses_leaf_curvature() -> None:
    """A coasting-free step at constant speed turns the heading by κ · v · dt with the leaf's κ."""
    lim = VehicleLimits(max_lateral_acceleration=None)
    delta = np.linspace(-0.6, 0.6, 25).astype(F32)
    speed = np.full(25, 5.0, F32)
    xy, heading = np.zeros((25, 2), F32), np.zeros(25, F32)
    _, new_heading, _ = dynamics.bicycle_step(xy, heading, speed, np.zeros(25, F32), delta, 0.1, lim)
    kappa, _ = geometry.bicycle_curvature(delta, lim.wheelbase, lim.rear_to_center)
    np.testing.assert_allclose(new_heading, kappa * 5.0 * 0.1, rtol=1e-5, atol=1e-7)
