"""A tiny real TD3 job through the CLI (subprocesses, real Ray, real MLflow store under runs/mlruns).

~2 k env steps with a 500-step warm-up on a 24-scenario synthesised set, evaluated every 1 k steps,
published (`--publish`) to the job's results folder; then `--resume` to 3 k reaches exactly 3 k
steps (full checkpoint in the run dir) and leaves the recorded results alone; then, in a "new
session" without the run dir, the recorded resume point alone resumes to 4 k with the documented
re-fill, still without writing to the results folder; then `evaluate` scores the exported bundle
without Ray (GIFs and report in a folder of its own, an MLflow run). Budget: < ~120 s on 2 shared cores.
"""

from __future__ import annotations

import hashlib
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


def run_cli(tmp: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = {"ALIGNADV_RUNS_DIR": str(tmp / "runs"), "CI": "1", "PATH": "/usr/bin:/bin"}
    return subprocess.run(
        [sys.executable, "-m", "alignadv", *args], capture_output=True, text=True, timeout=180, env=env, cwd=tmp
    )


def cli(tmp: Path, *args: str) -> dict[str, Any]:
    done = run_cli(tmp, *args, "--json")
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)  # stdout is exactly one JSON document


def digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*"))
            if p.is_file()}  # fmt: skip


@pytest.mark.slow
def test_train_resume_evaluate(tmp_path: Path) -> None:
    run, results = tmp_path / "run", tmp_path / "results"
    config = tmp_path / "job.yaml"
    config.write_text(CONFIG)  # relative run/results dirs: resolved against the working directory

    first = cli(tmp_path, "train", "--config", str(config), "--steps", "2000", "--publish")
    assert first["env_steps"] == 2000 and first["source"] == "fresh" and first["published_to"] == str(results)
    assert first["tracking_uri"].startswith("sqlite:///") and (tmp_path / "runs" / "mlruns").is_dir()
    assert {p.name for p in results.iterdir()} == {
        "curve.json",
        "curve.png",
        "eval_latest.json",
        "bundle",
        "resume_point",
    }
    recorded = digest(results)
    assert (run / "train.log").stat().st_size > 0  # RLlib's and MLflow's chatter went to the log file

    second = cli(tmp_path, "train", "--config", str(config), "--steps", "3000", "--resume")
    assert second["env_steps"] == 3000 and second["source"].startswith("checkpoint:")
    assert second["mlflow_run_id"] == first["mlflow_run_id"]  # one MLflow run per job
    assert second["published_to"] is None and digest(results) == recorded  # without --publish: results untouched

    shutil.rmtree(run)  # a new session: only the recorded resume point is left
    third = cli(tmp_path, "train", "--config", str(config), "--resume")
    assert third["env_steps"] == 4000 and third["source"].startswith(f"resume_point:{results}")
    assert digest(results) == recorded  # read, never written
    curve = json.loads((run / "curve.json").read_text())
    assert [e["env_steps"] for e in curve["evals"]] == [0, 1000, 2000, 3000, 4000]  # continues the recorded curve
    assert all(r.get("train_rc") is not None for r in curve["train"] if r["env_steps"] > 1000)

    again = run_cli(tmp_path, "train", "--config", str(config))  # reusing the run dir without --resume
    assert again.returncode == 13 and again.stdout == "" and "Traceback" not in again.stderr
    assert again.stderr.strip().splitlines() == [again.stderr.strip()] and "pass --resume" in again.stderr

    report = cli(tmp_path, "evaluate", str(run / "bundle"), "--split", "test", "--gif", "1")
    assert report["env_steps"] == 4000 and report["summary"]["num_scenarios"] == len(report["rows"]) == 5
    assert set(report["summary"]) >= {"crash_rate", "rc", "reward", "cost", "success_rate"}
    out = Path(report["out"])
    assert out.parent == tmp_path / "runs" / "eval" and out.name.startswith("run-")  # a folder per bundle
    assert len(report["gifs"]) == 1 and Path(report["gifs"][0]).parent == out and (out / "report.json").is_file()
    assert len(report["mlflow_run_id"]) == 32
