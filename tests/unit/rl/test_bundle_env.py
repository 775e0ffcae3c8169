"""A bundle knows its env (`make_env_for`), observation-size mismatches are one line naming both shapes,
and `alignadv evaluate` works on any dataset: split-less ones whole, `--split all`, a folder per bundle."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from alignadv.errors import PolicyBundleError
from alignadv.rl.bundle import PolicyBundle
from alignadv.rl.bundle_env import make_env_for
from alignadv.rl.env_adapter import EnvSpec
from alignadv.rl.evaluate import evaluate_policy
from alignadv.scenario.dataset import write_dataset
from alignadv.sim.envs import AlignADVScenarioEnv, AlignADVVectorEnv
from tests.unit.cli.runner import run
from tests.unit.rl.bundles import make_bundle
from tests.unit.scenario.builders import make_scenario


@pytest.fixture(scope="module")
def bundle(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_bundle(tmp_path_factory.mktemp("b") / "bundle")


def test_make_env_for_builds_the_bundles_observation_preset(bundle: Path) -> None:
    env = make_env_for(bundle)
    assert isinstance(env, AlignADVScenarioEnv) and env.observation_space.shape == (112,)  # "cat", not the 161 default
    obs, _ = env.reset(seed=0)
    assert PolicyBundle.load(bundle).act(obs).shape == (1, 2)
    assert set(env.scenario_ids) == {s.id for s in EnvSpec(split="test", synth_n=24).scenarios()}
    vec = make_env_for(PolicyBundle.load(bundle), num_envs=3, split="train")
    assert isinstance(vec, AlignADVVectorEnv) and vec.single_observation_space.shape == (112,)
    assert PolicyBundle.load(bundle).act(vec.reset(seed=0)[0]).shape == (3, 2)


def test_a_mismatched_observation_is_one_line_naming_both_shapes(bundle: Path, tmp_path: Path) -> None:
    policy = PolicyBundle.load(bundle)
    with pytest.raises(PolicyBundleError) as info:
        policy.act(np.zeros((4, 161), np.float32))
    text = str(info.value)
    assert "(112,)" in text and "(4, 161)" in text and "make_env_for" in text and "\n" not in text
    assert str(bundle) in text and "'cat'" in text
    wrong = make_bundle(tmp_path / "wrong", env_spec={"observation": "scenarioenv", "synth_n": 24})  # 112 weights
    with pytest.raises(PolicyBundleError, match=r"takes observations of shape \(112,\).* gives \(161,\)"):
        make_env_for(wrong)
    with pytest.raises(PolicyBundleError, match=r"\(112,\).*observation preset 'scenarioenv' gives \(161,\)"):
        evaluate_policy(policy, EnvSpec(split="test", synth_n=24).scenarios()[:1], observation="scenarioenv")


@pytest.fixture(scope="module")
def splitless(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "real"
    scenarios = [make_scenario(scenario_id=f"r{i}", sdc_speed=6.0 + i) for i in range(3)]
    write_dataset(out, scenarios, name="real")  # like `alignadv data import`: no splits
    return out


def test_evaluate_a_dataset_without_splits_evaluates_all_of_it(
    bundle: Path, splitless: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("ALIGNADV_RUNS_DIR", str(tmp_path / "runs"))
    args = ["evaluate", str(bundle), "--dataset-dir", str(splitless), "--no-track", "--json"]
    default = run(monkeypatch, capsys, *args)
    assert default.code == 0, default.stderr
    doc = json.loads(default.stdout)
    assert doc["split"] == "all" and [r["id"] for r in doc["rows"]] == ["r0", "r1", "r2"]
    explicit = json.loads(run(monkeypatch, capsys, *args, "--split", "all").stdout)
    assert explicit["rows"] == doc["rows"]
    wrong = run(monkeypatch, capsys, *args, "--split", "test")
    wrong.one_line_error("split 'test' is not in", "--split all")


def test_evaluate_writes_report_and_gifs_to_a_folder_per_bundle(
    bundle: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from alignadv.cli.rl import eval_dir_name

    monkeypatch.setenv("ALIGNADV_RUNS_DIR", str(tmp_path / "runs"))
    other = make_bundle(tmp_path / "e2" / "bundle")
    assert eval_dir_name(bundle) != eval_dir_name(other) and eval_dir_name(other).startswith("e2-")
    done = run(monkeypatch, capsys, "evaluate", str(other), "--gif", "1", "--no-track", "--json")
    doc = json.loads(done.stdout)
    out = tmp_path / "runs" / "eval" / eval_dir_name(other)
    assert doc["out"] == str(out) and doc["split"] == "test" and (out / "report.json").is_file()
    assert [Path(p).parent for p in doc["gifs"]] == [out] and Path(doc["gifs"][0]).read_bytes()[:3] == b"GIF"
    assert json.loads((out / "report.json").read_text())["rows"] == doc["rows"]
