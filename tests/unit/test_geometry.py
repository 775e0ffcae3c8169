"""The leaf maths (`alignadv.geometry`): invariants of the angle wrap, the box test and the bicycle relations.

The batched simulator queries built on it are tested in tests/unit/sim/test_geometry.py.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from alignadv import geometry

F32 = np.float32


@settings(max_examples=100, deadline=None)
@given(a=st.floats(-1e3, 1e3, allow_nan=False))
def test_wrap_angle_lands_in_range_and_keeps_the_direction(a: float) -> None:
    w = float(geometry.wrap_angle(a))
    assert -np.pi <= w < np.pi
    assert abs(np.sin(w) - np.sin(a)) < 1e-9 and abs(np.cos(w) - np.cos(a)) < 1e-9


def test_wrap_angle_keeps_float32() -> None:
    assert geometry.wrap_angle(np.array([4.0, -4.0], F32)).dtype == F32


@settings(max_examples=100, deadline=None)
@given(x=st.floats(-5, 5), y=st.floats(-5, 5), h=st.floats(-4, 4), length=st.floats(0.5, 6), width=st.floats(0.5, 3))
def test_a_box_overlaps_itself_and_not_its_neighbour_one_length_ahead(
    x: float, y: float, h: float, length: float, width: float
) -> None:
    c, size = np.array([x, y]), np.array([length, width])
    assert geometry.boxes_overlap(c, np.array(h), size, c, np.array(h), size)
    ahead = c + (length + 1e-3) * np.array([np.cos(h), np.sin(h)])
    assert not geometry.boxes_overlap(c, np.array(h), size, ahead, np.array(h), size)


def test_pairwise_overlaps_is_symmetric_with_empty_diagonal() -> None:
    xy = np.array([[0.0, 0.0], [3.0, 0.0], [20.0, 0.0], [20.5, 0.5]])
    out = geometry.pairwise_overlaps(xy, np.zeros(4), np.tile([4.0, 2.0], (4, 1)))
    assert out.tolist() == [
        [False, True, False, False],
        [True, False, False, False],
        [False, False, False, True],
        [False, False, True, False],
    ]


def test_box_corners_order_front_left_first() -> None:
    corners = geometry.box_corners(np.zeros(2), np.array(0.0), np.array(4.0), np.array(2.0))
    assert corners.tolist() == [[2.0, 1.0], [-2.0, 1.0], [-2.0, -1.0], [2.0, -1.0]]


def test_steering_for_curvature_inverts_bicycle_curvature() -> None:
    wheelbase, rear, max_steer = 2.469, 1.4166, np.radians(40.0)
    steering = np.linspace(-0.95, 0.95, 39)
    kappa, _ = geometry.bicycle_curvature(steering * max_steer, wheelbase, rear)
    np.testing.assert_allclose(geometry.steering_for_curvature(kappa, wheelbase, rear, max_steer), steering, atol=1e-9)


def test_throttle_for_acceleration_signs_and_limits() -> None:
    got = geometry.throttle_for_acceleration(np.array([2.0, 0.0, -4.0, 100.0, -100.0]), 4.0, 8.0)
    np.testing.assert_allclose(got, [0.5, 1e-6, -0.5, 1.0, -1.0])
