"""Issue 11, case 7 (training input): job configs are validated strictly, before Ray starts, in one line."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from alignadv.errors import ConfigError
from alignadv.rl import config_schema
from alignadv.rl.config import TD3Hyperparams
from alignadv.rl.env_adapter import EnvSpec
from alignadv.rl.job import JobConfig
from alignadv.scenario.dataset import write_dataset
from alignadv.settings import REPO_ROOT
from tests.unit.cli.runner import run
from tests.unit.scenario.builders import make_scenario


def config(tmp_path: Path, text: str, name: str = "job.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("tdd3:\n  total_steps: 5\n", "unknown section 'tdd3' (sections: td3, env, job)"),
        ("td3:\n  total_steps: many\n", "td3.total_steps: Input should be a valid integer (got 'many')"),
        ("td3:\n  totl_steps: 5\n", "unknown key 'td3.totl_steps'"),
        ("td3:\n  total_steps: 1.5e5\n", "td3.total_steps: Input should be a valid integer"),
        ("td3:\n  gamma: '0.99'\n", "td3.gamma: Input should be a valid number"),
        ("td3:\n  gamma: 1.5\n", "td3.gamma: Input should be less than or equal to 1"),
        ("td3:\n  batch_size: 0\n", "td3.batch_size: Input should be greater than or equal to 1"),
        ("td3:\n  actor_hiddens: [256, -1]\n", "td3.actor_hiddens.1"),
        ("td3:\n  actor_lr: .nan\n", "td3.actor_lr: Input should be a finite number"),
        ("td3:\n  total_steps: null\n", "td3.total_steps: Input should be a valid integer (got None)"),
        ("env:\n  observation: lidar\n", "unknown observation preset"),
        ("env:\n  num_envs: true\n", "env.num_envs: Input should be a valid integer"),
        ("job: [1, 2]\n", "job: Input should be a valid dictionary"),
        ("td3: [1, 2\n", "job.yaml:2: not valid YAML"),
        ("- 1\n- 2\n", "expected sections td3, env, job at the top level, got a list"),
        ("a: &x [1]\nb: *x\n", "YAML aliases"),
        ("env:\n  split: validation\n", "split 'validation' is not in the synthesised default set"),
    ],
)
def test_bad_configs_are_one_line_config_errors(tmp_path: Path, text: str, message: str) -> None:
    path = config(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        JobConfig.load(path)
    assert message in str(info.value) and str(path) in str(info.value) and "\n" not in str(info.value)


def test_files_that_are_not_configs(tmp_path: Path) -> None:
    (tmp_path / "dir.yaml").mkdir()
    for path, message in ((tmp_path / "dir.yaml", "is a folder"), (tmp_path / "none.yaml", "no such config file"),
                          (config(tmp_path, "{}", "job.json"), "unknown config type '.json'"),
                          (config(tmp_path, "[td3\n", "job.toml"), "not valid TOML")):  # fmt: skip
        with pytest.raises(ConfigError, match=message):
            JobConfig.load(path)


def test_the_dataset_a_config_names_is_checked_before_anything_starts(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"env\.dataset_dir: .* is not an AlignADV dataset"):
        JobConfig.load(config(tmp_path, f"env:\n  dataset_dir: {tmp_path / 'missing'}\n"))
    write_dataset(tmp_path / "ds", [make_scenario(scenario_id="a")], name="d", splits={"train": ["a"]})
    text = f"env:\n  dataset_dir: {tmp_path / 'ds'}\n  split: train\n  eval_split: test\n"
    with pytest.raises(ConfigError, match=r"split 'test' is not in .*ds \(splits: train\)"):
        JobConfig.load(config(tmp_path, text))
    job = JobConfig.load(config(tmp_path, text.replace("eval_split: test", "eval_split: train")))
    assert job.env.dataset_dir == str(tmp_path / "ds") and job.eval_split == "train"


def test_left_out_keys_keep_the_dataclass_defaults() -> None:
    job = JobConfig.load(REPO_ROOT / "configs" / "td3_log_replay.yaml")
    assert job.td3 == TD3Hyperparams(total_steps=100_000) and job.env == EnvSpec(observation="cat")
    doc = config_schema.JobDocument.model_validate({"td3": {"seed": 3}})
    assert config_schema.set_fields(doc.td3) == {"seed": 3} and config_schema.set_fields(doc.env) == {}


def test_the_schema_and_the_dataclasses_name_the_same_fields() -> None:
    td3 = {f.name for f in dataclasses.fields(TD3Hyperparams)}
    env = {f.name for f in dataclasses.fields(EnvSpec)} | {"num_envs", "eval_split"}
    job = {f.name for f in dataclasses.fields(JobConfig)} - {"td3", "env", "num_envs", "eval_split", "publish"}
    assert "publish" not in config_schema.JobSection.model_fields  # publishing is a command-line decision only
    assert set(config_schema.TD3Section.model_fields) == td3
    assert set(config_schema.EnvSection.model_fields) == env
    assert set(config_schema.JobSection.model_fields) == job


@pytest.mark.parametrize("text", ["tdd3:\n  total_steps: 5\n", "td3:\n  total_steps: many\n", "td3: [\n"])
def test_train_refuses_before_ray_starts(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path, text: str
) -> None:
    from alignadv.rl import train

    def no_ray(*args: object, **kwargs: object) -> float:
        raise AssertionError("Ray was started")

    monkeypatch.setattr(train, "init_ray", no_ray)
    r = run(monkeypatch, capsys, "train", "--config", str(config(tmp_path, text)))
    assert r.code == ConfigError.exit_code
    r.one_line_error(str(tmp_path / "job.yaml"))
