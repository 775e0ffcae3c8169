"""Map and route statistics (scenario/map_stats.py) on maps whose answers are known."""

from __future__ import annotations

import numpy as np

from alignadv.scenario.map_stats import STATS, compare_maps, route_shape, scenario_map_stats, write_map_report
from tests.unit.scenario.builders import make_scenario


def test_the_straight_test_road() -> None:
    """Two eastbound lanes and one westbound 3.5 m apart, a straight route: spacing 3.5, two lanes the SDC's way,
    no curvature, no junction, no turn at the start; the SDC starts at 10 m/s."""
    st = scenario_map_stats(make_scenario())
    np.testing.assert_allclose(st["lane_spacing"], 3.5, atol=0.05)
    assert st["lane_count"][0] == 2 and st["curvature"].max() < 1e-4 and len(st["junction_turn"]) == 0
    assert st["route_turn_30m"][0] < 0.1 and st["route_min_radius_30m"][0] == 500.0
    assert abs(st["sdc_initial_speed"][0] - 10.0) < 1e-4


def test_a_tight_turn_at_the_start_of_the_route() -> None:
    """A route that turns left on a 10 m radius after 5 m: ~90° within the first 30 m, radius ~10 m."""
    s = make_scenario()
    arc = np.linspace(0.0, np.pi / 2, 40)
    route = np.concatenate([
        np.stack([np.linspace(-5.0, 0.0, 6), np.zeros(6)], 1),
        np.stack([10.0 * np.sin(arc), 10.0 - 10.0 * np.cos(arc)], 1)[1:],
        np.stack([np.full(20, 10.0), np.linspace(11.0, 30.0, 20)], 1),
    ])  # fmt: skip
    turn, radius = route_shape(s.replace(route=route))
    assert 80.0 < turn < 95.0 and 8.0 < radius < 12.5


def test_compare_and_report(tmp_path) -> None:  # type: ignore[no-untyped-def]
    a = [make_scenario(scenario_id=f"a{i}", sdc_speed=8.0 + i) for i in range(3)]
    b = [make_scenario(scenario_id=f"b{i}", sdc_speed=2.0 + i) for i in range(3)]
    rep = compare_maps(a, b)
    assert set(rep["statistics"]) == set(STATS) and rep["scenarios"] == {"synthetic": 3, "real": 3}
    speed = rep["statistics"]["sdc_initial_speed"]
    assert abs(speed["w1"] - 6.0) < 1e-3  # every speed 6 m/s apart (all outside the real range: trimmed W1 n/a)
    spacing = rep["statistics"]["lane_spacing"]
    assert spacing["w1"] < 1e-6 and spacing["grade"] == "n/a"  # the same road: zero distance, zero real spread
    paths = write_map_report(rep, tmp_path, "a", "b")
    assert all(p.exists() for p in paths.values()) and "| sdc_initial_speed |" in paths["md"].read_text()
    assert set(rep["real_per_scenario"]) == {"b0", "b1", "b2"}
