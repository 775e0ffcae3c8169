"""Synthesis end to end: determinism, every family, the Scenario contract, quality and interaction."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from alignadv.errors import SynthesisError
from alignadv.scenario.quality import check_scenario
from alignadv.scenario.stats import adversary_candidate, interaction_stats, summarize
from alignadv.scenario.synth.config import SynthConfig
from alignadv.scenario.synth.families import FAMILIES
from alignadv.scenario.synth.generate import Synthesized, family_schedule, synthesize
from alignadv.scenario.types import AreaType, Scenario, scenario_arrays_equal


def _by_family(rows: list[Synthesized]) -> dict[str, list[Scenario]]:
    out: dict[str, list[Scenario]] = {}
    for r in rows:
        out.setdefault(r.scenario.metadata["road_family"], []).append(r.scenario)
    return out


def test_every_family_is_produced(small_set: list[Synthesized]) -> None:
    assert set(_by_family(small_set)) == set(FAMILIES)
    assert {"straight", "curved", "merge", "intersection", "t_junction"} <= set(FAMILIES)


def test_quality_checks_pass_on_the_synthesised_set(small_set: list[Synthesized]) -> None:
    for row in small_set:
        report = check_scenario(row.scenario)  # recomputed, not the synthesiser's own report
        assert report.ok, (row.scenario.id, report.failures())
        assert report.accel_samples > 0 and report.step_samples > 0


def test_at_least_80_percent_have_a_vehicle_near_the_sdc_path(small_set: list[Synthesized]) -> None:
    stats = [interaction_stats(r.scenario) for r in small_set]
    assert summarize(stats)["pct_vehicle_near_path"] >= 80.0
    assert all(s == r.stats for s, r in zip(stats, small_set, strict=True))


def test_scenarios_keep_the_contract(small_set: list[Synthesized]) -> None:
    for row in small_set:
        s = row.scenario
        assert (s.num_frames, s.current_index, s.source, s.sdc_index) == (91, 10, "synthetic", 0)
        assert s.metadata["road_family"] in FAMILIES
        assert s.agents.valid[s.sdc_index].all()
        np.testing.assert_array_equal(s.route, s.agents.position[s.sdc_index])  # the logged SDC path
        assert s.route_length() >= 15.0
        assert np.allclose(s.agents.position[s.sdc_index, s.current_index], 0.0, atol=1e-4)
        assert s.objects_of_interest == (adversary_candidate(s),)
        assert len(s.map.lanes) > 0 and len(s.map.road_edges) > 0 and len(s.map.road_lines) > 0


def test_junction_families_have_their_furniture(small_set: list[Synthesized]) -> None:
    fam = _by_family(small_set)
    for s in fam["intersection"]:
        assert len(s.traffic_lights) > 0 and len(s.map.lane_successors) > 0
        assert np.count_nonzero(s.map.areas.types == AreaType.CROSSWALK) == 4
        assert set(np.unique(s.traffic_lights.state)) <= {4, 5, 6}  # STOP, CAUTION, GO
    for s in fam["t_junction"]:
        assert len(s.map.stop_signs) == 1 and len(s.traffic_lights) == 0
    for s in fam["straight"] + fam["curved"] + fam["merge"]:
        multi = int(s.metadata["lanes_per_direction"]) > 1 or s.metadata["road_family"] == "merge"
        assert (len(s.map.lane_neighbors) > 0) == multi  # multi-lane corridors: lane changes possible


def test_same_seed_same_scenarios_other_seed_differs() -> None:
    a, b, c = synthesize(5, seed=3), synthesize(5, seed=3), synthesize(5, seed=4)
    assert [x.id for x in a] == [x.id for x in b]
    assert all(scenario_arrays_equal(x, y) == [] for x, y in zip(a, b, strict=True))
    assert any(scenario_arrays_equal(x, y) for x, y in zip(a, c, strict=True))


def test_batch_size_and_workers_do_not_change_a_scenario() -> None:
    one = synthesize(6, seed=1, batch_size=1)
    many = synthesize(6, seed=1, batch_size=4, workers=2)
    assert all(scenario_arrays_equal(x, y) == [] for x, y in zip(one, many, strict=True))


def test_family_schedule_is_proportional_and_validated() -> None:
    schedule = family_schedule(480, dict(SynthConfig().family_weights), 0)
    counts = {f: schedule.count(f) for f in set(schedule)}
    weights = dict(SynthConfig().family_weights)
    assert set(counts) == set(weights) and sum(counts.values()) == 480
    assert all(abs(counts[f] - 480 * w / sum(weights.values())) < 1 for f, w in weights.items())  # largest remainder
    assert counts == {"intersection": 154, "t_junction": 110, "straight": 82, "curved": 86, "merge": 48}
    assert family_schedule(480, dict(SynthConfig().family_weights), 0) == schedule
    with pytest.raises(SynthesisError, match="unknown road families"):
        family_schedule(10, {"roundabout": 1.0}, 0)
    with pytest.raises(SynthesisError, match="n must be"):
        synthesize(0)


@pytest.mark.slow
def test_the_default_set(tmp_path: Path) -> None:
    """The full default set once (n = 480, seed 0; ~15-45 s): every check passes, paper split in the manifest."""
    from alignadv.scenario.dataset import write_dataset
    from alignadv.scenario.synth.generate import iter_synthesize, scenario_id
    from alignadv.scenario.synth.splits import split_sizes, stratified_split

    cfg = SynthConfig()
    rows = list(iter_synthesize(cfg, workers=2))
    assert len(rows) == 480 and all(r.quality.ok for r in rows)
    assert summarize([r.stats for r in rows])["pct_vehicle_near_path"] >= 80.0
    schedule = family_schedule(cfg.n, dict(cfg.family_weights), cfg.seed)
    assert [r.scenario.id for r in rows] == [scenario_id(0, i, f) for i, f in enumerate(schedule)]
    splits = stratified_split([r.scenario.id for r in rows], schedule, split_sizes(480)[1], 0)
    manifest = write_dataset(tmp_path / "default", (r.scenario for r in rows), name="default", splits=splits)
    assert (len(manifest.splits["train"]), len(manifest.splits["test"])) == (382, 98)


def test_synthesised_scenarios_survive_the_codec(small_set: list[Synthesized]) -> None:
    from alignadv.scenario.codec import decode_scenario, encode_scenario

    for row in small_set[:8]:
        assert scenario_arrays_equal(decode_scenario(encode_scenario(row.scenario)), row.scenario) == []


def test_gallery_picks_one_scenario_per_family(small_set: list[Synthesized], tmp_path: Path) -> None:
    from alignadv.scenario.synth.gallery import pick, write_gallery

    chosen = pick(r.scenario for r in small_set)
    assert set(chosen) == set(FAMILIES)
    assert all(s.metadata["road_family"] == fam for fam, s in chosen.items())
    (path,) = write_gallery([chosen["intersection"]], tmp_path)
    assert path.name == "intersection.png" and path.stat().st_size > 10_000
