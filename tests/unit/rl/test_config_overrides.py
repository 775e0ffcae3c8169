"""`alignadv train --set SECTION.KEY=VALUE` (typed, validated by the job schema) and `--print-config`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from alignadv.errors import ConfigError
from alignadv.rl.config_schema import parse_override
from alignadv.rl.job import JobConfig
from alignadv.settings import REPO_ROOT
from tests.unit.cli.runner import run

EXAMPLE = REPO_ROOT / "configs" / "td3_log_replay.yaml"


@pytest.mark.parametrize(
    ("item", "expected"),
    [
        ("td3.batch_size=64", ("td3", "batch_size", 64)),
        ("td3.actor_lr=3e-4", ("td3", "actor_lr", 3e-4)),  # YAML 1.1 reads 3e-4 as text: taken as a number
        ("td3.gamma=0.9", ("td3", "gamma", 0.9)),
        ("td3.actor_hiddens=[64, 32]", ("td3", "actor_hiddens", [64, 32])),
        ("env.observation=scenarioenv", ("env", "observation", "scenarioenv")),
        ("env.split=null", ("env", "split", None)),
        ("job.run_dir=runs/a=b", ("job", "run_dir", "runs/a=b")),
    ],
)
def test_values_are_read_as_yaml_scalars(item: str, expected: tuple[str, str, object]) -> None:
    assert parse_override(item) == expected


def test_overrides_are_typed_and_win_over_the_file() -> None:
    job = JobConfig.load(EXAMPLE, ["td3.batch_size=64", "td3.actor_hiddens=[64, 64]", "env.num_envs=2", "td3.seed=3"])
    assert job.td3.batch_size == 64 and job.td3.actor_hiddens == (64, 64) and job.num_envs == 2 and job.td3.seed == 3
    assert JobConfig.load(EXAMPLE, ["td3.seed=3", "td3.seed=4"]).td3.seed == 4  # the last one wins
    assert JobConfig.load(EXAMPLE, ["td3.seed=3"], seed=9).td3.seed == 9  # --seed wins over --set


@pytest.mark.parametrize(
    ("item", "message"),
    [
        ("td3.batch_sz=64", "--set td3.batch_sz=64: unknown key 'td3.batch_sz' (keys: actor_hiddens,"),
        ("td3.batch_size=abc", "--set td3.batch_size=abc: td3.batch_size: Input should be a valid integer (got 'abc')"),
        ("td3.batch_size=0", "--set td3.batch_size=0: td3.batch_size: Input should be greater than or equal to 1"),
        ("td3.gamma=1.5", "--set td3.gamma=1.5: td3.gamma: Input should be less than or equal to 1"),
        ("env.observation=lidar", "--set env.observation=lidar: env.observation: unknown observation preset"),
        ("env.split=validation", "split 'validation' is not in the synthesised default set"),
        ("tdd3.seed=1", "--set tdd3.seed=1: unknown section 'tdd3' (sections: td3, env, job)"),
        ("batch_size=64", "--set batch_size=64: expected SECTION.KEY=VALUE"),
        ("td3.seed", "--set td3.seed: expected SECTION.KEY=VALUE"),
        ("td3.seed={a: 1}", "a value is a scalar or a list, not a mapping"),
        ("td3.actor_hiddens=[64, 64", "--set td3.actor_hiddens=[64, 64: the value is not valid YAML"),
    ],
)
def test_bad_overrides_are_one_line_errors(item: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        JobConfig.load(EXAMPLE, [item])
    assert message in str(info.value) and "\n" not in str(info.value)


def test_a_bad_set_through_the_cli_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    done = run(monkeypatch, capsys, "train", "--config", str(EXAMPLE), "--set", "td3.batch_size=lots")
    done.one_line_error("--set td3.batch_size=lots", "valid integer")
    assert done.code == ConfigError.exit_code


def test_print_config_is_a_config_that_loads_back_to_the_same_job(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--set", "td3.batch_size=64", "--steps", "2000", "--run-dir", str(tmp_path / "r"), "--print-config"]
    done = run(monkeypatch, capsys, "train", "--config", str(EXAMPLE), *args)
    assert done.code == 0 and done.stderr == ""
    assert done.stdout.startswith(f"# the run writes under {tmp_path / 'r'}; writes nothing under job.results_dir")
    saved = tmp_path / "resolved.yaml"
    saved.write_text(done.stdout)
    expected = JobConfig.load(EXAMPLE, ["td3.batch_size=64"], steps=2000, run_dir=tmp_path / "r")
    assert JobConfig.load(saved) == expected and yaml.safe_load(done.stdout)["td3"]["batch_size"] == 64
    assert not (tmp_path / "r").exists()  # nothing ran, nothing was written

    published = run(monkeypatch, capsys, "train", "--config", str(EXAMPLE), "--publish", "--print-config", "--json")
    doc = json.loads(published.stdout)  # exactly one JSON document
    assert doc["publish"] is True and doc["config"]["job"]["results_dir"] == "results/rl/log_replay"
    assert set(doc["config"]) == {"td3", "env", "job"}
