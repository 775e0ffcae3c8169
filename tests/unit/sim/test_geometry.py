"""Geometry invariants (STYLE habit 7): SAT vs shapely, far boxes never collide, TTC, polylines, grid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon

from alignadv.sim.geometry import (
    box_corners,
    box_segment_distance,
    boxes_overlap,
    distance_to_segments,
    ego_overlaps,
    ego_ttc,
    pairwise_overlaps,
    project_on_polyline,
    swept_sat_ttc,
)
from alignadv.sim.spatial import SegmentGrid, cell_members

F32 = np.float32
coord = st.floats(-20, 20, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
extent = st.floats(0.2, 6.0, allow_nan=False)
box = st.tuples(coord, coord, angle, extent, extent)


def polygon(b: tuple[float, float, float, float, float]) -> Polygon:
    x, y, h, length, width = b
    return Polygon(box_corners(np.array([x, y], F32), F32(h), F32(length), F32(width)))


def overlap(b1: tuple, b2: tuple) -> bool:
    return bool(
        boxes_overlap(
            np.array(b1[:2], F32),
            F32(b1[2]),
            np.array(b1[3:], F32),
            np.array(b2[:2], F32),
            F32(b2[2]),
            np.array(b2[3:], F32),
        )
    )


def test_box_corners_are_the_rectangle() -> None:
    c = box_corners(np.array([1.0, 2.0], F32), F32(np.pi / 2), F32(4.0), F32(2.0))
    assert Polygon(c).area == pytest.approx(8.0, rel=1e-5)
    assert np.allclose(sorted(c[:, 0]), [0.0, 0.0, 2.0, 2.0], atol=1e-5)  # length along +y
    assert np.allclose(sorted(c[:, 1]), [0.0, 0.0, 4.0, 4.0], atol=1e-5)
    assert Polygon(c).exterior.is_ccw


@settings(max_examples=300, deadline=None)
@given(box, box)
def test_sat_agrees_with_shapely(b1: tuple, b2: tuple) -> None:
    p1, p2 = polygon(b1), polygon(b2)
    gap, depth = p1.distance(p2), p1.intersection(p2).area
    if gap < 1e-3 and depth < 1e-3:
        return  # touching within float32 noise: either answer is fine
    assert overlap(b1, b2) == (depth > 0)


@settings(max_examples=100, deadline=None)
@given(box, box, angle, st.floats(0.0, 1.0))
def test_far_boxes_never_collide(b1: tuple, b2: tuple, direction: float, extra: float) -> None:
    reach = 0.5 * (np.hypot(b1[3], b1[4]) + np.hypot(b2[3], b2[4]))
    far = (b1[0] + (reach + 0.01 + extra) * np.cos(direction), b1[1] + (reach + 0.01 + extra) * np.sin(direction))
    assert not overlap(b1, (*far, *b2[2:]))


@settings(max_examples=50, deadline=None)
@given(box)
def test_a_box_overlaps_itself_and_a_shrunk_copy(b: tuple) -> None:
    assert overlap(b, b)
    assert overlap(b, (*b[:3], b[3] * 0.5, b[4] * 0.5))


def test_ego_overlaps_matches_pairwise_and_masks() -> None:
    rng = np.random.default_rng(0)
    xy = rng.uniform(-10, 10, (3, 40, 2)).astype(F32)
    heading = rng.uniform(-np.pi, np.pi, (3, 40)).astype(F32)
    size = rng.uniform(0.5, 5, (3, 40, 2)).astype(F32)
    mask = rng.random((3, 40)) > 0.2
    ego_xy, ego_h, ego_size = xy[:, 0], heading[:, 0], size[:, 0]
    cs = np.stack([np.cos(ego_h), np.sin(ego_h)], -1)
    got = ego_overlaps(ego_xy, cs, ego_size / 2, xy, size / 2, mask, heading=heading)
    want = boxes_overlap(ego_xy[:, None], ego_h[:, None], ego_size[:, None], xy, heading, size) & mask
    assert np.array_equal(got, want)
    pair = pairwise_overlaps(xy, heading, size, mask)
    assert np.array_equal(pair, np.swapaxes(pair, -1, -2))
    assert not pair[:, np.arange(40), np.arange(40)].any()
    assert np.array_equal(pair[:, 0, 1:], want[:, 1:] & mask[:, :1])


# ---------------------------------------------------------------------------------------- TTC


def ttc_one(b1: tuple, v1: tuple, b2: tuple, v2: tuple, horizon: float = 10.0) -> float:
    c1, c2 = np.cos(F32(b1[2])), np.cos(F32(b2[2]))
    s1, s2 = np.sin(F32(b1[2])), np.sin(F32(b2[2]))
    return float(
        swept_sat_ttc(
            F32(b2[0] - b1[0]),
            F32(b2[1] - b1[1]),
            F32(v2[0] - v1[0]),
            F32(v2[1] - v1[1]),
            c1,
            s1,
            F32(b1[3] / 2),
            F32(b1[4] / 2),
            c2,
            s2,
            F32(b2[3] / 2),
            F32(b2[4] / 2),
            horizon,
        )
    )


def test_ttc_head_on_and_parallel() -> None:
    # two 4 x 2 m cars 30 m apart closing at 20 m/s: contact when the gap of 26 m closes
    assert ttc_one((0, 0, 0, 4, 2), (10, 0), (30, 0, np.pi, 4, 2), (-10, 0)) == pytest.approx(1.3, abs=1e-4)
    assert ttc_one((0, 0, 0, 4, 2), (10, 0), (30, 0, 0, 4, 2), (10, 0)) == np.inf  # same speed
    assert ttc_one((0, 0, 0, 4, 2), (0, 0), (30, 0, 0, 4, 2), (5, 0)) == np.inf  # moving away
    assert ttc_one((0, 0, 0, 4, 2), (0, 0), (1, 0.5, 0.3, 4, 2), (5, 0)) == 0.0  # overlapping now
    assert ttc_one((0, 0, 0, 4, 2), (0, 0), (0, 5, 0, 4, 2), (10, 0)) == np.inf  # passes 3 m beside
    assert ttc_one((0, 0, 0, 4, 2), (10, 0), (200, 0, np.pi, 4, 2), (-10, 0), horizon=5.0) == np.inf


@settings(max_examples=60, deadline=None)
@given(box, box, st.tuples(coord, coord), st.tuples(coord, coord))
def test_ttc_matches_sampled_shapely(b1: tuple, b2: tuple, v1: tuple, v2: tuple) -> None:
    ttc = ttc_one(b1, v1, b2, v2, horizon=3.0)
    times = np.linspace(0.0, 3.0, 301)
    if ttc_one(b1, v1, b2, v2, horizon=1e9) > 4.0 and not overlap(b1, b2):
        times = times[::30]  # far from any contact: a coarse check keeps the test fast

    def depth(t: float) -> float:
        m1 = polygon((b1[0] + v1[0] * t, b1[1] + v1[1] * t, *b1[2:]))
        m2 = polygon((b2[0] + v2[0] * t, b2[1] + v2[1] * t, *b2[2:]))
        return m1.intersection(m2).area

    hits = [t for t in times if depth(t) > 1e-3]
    if np.isinf(ttc):
        assert not hits
    elif hits:  # no overlap is seen before the exact first contact, and the contact is not after an overlap
        assert ttc - 0.0101 <= hits[0] and ttc <= hits[0] + 1e-3


def test_ego_ttc_batched_masks_and_inf() -> None:
    xy = np.array([[[20.0, 0.0], [0.0, 50.0]]], F32)
    ttc = ego_ttc(
        np.zeros((1, 2), F32),
        np.array([[1.0, 0.0]], F32),
        np.array([[2.0, 1.0]], F32),
        np.array([[10.0, 0.0]], F32),
        xy,
        np.full((1, 2, 2), [2.0, 1.0], F32),
        np.zeros((1, 2, 2), F32),
        np.array([[True, True]]),
        10.0,
        heading=np.zeros((1, 2), F32),
    )
    assert ttc[0, 0] == pytest.approx(1.6, abs=1e-4) and ttc[0, 1] == np.inf


# ---------------------------------------------------------------------------------- polylines


def test_project_on_polyline_extends_end_segments() -> None:
    line = np.array([[[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]]], F32)
    pts = np.array([[5.0, -1.0], [-3.0, 2.0], [10.5, 14.0], [11.0, 5.0]], F32)
    s, d, h = project_on_polyline(pts, np.repeat(line, 4, axis=0))
    assert np.allclose(s, [5.0, -3.0, 24.0, 15.0]) and np.allclose(d, [-1.0, 2.0, -0.5, -1.0])
    assert np.allclose(h, [0.0, 0.0, np.pi / 2, np.pi / 2])


@settings(max_examples=60, deadline=None)
@given(box, st.tuples(coord, coord, coord, coord))
def test_box_segment_distance_matches_shapely(b: tuple, seg: tuple) -> None:
    segment = np.array([[seg[0], seg[1]], [seg[2], seg[3]]], F32)
    got = box_segment_distance(np.array(b[:2], F32), F32(b[2]), np.array(b[3:], F32), segment)
    want = polygon(b).distance(LineString(segment)) if np.any(segment[0] != segment[1]) else None
    if want is not None:
        assert float(got) == pytest.approx(want, abs=2e-3)


def test_distance_to_segments_masks_padding() -> None:
    segs = np.array([[[[0.0, 1.0], [5.0, 1.0]], [[0.0, 0.1], [5.0, 0.1]]]], F32)
    assert distance_to_segments(np.array([[2.0, 0.0]], F32), segs, np.array([[True, False]]))[0] == pytest.approx(1.0)
    assert distance_to_segments(np.array([[2.0, 0.0]], F32), segs, np.array([[False, False]]))[0] == np.inf


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.5, 3.0))
def test_segment_grid_lists_every_segment_a_box_can_touch(seed: int, reach: float) -> None:
    rng = np.random.default_rng(seed)
    segs = rng.uniform(-30, 30, (60, 2, 2)).astype(F32)
    segs[:, 1] = segs[:, 0] + rng.uniform(-4, 4, (60, 2))
    grid = SegmentGrid.stack([cell_members(segs, 6.0, 3.0)], 6.0, 3.0)
    pts = rng.uniform(-35, 35, (200, 2)).astype(F32)
    slots = grid.query(np.zeros(200, np.int64), pts)
    near = (
        distance_to_segments(
            pts[:, None].repeat(60, 1).reshape(-1, 2),
            segs[None].repeat(200, 0).reshape(-1, 1, 2, 2),
            np.ones((200 * 60, 1), bool),
        ).reshape(200, 60)
        <= reach
    )
    for i in range(200):
        assert set(np.flatnonzero(near[i])) <= set(slots[i][slots[i] >= 0].tolist())
