"""The README as a newcomer runs it (real CLI subprocesses): a short run of a recorded config shows its
progress and leaves results/ byte for byte as committed; real data is imported under runs/ and the
recorded policy evaluated on it (the whole split-less set), also straight from the ScenarioNet folder."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from alignadv.settings import REPO_ROOT

RESULTS = REPO_ROOT / "results"


def digest(folder: Path) -> dict[str, str]:
    files = sorted(p for p in folder.rglob("*") if p.is_file())
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in files}


def alignadv(tmp: Path, *args: str, timeout: int = 300) -> subprocess.CompletedProcess[str]:
    env = {"ALIGNADV_RUNS_DIR": str(tmp / "runs"), "CI": "true", "PATH": "/usr/bin:/bin"}
    return subprocess.run([sys.executable, "-m", "alignadv", *args], capture_output=True, text=True, timeout=timeout,
                          env=env, cwd=REPO_ROOT)  # fmt: skip


@pytest.mark.slow
def test_a_short_run_of_the_recorded_config_shows_progress_and_leaves_results_alone(tmp_path: Path) -> None:
    before = digest(RESULTS)
    run_dir = tmp_path / "x"
    small = ["--set", "env.synth_n=24", "--set", "td3.warmup_steps=500", "--set", "td3.batch_size=64"]
    done = alignadv(tmp_path, "train", "--config", "configs/td3_log_replay.yaml", "--steps", "1000",
                    "--run-dir", str(run_dir), *small)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip() == str(run_dir / "bundle")
    lines = done.stderr.splitlines()
    assert any(line.startswith("eval @ 0: crash") for line in lines) and any(" steps/s, ETA " in x for x in lines)
    assert "new API stack" not in done.stderr and "MLflow database" not in done.stderr  # in the log file instead
    assert "new API stack" in (run_dir / "train.log").read_text()
    assert digest(RESULTS) == before  # the recorded bundle, curve and resume point are untouched
    assert {"curve.json", "bundle", "resume_point", "eval_latest.json"} <= {p.name for p in run_dir.iterdir()}


@pytest.mark.slow
@pytest.mark.realdata
def test_evaluate_the_recorded_policy_on_imported_real_data(real_data_dir: Path, tmp_path: Path) -> None:
    before = digest(RESULTS)
    real = tmp_path / "runs" / "data" / "real"
    imported = alignadv(tmp_path, "data", "import", "--scenarionet", str(real_data_dir), "--out", str(real), "--json")
    assert imported.returncode == 0, imported.stderr[-2000:]
    count = len(json.loads(imported.stdout)["scenarios"])
    bundle = "results/rl/log_replay/bundle"
    done = alignadv(tmp_path, "evaluate", bundle, "--dataset-dir", str(real), "--gif", "1", "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    doc = json.loads(done.stdout)
    assert doc["split"] == "all" and len(doc["rows"]) == count >= 10 and doc["summary"]["num_scenarios"] == count
    assert Path(doc["out"]).parent == tmp_path / "runs" / "eval" and Path(doc["out"]).name.startswith("log_replay-")
    assert len(doc["gifs"]) == 1 and Path(doc["gifs"][0]).stat().st_size > 10_000 and doc["mlflow_run_id"]
    direct = alignadv(tmp_path, "evaluate", bundle, "--dataset-dir", str(real_data_dir), "--no-track", "--json")
    assert direct.returncode == 0, direct.stderr[-2000:]  # the ScenarioNet folder itself: imported into the cache
    assert json.loads(direct.stdout)["rows"] == doc["rows"]
    assert (tmp_path / "runs" / "cache" / "scenarionet").is_dir()
    assert digest(RESULTS) == before
