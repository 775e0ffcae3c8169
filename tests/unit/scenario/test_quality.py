"""Data-quality checks: SAT overlap against shapely, each check catches what it should, real-set rates."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from alignadv.scenario.quality import MAX_STEP_M, check_scenario, overlap_counts, summarize_quality
from alignadv.scenario.types import AgentType, Scenario
from alignadv.sim.geometry import box_corners, boxes_overlap
from tests.unit.scenario.builders import AgentSpec, make_scenario

coord = st.floats(-6.0, 6.0)
angle = st.floats(-np.pi, np.pi)
dim = st.floats(0.3, 8.0)


@settings(max_examples=300, deadline=None)
@given(x=coord, y=coord, h1=angle, h2=angle, l1=dim, w1=dim, l2=dim, w2=dim)
def test_sat_agrees_with_shapely(
    x: float, y: float, h1: float, h2: float, l1: float, w1: float, l2: float, w2: float
) -> None:
    a = box_corners(np.zeros(2), np.float64(h1), l1, w1)
    b = box_corners(np.array([x, y]), np.float64(h2), l2, w2)
    pa, pb = Polygon(a), Polygon(b)
    area = pa.intersection(pb).area
    if area > 1e-6 or not pa.intersects(pb):  # skip razor-thin contacts, where float rounding decides
        got = boxes_overlap(
            np.zeros(2), np.float64(h1), np.array([l1, w1]), np.array([x, y]), np.float64(h2), np.array([l2, w2])
        )
        assert bool(got) == (area > 1e-6)


def test_a_box_overlaps_itself_but_not_a_neighbour() -> None:
    size = np.array([[4.6, 1.9]])
    c, h = np.zeros((1, 2)), np.zeros(1)
    assert boxes_overlap(c, h, size, c, h, size).all()
    assert not boxes_overlap(c, h, size, c + np.array([[4.7, 0.0]]), h, size).any()


def _with(s: Scenario, **arrays: np.ndarray) -> Scenario:
    return s.replace(agents=dataclasses.replace(s.agents, **arrays))


def _clean(scenario_id: str = "clean") -> Scenario:
    """A lead car 40 m ahead at the SDC's speed and a pedestrian walking along the sidewalk."""
    agents = [
        AgentSpec(AgentType.VEHICLE, (40.0, 0.0), (10.0, 0.0)),
        AgentSpec(AgentType.PEDESTRIAN, (30.0, -7.0), (1.3, 0.0)),
    ]
    return make_scenario(agents, scenario_id=scenario_id)


def test_the_default_builder_log_has_a_crossing_collision() -> None:
    report = check_scenario(make_scenario())  # its pedestrian crosses the SDC's lane
    # the pedestrian walks through both cars (SDC and lead); the two cars never touch each other
    assert report.overlaps > 0 and report.overlap_pairs == 2 and report.vehicle_overlaps == 0


def test_clean_constant_velocity_log_passes() -> None:
    report = check_scenario(_clean())
    assert report.ok, report.failures()
    assert report.accel_samples > 0 and report.heading_samples > 0 and report.yaw_samples > 0


def test_each_check_catches_its_fault() -> None:
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0))], traffic_light=False)
    pos, vel, hd = (np.array(x, dtype=np.float64) for x in (s.agents.position, s.agents.velocity, s.agents.heading))
    crash = pos.copy()
    crash[1, 50] = pos[0, 50] + [1.0, 0.0]  # the lead car jumps onto the SDC (and back)
    report = check_scenario(_with(s, position=crash))
    assert report.overlaps >= 1 and report.vehicle_overlaps >= 1 and report.teleports == 2
    fast = vel.copy()
    fast[1, 40:] *= 2.0  # +9 m/s in one frame: 90 m/s^2
    assert check_scenario(_with(s, velocity=fast)).accel_violations == 1
    spun = hd.copy()
    spun[1, 30] += 1.0  # heading jumps 1 rad and back: yaw rate 10 rad/s, heading off velocity
    r = check_scenario(_with(s, heading=spun))
    assert r.yaw_violations == 2 and r.heading_violations == 1
    slid = pos.copy()
    slid[1, 60:] += [2.0, 0.0]  # 2 m extra in one frame: below the teleport bound, but not the velocity
    r = check_scenario(_with(s, position=slid))
    assert r.teleports == 0 and r.velocity_mismatches == 1 and MAX_STEP_M > 2.0


def test_static_pairs_are_counted_per_common_frame() -> None:
    parked = [
        AgentSpec(AgentType.VEHICLE, (30.0, 8.0), (0.0, 0.0)),
        AgentSpec(AgentType.VEHICLE, (32.0, 8.5), (0.0, 0.0)),
    ]
    s = make_scenario(parked, traffic_light=False)
    assert overlap_counts(s) == (s.num_frames, 1, s.num_frames)


def test_summary_rates() -> None:
    reports = [check_scenario(_clean()), check_scenario(_clean("b"))]
    doc = summarize_quality(reports)
    assert doc["num_scenarios"] == doc["num_ok"] == 2 and doc["failing"] == []
    assert doc["rates"]["accel"] == 0.0 and doc["bounds"]["accel_mps2"] == [-8.0, 4.0]


@pytest.mark.realdata
def test_real_logs_report_rates(real_files: list) -> None:  # type: ignore[type-arg]
    from alignadv.scenario.scenarionet import read_scenarionet_file

    reports = [check_scenario(read_scenarionet_file(f)) for f in real_files]
    doc = summarize_quality(reports)
    assert doc["num_scenarios"] == len(real_files)
    assert all(v is None or v >= 0.0 for v in doc["rates"].values())
    # real perception tracks are not clean: some check fails somewhere (see results/data/README.md)
    assert doc["num_ok"] < doc["num_scenarios"]
