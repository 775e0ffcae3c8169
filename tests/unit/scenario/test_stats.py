"""Interaction statistics: the adversary candidate rule, path distances, aggregates."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as hst

from alignadv.scenario.stats import (
    NEAR_PATH_RADIUS_M,
    adversary_candidate,
    interaction_stats,
    point_polyline_distance,
    sdc_future_path,
    summarize,
)
from alignadv.scenario.types import AgentType
from tests.unit.scenario.builders import AgentSpec, make_scenario

V, P = AgentType.VEHICLE, AgentType.PEDESTRIAN


# --------------------------------------------------------------------------------------------
# geometry


def test_point_polyline_distance_known_values() -> None:
    line = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]])
    pts = np.array([[5.0, 3.0], [-4.0, 3.0], [13.0, 5.0], [10.0, 12.0], [5.0, 0.0]])
    np.testing.assert_allclose(point_polyline_distance(pts, line), [3.0, 5.0, 3.0, 2.0, 0.0])
    np.testing.assert_allclose(point_polyline_distance(pts[:1], line[:1]), [math.hypot(5, 3)])
    assert np.isinf(point_polyline_distance(pts, np.zeros((0, 2)))).all()
    assert point_polyline_distance(np.zeros((0, 2)), line).shape == (0,)


def test_point_polyline_distance_zero_length_segments() -> None:
    line = np.array([[0.0, 0.0], [0.0, 0.0], [4.0, 0.0], [4.0, 0.0]])
    np.testing.assert_allclose(point_polyline_distance(np.array([[2.0, -1.0], [6.0, 0.0]]), line), [1.0, 2.0])


coords = hst.floats(
    -100, 100, allow_nan=False, allow_infinity=False, allow_subnormal=False
)  # shapely mis-handles subnormals


@settings(max_examples=60, deadline=None)
@given(
    line=hst.lists(hst.tuples(coords, coords), min_size=2, max_size=8),
    pts=hst.lists(hst.tuples(coords, coords), min_size=1, max_size=8),
)
def test_point_polyline_distance_matches_shapely(
    line: list[tuple[float, float]], pts: list[tuple[float, float]]
) -> None:
    import shapely  # a dev dependency: a missing install fails, never skips

    geom = shapely.LineString(line)
    assume(geom.length > 1e-9)  # shapely returns inf for (near-)degenerate lines; covered by the test above
    want = [geom.distance(shapely.Point(p)) for p in pts]
    np.testing.assert_allclose(point_polyline_distance(np.array(pts), np.array(line)), want, atol=1e-6)


def test_sdc_future_path_starts_at_current_and_drops_repeats() -> None:
    s = make_scenario([], current_index=10)
    path = sdc_future_path(s)
    np.testing.assert_allclose(path[0], [0.0, 0.0])
    assert len(path) == s.num_frames - s.current_index
    standing = make_scenario([], sdc_speed=0.0)
    assert sdc_future_path(standing).shape == (1, 2)


# --------------------------------------------------------------------------------------------
# adversary candidate


def test_candidate_prefers_objects_of_interest_over_closest() -> None:
    agents = [AgentSpec(V, (20.0, 0.0), (10.0, 0.0)), AgentSpec(V, (10.0, 30.0), (10.0, 0.0))]
    assert adversary_candidate(make_scenario(agents)) == 1
    assert adversary_candidate(make_scenario(agents, objects_of_interest=(2,))) == 2


def test_candidate_skips_ineligible_objects_of_interest() -> None:
    agents = [
        AgentSpec(P, (20.0, 1.0), (0.0, 0.0)),  # 1: pedestrian
        AgentSpec(V, (30.0, 0.0), (8.0, 0.0), valid=(20, 90)),  # 2: not valid at current_index
        AgentSpec(V, (0.0, 40.0), (8.0, 0.0)),  # 3: eligible but far
        AgentSpec(V, (15.0, 0.0), (8.0, 0.0)),  # 4: closest
    ]
    s = make_scenario(agents, objects_of_interest=(0, 1, 2, 3))
    assert adversary_candidate(s) == 3
    assert interaction_stats(s).adversary_from_interest
    s = make_scenario(agents, objects_of_interest=(0, 1, 2))
    assert adversary_candidate(s) == 4
    assert not interaction_stats(s).adversary_from_interest


def test_candidate_is_closest_to_the_future_path_not_to_the_sdc() -> None:
    agents = [
        AgentSpec(V, (-8.0, 6.0), (10.0, 0.0)),  # beside the SDC all along: 6 m from the path
        AgentSpec(V, (70.0, 3.0), (0.0, 0.0)),  # parked 3 m beside the path, far ahead
    ]
    assert adversary_candidate(make_scenario(agents)) == 2


def test_candidate_ties_go_to_the_earliest_then_lowest_index() -> None:
    # both cross the SDC path (distance 0): agent 1 at +2 s, agent 2 at +1 s
    crossing_late = AgentSpec(V, (40.0, -10.0), (0.0, 5.0))
    crossing_early = AgentSpec(V, (30.0, -5.0), (0.0, 5.0))
    assert adversary_candidate(make_scenario([crossing_late, crossing_early])) == 2
    assert adversary_candidate(make_scenario([crossing_early, crossing_late])) == 1
    same = AgentSpec(V, (50.0, -5.0), (0.0, 5.0))
    assert adversary_candidate(make_scenario([same, crossing_early])) == 1  # same time: lowest index


def test_candidate_none_without_a_vehicle_at_current_index() -> None:
    agents = [AgentSpec(P, (5.0, 0.5), (0.0, 0.0)), AgentSpec(V, (10.0, 0.0), (8.0, 0.0), valid=(30, 90))]
    s = make_scenario(agents, objects_of_interest=(2,))
    assert adversary_candidate(s) is None
    stats = interaction_stats(s)
    assert stats.adversary_id is None and math.isinf(stats.adversary_path_distance_m)
    assert stats.vehicles_near_path == 1  # the late vehicle still counts as near the path
    assert not stats.candidate_near_path


def test_candidate_without_future_frames_falls_back_to_lowest_index() -> None:
    agents = [
        AgentSpec(V, (10.0, 0.0), (8.0, 0.0), valid=(0, 10)),
        AgentSpec(V, (20.0, 0.0), (8.0, 0.0), valid=(0, 10)),
    ]
    s = make_scenario(agents)
    assert adversary_candidate(s) == 1
    assert math.isinf(interaction_stats(s).adversary_path_distance_m)


# --------------------------------------------------------------------------------------------
# interaction_stats


def test_interaction_stats_counts_and_distances() -> None:
    agents = [
        AgentSpec(V, (10.0, 8.0), (10.0, 0.0)),  # 8 m from the path
        AgentSpec(V, (10.0, -25.0), (10.0, 0.0)),  # 25 m: not near
        AgentSpec(V, (10.0, 19.5), (10.0, 0.0)),  # 19.5 m: near
        AgentSpec(P, (5.0, 3.0), (0.0, 0.0)),
        AgentSpec(AgentType.CYCLIST, (5.0, 12.0), (0.0, 0.0)),
        AgentSpec(AgentType.OTHER, (40.0, 6.0), (0.0, 0.0)),
    ]
    stats = interaction_stats(make_scenario(agents, metadata={"road_family": "straight"}))
    counts = (stats.num_agents, stats.num_vehicles, stats.num_pedestrians, stats.num_cyclists, stats.num_other)
    assert counts == (7, 4, 1, 1, 1)
    assert stats.vehicles_near_path == 2 and stats.has_vehicle_near_path
    assert stats.min_vehicle_path_distance_m == pytest.approx(8.0)
    assert stats.adversary_id == "a1" and stats.adversary_path_distance_m == pytest.approx(8.0)
    assert stats.candidate_near_path
    assert stats.min_sdc_agent_distance_m == pytest.approx(3.0)  # the SDC passes the pedestrian at frame 15
    assert stats.sdc_path_length_m == pytest.approx(90.0, abs=1e-3)  # 90 steps of 1 m
    assert stats.sdc_mean_speed_mps == pytest.approx(10.0) and stats.sdc_max_speed_mps == pytest.approx(10.0)
    assert stats.duration_s == pytest.approx(9.0) and stats.num_frames == 91
    assert (stats.num_lanes, stats.num_traffic_lights, stats.road_family) == (3, 1, "straight")


def test_near_path_radius_is_inclusive_and_road_family_defaults() -> None:
    stats = interaction_stats(make_scenario([AgentSpec(V, (10.0, NEAR_PATH_RADIUS_M), (10.0, 0.0))]))
    assert stats.vehicles_near_path == 1
    assert stats.road_family == "unknown"  # synthetic without a family
    real = make_scenario([AgentSpec(V, (10.0, NEAR_PATH_RADIUS_M), (10.0, 0.0))], source="waymo")
    assert interaction_stats(real).road_family == "real"
    far = interaction_stats(make_scenario([AgentSpec(V, (10.0, NEAR_PATH_RADIUS_M + 0.01), (10.0, 0.0))]))
    assert far.vehicles_near_path == 0 and not far.has_vehicle_near_path


def test_future_only_counts_frames_after_current_index() -> None:
    # close to the path only before current_index, then leaves the log
    s = make_scenario([AgentSpec(V, (5.0, 2.0), (0.0, 0.0), valid=(0, 10))])
    assert interaction_stats(s).vehicles_near_path == 0


def test_to_dict_is_json_with_none_for_undefined() -> None:
    doc = interaction_stats(make_scenario([])).to_dict()
    text = json.dumps(doc, allow_nan=False)
    assert json.loads(text)["min_sdc_agent_distance_m"] is None
    assert doc["adversary_index"] is None and doc["vehicles_near_path"] == 0


def test_stats_are_vectorised_on_a_large_scenario() -> None:
    rng = np.random.default_rng(0)
    agents = [AgentSpec(V, tuple(rng.uniform(-80, 80, 2)), tuple(rng.uniform(-10, 10, 2))) for _ in range(200)]
    s = make_scenario(agents, num_frames=200)
    start = time.perf_counter()
    stats = interaction_stats(s)
    assert time.perf_counter() - start < 1.0
    assert stats.num_vehicles == 201 and stats.adversary_index is not None


# --------------------------------------------------------------------------------------------
# summarize


def test_summarize_aggregates() -> None:
    near = make_scenario([AgentSpec(V, (10.0, 5.0), (10.0, 0.0))], scenario_id="near", metadata={"road_family": "a"})
    far = make_scenario([AgentSpec(V, (10.0, 50.0), (10.0, 0.0))], scenario_id="far", metadata={"road_family": "b"})
    empty = make_scenario([], scenario_id="empty", metadata={"road_family": "a"})
    out = summarize([near, interaction_stats(far), empty])
    assert out["num_scenarios"] == 3
    assert out["road_families"] == {"a": 2, "b": 1}
    assert out["pct_vehicle_near_path"] == pytest.approx(100 / 3)
    assert out["pct_with_candidate"] == pytest.approx(200 / 3)
    assert out["pct_candidate_near_path"] == pytest.approx(100 / 3)
    assert out["mean_agents"] == pytest.approx(5 / 3)
    assert out["mean_candidate_path_distance_m"] == pytest.approx(27.5)  # inf of "empty" skipped
    json.dumps(out, allow_nan=False)


def test_summarize_empty() -> None:
    out = summarize([])
    assert out["num_scenarios"] == 0 and out["mean_agents"] is None and out["pct_vehicle_near_path"] is None


# --------------------------------------------------------------------------------------------
# real data


@pytest.mark.realdata
def test_stats_on_real_files(real_files: list) -> None:
    from alignadv.scenario.dataset import load_scenario

    for path in real_files:
        s = load_scenario(path)
        stats = interaction_stats(s)
        assert stats.num_agents == s.num_agents and stats.sdc_path_length_m >= 0.0
        idx = adversary_candidate(s)
        if idx is not None:
            assert idx != s.sdc_index and s.agents.type[idx] == AgentType.VEHICLE
            assert s.agents.valid[idx, s.current_index]
    assert summarize([load_scenario(p) for p in real_files[:3]])["num_scenarios"] == 3


def test_point_polyline_distance_tiny_segment_is_finite() -> None:
    """A segment of length ~1e-160 (found by hypothesis) must not produce NaN."""
    line = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 3.3977628738438774e-160]])
    np.testing.assert_allclose(point_polyline_distance(np.array([[0.0, 0.0]]), line), [0.0])
