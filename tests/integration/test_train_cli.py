"""A tiny real TD3 job through the CLI (subprocesses, real Ray, real MLflow store under runs/mlruns).

~2 k env steps with a 500-step warm-up on a 24-scenario synthesised set, evaluated every 1 k steps;
then `--resume` to 3 k reaches exactly 3 k steps (full checkpoint in the run dir); then the resume
point alone (checkpoints deleted) resumes to 4 k with the documented re-fill; then
`evaluate` scores the exported bundle without Ray. Budget: < ~90 s on 2 shared cores.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

CONFIG = """
td3: {actor_hiddens: [64, 64], critic_hiddens: [64, 64], batch_size: 64, warmup_steps: 500,
      buffer_size: 20000, eval_every_steps: 1000, total_steps: 4000, seed: 1}
env: {observation: cat, split: train, synth_n: 24, synth_seed: 0, num_envs: 1, eval_split: test}
job: {run_dir: run, results_dir: results, checkpoint_every_steps: 1000, refill_steps: 300}
"""


def cli(tmp: Path, *args: str) -> dict[str, Any]:
    env = {"ALIGNADV_RUNS_DIR": str(tmp / "runs"), "CI": "1", "PATH": "/usr/bin:/bin"}
    done = subprocess.run(
        [sys.executable, "-m", "alignadv.cli.rl", *args, "--json"],
        capture_output=True, text=True, timeout=180, env=env, cwd=tmp,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


@pytest.mark.slow
def test_train_resume_evaluate(tmp_path: Path) -> None:
    run, results = tmp_path / "run", tmp_path / "results"
    config = tmp_path / "job.yaml"
    config.write_text(CONFIG)  # relative run/results dirs: resolved against the working directory

    first = cli(tmp_path, "train", "--config", str(config), "--steps", "2000")
    assert first["env_steps"] == 2000 and first["source"] == "fresh"
    assert first["tracking_uri"].startswith("sqlite:///") and (tmp_path / "runs" / "mlruns").is_dir()

    second = cli(tmp_path, "train", "--config", str(config), "--steps", "3000", "--resume")
    assert second["env_steps"] == 3000 and second["source"].startswith("checkpoint:")
    assert second["mlflow_run_id"] == first["mlflow_run_id"]  # one MLflow run per job

    shutil.rmtree(run / "checkpoints")  # a new session: only the committed resume point is left
    third = cli(tmp_path, "train", "--config", str(config), "--resume")
    assert third["env_steps"] == 4000 and third["source"].startswith("resume_point:")
    curve = json.loads((results / "curve.json").read_text())
    assert [e["env_steps"] for e in curve["evals"]] == [0, 1000, 2000, 3000, 4000]

    report = cli(tmp_path, "evaluate", str(run / "bundle"), "--split", "test", "--gif", "1")
    assert report["env_steps"] == 4000 and report["summary"]["num_scenarios"] == len(report["rows"]) == 5
    assert set(report["summary"]) >= {"crash_rate", "rc", "reward", "cost", "success_rate"}
    assert len(report["gifs"]) == 1 and Path(report["gifs"][0]).stat().st_size > 0
