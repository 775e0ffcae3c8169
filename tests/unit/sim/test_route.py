"""Route completion as MetaDrive ScenarioEnv computes it: PointLane decimation, localisation, headings."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alignadv.sim.geometry import project_on_segments
from alignadv.sim.route import Route, checkpoints, heading_at, localize, metadrive_reference_line, point_at

F32 = np.float32


def metadrive_segments(points: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """A literal port of MetaDrive 0.4.3 `InterpolatingLine._get_properties` (the oracle)."""
    ret = []
    p_start_idx = 0
    while p_start_idx < len(points) - 1:
        for p_end_idx in range(p_start_idx + 1, len(points)):
            _p = points[p_start_idx] - points[p_end_idx]
            if math.sqrt(_p[0] ** 2 + _p[1] ** 2) > 1:
                break
        p_start, p_end = points[p_start_idx], points[p_end_idx]
        _p = p_start - p_end
        if math.sqrt(_p[0] ** 2 + _p[1] ** 2) < 1e-6:
            p_start_idx = p_end_idx
            continue
        ret.append((p_start, p_end))
        p_start_idx = p_end_idx
    if not ret:
        ret.append((points[0], np.asarray([points[0][0] + 0.1, points[0][1]])))
    return ret


def route_of(*lines: np.ndarray) -> Route:
    verts = [metadrive_reference_line(np.asarray(line, dtype=np.float64)) for line in lines]
    return Route.stack(verts, [checkpoints(v) for v in verts])


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 60), st.floats(0.0, 3.0))
def test_decimation_matches_metadrive(seed: int, n: int, step: float) -> None:
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.normal(0, step, (n, 2)) * (rng.random((n, 1)) > 0.3), axis=0)
    verts = metadrive_reference_line(pts)
    segs = metadrive_segments(pts)
    assert len(verts) == len(segs) + 1
    assert np.allclose(verts[:-1], [a for a, _ in segs]) and np.allclose(verts[1:], [b for _, b in segs])


def test_static_path_is_a_tenth_of_a_metre_along_x() -> None:
    r = route_of(np.zeros((30, 2)))
    assert r.length[0] == pytest.approx(0.1) and np.allclose(r.seg_dir[0, 0], [1.0, 0.0])
    loc = localize(r, np.array([[-1.0, 0.5]], F32))
    assert loc.rc_raw[0] == pytest.approx(-10.0) and np.isfinite(loc.rc_raw).all()


def test_localisation_extends_the_end_segments_and_lateral_is_right_positive() -> None:
    r = route_of(np.stack([np.arange(0, 51, 1.5), np.zeros(34)], axis=1))
    loc = localize(r, np.array([[-5.0, 1.0], [25.0, -2.0], [60.0, 3.0]], F32), np.zeros(3, np.intp))
    assert np.allclose(loc.long, [-5.0, 25.0, 60.0], atol=1e-4)
    assert np.allclose(loc.lat, [-1.0, 2.0, -3.0], atol=1e-5)  # MetaDrive: right of travel is +
    assert np.allclose(loc.rc_raw, loc.long / r.length[0]) and loc.rc[2] == 1.0 and loc.rc[0] == 0.0


def test_heading_at_uses_the_first_segment_ending_after_long() -> None:
    r = route_of(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    h = heading_at(r, np.array([-3.0, 9.99, 10.01, 50.0], F32), np.zeros(4, np.intp))
    assert np.allclose(h, [0.0, 0.0, np.pi / 2, np.pi / 2])


def test_point_at_and_checkpoints_follow_get_point() -> None:
    verts = metadrive_reference_line(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 7.0]]))
    assert np.allclose(point_at(verts, np.array([5.0, 10.05, 12.0, 20.0])), [[5, 0], [10.05, 0], [10, 2], [10, 10]])
    marks = checkpoints(verts)
    assert len(marks) == int(17.0 / 2.0) + 1 and np.allclose(marks[-1], [10.0, 7.0])


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000))
def test_compiled_localisation_equals_numpy_oracle_exactly(seed: int) -> None:
    """route_kernel.localize_rows reproduces geometry.project_on_segments bit for bit, far points included."""
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(0, 0.15, 120))
    line = np.cumsum(np.stack([np.cos(heading), np.sin(heading)], 1) * rng.uniform(0.3, 2.5, (120, 1)), axis=0)
    r = route_of(line, line[::-1] + 3.0)
    rows = rng.integers(0, 2, 400)
    pts = (line[rng.integers(0, 120, 400)] + rng.normal(0, 4.0, (400, 2))).astype(F32)
    pts[:20] += rng.normal(0, 300.0, (20, 2)).astype(F32)  # far from the line
    loc = localize(r, pts, rows)
    s, left, _ = project_on_segments(
        pts, r.seg_start[rows], r.seg_dir[rows], r.seg_len[rows], r.seg_cum[rows], r.seg_mask[rows]
    )
    np.testing.assert_array_equal(loc.long, s)
    np.testing.assert_array_equal(loc.lat, (-left).astype(F32))
    np.testing.assert_array_equal(loc.ref_heading, heading_at(r, s, rows))
    np.testing.assert_array_equal(loc.rc, np.clip(s / r.length[rows], 0.0, 1.0).astype(F32))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 1.5))
def test_rc_is_monotone_for_a_car_driving_the_route_forward(seed: int, offset: float) -> None:
    """Driving along a smooth route (on it, or at a constant offset) never decreases route completion.

    On the outside of a bend MetaDrive's nearest-segment projection steps back by at most
    2 · offset · tan(Δθ / 2) at a vertex (Δθ: heading change there), a few millimetres here.
    """
    rng = np.random.default_rng(seed)
    curvature = np.cumsum(rng.normal(0, 0.0005, 400)).clip(-0.01, 0.01)  # radius >= 100 m, no loops
    heading = np.cumsum(curvature * 0.5)
    line = np.cumsum(np.stack([np.cos(heading), np.sin(heading)], 1) * 0.5, axis=0)
    r = route_of(line)
    left = np.stack([-np.sin(heading), np.cos(heading)], 1)
    car = (line + offset * left * rng.choice([-1, 1])).astype(F32)
    loc = localize(r, car, np.zeros(len(car), np.intp))
    turn = np.abs(np.diff(r.seg_heading[0, : r.count[0] - 1])).max(initial=0.0)
    assert np.diff(loc.long).min() >= -(2 * offset * np.tan(turn / 2) + 1e-4)
    assert np.diff(loc.rc_raw).min() * r.length[0] >= -(2 * offset * np.tan(turn / 2) + 1e-4)
    assert loc.rc_raw[-1] > 0.98


def test_take_keeps_rows_and_renumbers() -> None:
    r = route_of(np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([[0.0, 0.0], [0.0, 8.0]]))
    t = r.take(np.array([1, 1, 0]))
    assert np.allclose(t.length, [8.0, 8.0, 5.0])
    loc = localize(t, np.array([[0.0, 4.0], [1.0, 2.0], [2.5, 0.0]], F32))
    assert np.allclose(loc.rc_raw, [0.5, 0.25, 0.5]) and np.allclose(loc.ref_heading, [np.pi / 2, np.pi / 2, 0.0])
