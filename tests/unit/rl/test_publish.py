"""Runs never overwrite recorded results: run-dir checks, publishing (explicit, atomic), job flags."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from alignadv.errors import RunDirError
from alignadv.rl.job import JobConfig, check_run_dir
from alignadv.rl.publish import PUBLISHED, publish_run, recorded_results_dir
from alignadv.settings import REPO_ROOT
from tests.unit.cli.runner import run
from tests.unit.rl.bundles import make_bundle

CONFIGS = sorted((REPO_ROOT / "configs").glob("*.yaml"))


def fake_run(run_dir: Path, results_dir: str | None = "results/x", steps: int = 2000) -> Path:
    """A run folder as `alignadv train` leaves it (curve, latest eval, bundle, resume point, checkpoints)."""
    make_bundle(run_dir / "bundle")
    (run_dir / "curve.json").parent.mkdir(parents=True, exist_ok=True)
    curve = {"config": {"results_dir": results_dir}, "evals": [{"env_steps": steps}], "train": []}
    (run_dir / "curve.json").write_text(json.dumps(curve))
    (run_dir / "curve.png").write_bytes(b"\x89PNG fake")
    (run_dir / "eval_latest.json").write_text(json.dumps({"env_steps": steps, "rows": []}))
    (run_dir / "resume_point").mkdir()
    (run_dir / "resume_point" / "counters.json").write_text(json.dumps({"env_steps": steps}))
    (run_dir / "checkpoints" / "step_0000002000").mkdir(parents=True)
    return run_dir


@pytest.mark.parametrize("config", CONFIGS, ids=[c.name for c in CONFIGS])
def test_the_recorded_configs_only_read_their_results(config: Path, tmp_path: Path) -> None:
    job = JobConfig.load(config, run_dir=tmp_path / "run")
    assert job.results_dir is not None and job.results_dir.startswith("results/")
    assert not job.publish and job.run_dir == str(tmp_path / "run")  # nothing under results/ is written
    assert job.run_dir.startswith(str(tmp_path)) and JobConfig.load(config).run_dir.startswith("runs/")
    assert JobConfig.load(config, publish=True).publish
    target = JobConfig.load(config, results_dir=tmp_path / "pub")
    assert target.publish and target.results_dir == str(tmp_path / "pub")  # --results-dir implies publishing


def test_a_used_run_dir_needs_resume(tmp_path: Path) -> None:
    job = JobConfig(run_dir=str(tmp_path / "run"))
    check_run_dir(job, resume=False)  # absent: fine
    (tmp_path / "run").mkdir()
    check_run_dir(job, resume=False)  # empty: fine
    (tmp_path / "run" / "curve.json").write_text("{}")
    with pytest.raises(RunDirError, match=r"already holds a run \(curve.json\); pass --resume to continue it"):
        check_run_dir(job, resume=False)
    check_run_dir(job, resume=True)
    (tmp_path / "file").write_text("x")
    with pytest.raises(RunDirError, match="is a file"):
        check_run_dir(JobConfig(run_dir=str(tmp_path / "file")), resume=False)


def test_publishing_needs_a_results_dir_that_is_not_the_run_dir(tmp_path: Path) -> None:
    with pytest.raises(RunDirError, match="--publish needs a results folder"):
        check_run_dir(JobConfig(run_dir=str(tmp_path / "r"), publish=True), resume=False)
    same = JobConfig(run_dir=str(tmp_path / "r"), results_dir=str(tmp_path / "r"), publish=True)
    with pytest.raises(RunDirError, match="is the run dir itself"):
        check_run_dir(same, resume=False)


def test_publish_copies_the_recorded_items_and_leaves_the_rest(tmp_path: Path) -> None:
    run_dir, results = fake_run(tmp_path / "run"), tmp_path / "results"
    results.mkdir()
    (results / "README.md").write_text("notes\n")
    (results / "resume_point").mkdir()
    (results / "resume_point" / "stale.txt").write_text("old")  # a folder is replaced whole
    written = publish_run(run_dir, results)
    assert sorted(p.name for p in written) == sorted(PUBLISHED)
    assert {p.name for p in results.iterdir()} == {*PUBLISHED, "README.md"}  # no checkpoints, no temporaries
    assert (results / "README.md").read_text() == "notes\n"
    assert not (results / "resume_point" / "stale.txt").exists()
    assert (results / "curve.json").read_bytes() == (run_dir / "curve.json").read_bytes()
    assert (results / "bundle" / "weights.pt").read_bytes() == (run_dir / "bundle" / "weights.pt").read_bytes()


def test_publish_refuses_an_unfinished_run_and_overlapping_folders(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(RunDirError, match="nothing to publish yet"):
        publish_run(tmp_path / "empty", tmp_path / "out")
    assert not (tmp_path / "out").exists()
    run_dir = fake_run(tmp_path / "run")
    with pytest.raises(RunDirError, match="one folder contains the other"):
        publish_run(run_dir, run_dir / "inner")


def test_publish_command(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    run_dir = fake_run(tmp_path / "run", results_dir=str(tmp_path / "recorded"))
    assert recorded_results_dir(run_dir) == str(tmp_path / "recorded")
    done = run(monkeypatch, capsys, "publish", str(run_dir), "--json")
    assert done.code == 0 and json.loads(done.stdout)["results_dir"] == str(tmp_path / "recorded")
    assert (tmp_path / "recorded" / "bundle" / "bundle.json").is_file()
    other = run(monkeypatch, capsys, "publish", str(run_dir), "--to", str(tmp_path / "elsewhere"))
    assert other.code == 0 and len(other.stdout.splitlines()) == len(PUBLISHED)
    orphan = fake_run(tmp_path / "orphan", results_dir=None)
    run(monkeypatch, capsys, "publish", str(orphan)).one_line_error("names no job.results_dir; pass --to DIR")
    run(monkeypatch, capsys, "publish", str(tmp_path / "missing")).one_line_error("no such run folder")


def test_train_refuses_a_used_run_dir_in_one_line_before_ray(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    run_dir = fake_run(tmp_path / "run")
    config = REPO_ROOT / "configs" / "td3_log_replay.yaml"
    done = run(monkeypatch, capsys, "train", "--config", str(config), "--run-dir", str(run_dir))
    line = done.one_line_error(f"{run_dir} already holds a run", "pass --resume", "--run-dir")
    assert done.code == RunDirError.exit_code and line.count("\n") == 0
    assert "ray" not in sys.modules or not sys.modules["ray"].is_initialized()  # refused before Ray started
