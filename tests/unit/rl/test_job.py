"""Job configs: the example config is CAT's TD3 setup; YAML and TOML map onto the same JobConfig; CLI overrides."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from alignadv.rl.config import TD3Hyperparams
from alignadv.rl.curve import Curve
from alignadv.rl.job import JobConfig
from alignadv.settings import REPO_ROOT

EXAMPLE = REPO_ROOT / "configs" / "td3_log_replay.yaml"


def test_the_example_config_is_cats_td3_on_the_synthesised_train_split() -> None:
    job = JobConfig.load(EXAMPLE)
    assert job.td3 == TD3Hyperparams(total_steps=100_000)  # every other value is CAT's default
    assert (job.env.split, job.env.synth_n, job.env.observation, job.eval_split) == ("train", 480, "cat", "test")
    assert job.td3.eval_every_steps == 25_000 and job.td3.warmup_steps == 10_000


def test_toml_and_overrides(tmp_path: Path) -> None:
    path = tmp_path / "job.toml"
    path.write_text(
        '[td3]\nactor_hiddens = [64, 64]\nseed = 3\n[env]\nnum_envs = 2\nsplit = "train"\n[job]\nrefill_steps = 7\n'
    )
    job = JobConfig.load(path, steps=1234, seed=5, run_dir=tmp_path / "r")
    assert job.td3.actor_hiddens == (64, 64) and job.td3.total_steps == 1234 and job.td3.seed == 5
    assert (job.num_envs, job.refill_steps, job.run_dir) == (2, 7, str(tmp_path / "r"))
    assert job.to_dict()["td3"]["actor_hiddens"] == [64, 64]


def test_curve_resume_drops_rows_past_the_resume_step(tmp_path: Path) -> None:
    curve = Curve({"a": 1})
    for step in (0, 1000, 2000):
        curve.add_eval({"env_steps": step, "crash_rate": 0.5, "rc": 0.5, "success_rate": 0.1, "reward": 1.0})
        curve.add_train({"env_steps": step, "critic_loss": None})
    written = curve.save(tmp_path, latest_rows=[{"id": "x"}])
    assert {p.name for p in written} == {"curve.json", "curve.png", "eval_latest.json"}
    again = Curve.resume(tmp_path, upto=1000, config={})
    assert [r["env_steps"] for r in again.evals] == [0, 1000] and len(again.train) == 2
    assert Curve.resume(tmp_path, upto=0, config={}).evals == []
    assert dataclasses.asdict(again)["config"] == {}
