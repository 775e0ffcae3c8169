"""Realism features on hand-built logs with known answers; the comparison and its report files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from alignadv.scenario.realism import FEATURES, compare, grade, scenario_features, trimmed_w1, write_report
from alignadv.scenario.types import AgentType
from tests.unit.scenario.builders import AgentSpec, make_scenario


def _pair(lead_x: float, lead_v: float) -> dict[str, np.ndarray]:
    return scenario_features(
        make_scenario([AgentSpec(AgentType.VEHICLE, (lead_x, 0.0), (lead_v, 0.0))], traffic_light=False)
    )


def test_speed_accel_and_yaw_of_constant_velocity_cars() -> None:
    f = _pair(60.0, 8.0)
    np.testing.assert_allclose(np.sort(np.unique(f["speed"])), [8.0, 10.0])
    assert np.allclose(f["long_accel"], 0.0) and np.allclose(f["yaw_rate"], 0.0)
    assert len(f["long_accel"]) == 2 * 89  # interior frames of two moving cars
    np.testing.assert_allclose(np.unique(f["sdc_speed"]), [10.0])


def test_headway_ttc_and_nearest_neighbour() -> None:
    f = _pair(60.0, 8.0)  # SDC (5.29 m) at 10 m/s behind a 4.6 m car at 8 m/s, 60 m ahead at t = 1 s
    t = (np.arange(91) - 10) * 0.1
    gap = 60.0 - 2.0 * t - 0.5 * (5.29 + 4.6)
    np.testing.assert_allclose(np.sort(f["time_headway"]), np.sort(gap / 10.0))  # only the SDC follows
    ttc = gap / 2.0
    np.testing.assert_allclose(np.sort(f["ttc"]), np.sort(ttc[ttc <= 10.0]))
    np.testing.assert_allclose(np.sort(f["nn_distance"]), np.sort(np.repeat(60.0 - 2.0 * t, 2)))


def test_oncoming_and_side_by_side_cars_are_not_leaders() -> None:
    oncoming = _pair(40.0, -8.0)
    assert len(oncoming["time_headway"]) == 0 and len(oncoming["ttc"]) == 0
    side = scenario_features(
        make_scenario([AgentSpec(AgentType.VEHICLE, (20.0, 3.5), (10.0, 0.0))], traffic_light=False)
    )
    assert len(side["time_headway"]) == 0


def test_identical_sets_are_close_and_the_report_is_written(tmp_path: Path) -> None:
    sets = [make_scenario(scenario_id=f"s{i}", sdc_speed=8.0 + i) for i in range(3)]
    report = compare(sets, sets)
    for k, row in report.rows.items():
        assert row["synthetic"] == row["real"], k
        assert row["w1"] == (None if row["real"]["n"] == 0 else 0.0), k  # no samples (ttc here): no distance
        assert row["grade"] == ("n/a" if row["w1_rel"] is None else "close"), k  # n/a: zero spread or no samples
    assert {k for k, row in report.rows.items() if row["grade"] == "close"} == {
        "speed",
        "time_headway",
        "nn_distance",
        "sdc_speed",
    }
    paths = write_report(report, tmp_path / "out", extra={"note": "x"})
    assert {p.name for p in paths.values()} == {"realism.json", "realism.md", "realism_histograms.png"}
    assert all(p.stat().st_size > 0 for p in paths.values())
    assert "| speed |" in paths["md"].read_text() and set(report.to_json()["features"]) == set(FEATURES)


def test_trimmed_w1_ignores_real_outliers_and_grades() -> None:
    rng = np.random.default_rng(0)
    real = np.concatenate([rng.normal(0.0, 1.0, 5000), np.full(20, 500.0)])  # 0.4 % glitches
    synth = rng.normal(0.0, 1.0, 5000)
    assert trimmed_w1(synth, real) < 0.1 < 1.0 < float(np.abs(real).mean())
    assert [grade(x) for x in (0.1, 0.3, 0.5, 0.9, None)] == ["close", "fair", "different", "off", "n/a"]
