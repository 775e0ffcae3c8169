"""The MetaDrive-compatible observation: ray casting, beam order, detector map, navigation, layout."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from alignadv.scenario.types import AgentType, RoadLineType
from alignadv.sim import core
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.map_segments import metadrive_line_points
from alignadv.sim.observation import Observer
from alignadv.sim.observation.config import ObservationConfig, ObservationConfigError, layout, observation_preset
from alignadv.sim.observation.context import agent_shapes
from alignadv.sim.observation.map import broken_segments, continuous_segments, simplify
from alignadv.sim.observation.raycast import SegmentSet, cast_agents, cast_segments
from tests.unit.scenario.builders import AgentSpec, make_scenario

F32 = np.float32


def _box(cx: float, cy: float, yaw: float, hl: float, hw: float) -> Polygon:
    c, s = math.cos(yaw), math.sin(yaw)
    pts = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in ((hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw))]
    return Polygon(pts)


def _oracle(origin: np.ndarray, theta: float, shapes: list, max_dist: float) -> float:
    """Shapely: distance along the ray to the first shape it meets, / max_dist (1 if none)."""
    end = origin + max_dist * np.array([math.cos(theta), math.sin(theta)])
    ray, best = LineString([tuple(origin), tuple(end)]), max_dist
    for shape in shapes:
        hit = ray.intersection(shape)
        if not hit.is_empty:
            best = min(best, Point(origin).distance(hit))
    return best / max_dist


boxes = st.lists(
    st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(-3.2, 3.2), st.floats(0.3, 3.0), st.floats(0.2, 1.5),
              st.booleans()),
    min_size=1, max_size=8,
)  # fmt: skip


@settings(max_examples=40, deadline=None)
@given(boxes, st.floats(-3.2, 3.2))
def test_lidar_matches_shapely_on_random_boxes_and_discs(targets: list, heading: float) -> None:
    n, k = len(targets), 36
    arr = np.array([t[:5] for t in targets], dtype=F32)
    disc = np.array([t[5] for t in targets])
    origin = np.zeros((1, 2), F32)
    got = cast_agents(origin, np.array([heading], F32), k, 50.0, arr[None, :, :2], arr[None, :, 2], arr[None, :, 3],
                      arr[None, :, 4], disc[None], np.ones((1, n), bool))[0]  # fmt: skip
    shapes = [Point(x, y).buffer(hl, 256) if d else _box(x, y, yaw, hl, hw) for (x, y, yaw, hl, hw), d in
              zip(arr.tolist(), disc, strict=True)]  # fmt: skip
    if any(s.exterior.distance(Point(0, 0)) < 0.05 for s in shapes):
        return  # an ego on a target's outline is degenerate (hit at 0 or not, by rounding)
    inside = any(s.contains(Point(0, 0)) for s in shapes)
    for i in range(k):  # tangent beams may go either way: accept the oracle at theta +- 1e-4 (discs are 256-gons)
        theta = heading + 2 * math.pi * i / k
        want = [0.0] if inside else [_oracle(origin[0], theta + d, shapes, 50.0) for d in (-1e-4, 0.0, 1e-4)]
        assert min(abs(got[i] - w) for w in want) < 2e-3, (i, got[i], want)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(*[st.floats(-45, 45)] * 4), min_size=1, max_size=10), st.floats(-3.2, 3.2))
def test_segment_detector_matches_shapely(segs: list, heading: float) -> None:
    # keep the geometry non-degenerate: the ego 0.1 m off every segment, no end point within 1e-3 rad of a beam
    def grazed(s: tuple) -> bool:
        ends = [math.atan2(s[1], s[0]), math.atan2(s[3], s[2])]
        rel = [(e - heading - math.pi / 2) / (2 * math.pi / 24) for e in ends]
        return any(abs(r - round(r)) * (2 * math.pi / 24) < 1e-3 for r in rel)

    segs = [
        s for s in segs
        if math.dist(s[:2], s[2:]) > 1e-3 and LineString([s[:2], s[2:]]).distance(Point(0, 0)) > 0.1 and not grazed(s)
    ] or [(5.0, 4.0, 6.0, 7.0)]  # fmt: skip
    seg = np.array(segs, dtype=F32).reshape(1, -1, 2, 2)
    sset = SegmentSet.build(seg, np.ones(seg.shape[:2], bool))
    got = cast_segments(np.zeros((1, 2), F32), np.array([heading], F32), 24, 50.0, sset, start_angle=math.pi / 2)[0]
    lines = [LineString([tuple(a), tuple(b)]) for a, b in seg[0].tolist()]
    want = [_oracle(np.zeros(2), heading + math.pi / 2 + 2 * math.pi * i / 24, lines, 50.0) for i in range(24)]
    np.testing.assert_allclose(got, want, atol=1e-4)


def test_beam_order_is_counter_clockwise_from_the_heading() -> None:
    """Lidar beam 0 points along the heading, beam K/4 to the left; side detector beam 0 to the left."""
    k = 120
    centers = np.array([[[10.0, 0.0], [0.0, 20.0]]], F32)  # ahead, left (heading 0)
    half = np.full((1, 2), 0.5, F32)
    out = cast_agents(np.zeros((1, 2), F32), np.zeros(1, F32), k, 50.0, centers, np.zeros((1, 2), F32), half, half,
                      np.zeros((1, 2), bool), np.ones((1, 2), bool))[0]  # fmt: skip
    assert out[0] == pytest.approx(9.5 / 50.0, abs=1e-5)
    assert out[k // 4] == pytest.approx(19.5 / 50.0, abs=1e-5)
    assert out[k // 2] == 1.0
    wall = SegmentSet.build(np.array([[[[-30.0, 3.0], [30.0, 3.0]]]], F32), np.ones((1, 1), bool))
    side = cast_segments(np.zeros((1, 2), F32), np.zeros(1, F32), 12, 50.0, wall, start_angle=math.pi / 2)[0]
    assert side[0] == pytest.approx(3.0 / 50.0, abs=1e-6)  # +90 deg: the left
    assert side[6] == 1.0  # the right


def test_line_boxes_are_hit_on_their_face() -> None:
    wall = SegmentSet.build(np.array([[[[-30.0, 3.0], [30.0, 3.0]]]], F32), np.ones((1, 1), bool))
    side = cast_segments(
        np.zeros((1, 2), F32), np.zeros(1, F32), 12, 50.0, wall, start_angle=math.pi / 2, half_width=0.0375
    )
    assert side[0, 0] == pytest.approx((3.0 - 0.0375) / 50.0, abs=1e-6)


def test_metadrive_line_resampling_and_dashes() -> None:
    pts = np.array([[0.0, 0.0], [11.0, 0.0]])
    res = metadrive_line_points(pts)
    np.testing.assert_allclose(res[:, 0], [0, 2, 4, 6, 8, 10])  # every 2 m, the partial last piece dropped
    np.testing.assert_allclose(metadrive_line_points(np.array([[0.0, 0.0], [3.9, 0.0]])), [[0, 0], [3.9, 0]])
    dashes = broken_segments(pts, np.zeros(2), None)
    np.testing.assert_allclose(dashes[:, :, 0], [[0, 2], [4, 6]])  # chords (0,1), (2,3); (4,5) ends at the last point
    solid = continuous_segments(pts, np.zeros(2), None, tol=0.01)
    np.testing.assert_allclose(solid[:, :, 0], [[0, 10]])  # collinear chords merge
    far = continuous_segments(pts + np.array([300.0, 0.0]), np.zeros(2), 512.0, tol=0.01)
    assert len(far) == 0  # outside MetaDrive's 512 m map square


def test_simplify_keeps_points_within_tolerance() -> None:
    t = np.linspace(0, np.pi, 200)
    arc = np.stack([20 * np.cos(t), 20 * np.sin(t)], axis=1)
    kept = simplify(arc, 0.01)
    assert 10 < len(kept) < 200
    dense = LineString(kept)
    assert max(dense.distance(Point(p)) for p in arc) <= 0.01 + 1e-9


def test_presets_and_layout() -> None:
    default = ObservationConfig()
    assert default.dim == 161
    fields = layout(default)
    assert (fields["side_detector"], fields["lane_line"], fields["lidar"]) == (
        slice(0, 12),
        slice(18, 19),
        slice(41, 161),
    )
    assert fields["waypoints"] == slice(19, 37) and fields["nav_unused"] == slice(39, 41)
    cat = observation_preset("cat")
    assert (cat.dim, layout(cat)["others"], layout(cat)["lidar"]) == (112, slice(70, 82), slice(82, 112))
    with pytest.raises(ObservationConfigError):
        observation_preset("nope")
    with pytest.raises(ObservationConfigError):
        ObservationConfig(side_beams=0)


def test_metadrive_lidar_shapes() -> None:
    types = np.array([[AgentType.VEHICLE] * 4 + [AgentType.PEDESTRIAN, AgentType.CYCLIST, AgentType.UNSET]])
    size = np.array([[[3.9, 1.8], [4.9, 2.0], [6.0, 2.4], [9.0, 2.9], [0.6, 0.6], [1.9, 0.8], [4.0, 2.0]]], F32)
    valid = np.ones((1, 7, 3), bool)
    sh = agent_shapes(types, size, valid, np.zeros((1, 7, 3, 2), F32), np.zeros((1, 7, 3), F32), metadrive=True)
    np.testing.assert_allclose(2 * sh.half_length[0, :4], [4.3, 4.6, 4.87, 5.74], atol=1e-5)
    assert sh.is_disc[0, 4] and sh.half_length[0, 4] == pytest.approx(0.35)
    assert (sh.half_length[0, 5], sh.half_width[0, 5]) == pytest.approx((0.2, 0.875))  # 1.75 m across the heading
    assert not sh.detectable[0, 6]


@pytest.fixture(scope="module")
def straight() -> tuple:
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0))], traffic_light=False)
    batch = ScenarioBatch.from_scenarios([s])
    return s, batch, Observer(ObservationConfig(), batch, [s])


def test_observation_on_the_straight_road(straight: tuple) -> None:
    _, batch, observer = straight
    state = core.reset(batch, SimConfig())
    obs = observer(batch, state)[0]
    f = layout(observer.cfg)
    assert obs.dtype == np.float32 and obs.shape == (161,) and obs.min() >= 0.0 and obs.max() <= 1.0
    side = obs[f["side_detector"]]
    assert side[0] == pytest.approx(
        (5.25 - 0.0375) / 50, abs=1e-4
    )  # road edge on the left (the broken line is not seen)
    assert side[6] == pytest.approx((1.75 - 0.0375) / 50, abs=1e-4)  # solid double yellow on the right
    assert side[3] == side[9] == 1.0  # along the road
    lead = obs[f["lidar"]][0] * 50  # MVehicle box 4.6 m: 26 m centre distance at frame 0
    assert lead == pytest.approx(26.0 - 2.3, abs=0.01)
    wp = obs[f["waypoints"]]
    np.testing.assert_allclose(wp[0::2], wp[1::2])  # MetaDrive 0.4.3 writes the forward offset twice
    assert obs[f["lane_line"]][0] == pytest.approx(0.5, abs=1e-4) and obs[f["nav_lateral"]][0] == pytest.approx(
        0.5, abs=1e-4
    )
    assert obs[f["speed"]][0] == pytest.approx((36.0 + 1) / 81, abs=1e-4)
    np.testing.assert_array_equal(obs[f["nav_unused"]], 0.0)


def test_observation_is_invariant_to_moving_the_whole_scene(straight: tuple) -> None:
    s, batch, observer = straight
    obs = observer(batch, core.reset(batch, SimConfig()))
    moved = _rigid(s, angle=0.7, shift=(130.0, -45.0))
    b2 = ScenarioBatch.from_scenarios([moved])
    obs2 = Observer(ObservationConfig(map_region_m=None), b2, [moved])(b2, core.reset(b2, SimConfig()))
    np.testing.assert_allclose(obs, obs2, atol=2e-4)


def _rigid(s, angle: float, shift: tuple[float, float]):
    """`s` rotated by `angle` and shifted (a test helper: positions, headings, velocities, map, route)."""
    from dataclasses import replace

    c, sn = math.cos(angle), math.sin(angle)
    rot = np.array([[c, -sn], [sn, c]])

    def pts(p: np.ndarray) -> np.ndarray:
        return np.asarray(p, np.float64) @ rot.T + shift

    def lines(pl):
        return replace(pl, points=pts(pl.points)) if len(pl.points) else pl

    a = s.agents
    ok = a.valid[..., None]
    agents = replace(a, position=np.where(ok, pts(a.position), 0.0), velocity=np.where(ok, a.velocity @ rot.T, 0.0),
                     heading=np.where(a.valid, (a.heading + angle + np.pi) % (2 * np.pi) - np.pi, 0.0))  # fmt: skip
    m = s.map
    road = replace(
        m, lanes=lines(m.lanes), road_lines=lines(m.road_lines), road_edges=lines(m.road_edges), areas=lines(m.areas)
    )
    return s.replace(agents=agents, map=road, route=pts(s.route))


def test_cat_preset_sees_broken_lines(straight: tuple) -> None:
    s, batch, _ = straight
    cat = Observer(observation_preset("cat"), batch, [s])
    obs = cat(batch, core.reset(batch, SimConfig()))[0]
    lane = obs[layout(cat.cfg)["lane_line"]] * 50
    # beam 0 is perpendicular to the road: the nearest line, 1.75 m off the lane centre less its 0.0375 m half width
    assert lane[0] == pytest.approx(1.75 - 0.0375, abs=0.05)
    assert obs.shape == (112,) and obs.min() >= 0 and obs.max() <= 1
    assert int(RoadLineType.BROKEN_SINGLE_WHITE) in s.map.road_lines.types.tolist()
