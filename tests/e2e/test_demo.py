"""`make demo` end to end: `python -m alignadv.demo` in a fresh interpreter, its outputs checked.

Run from a temporary working directory with `ALIGNADV_RUNS_DIR` there, so the demo is shown to
write nothing into the repository. Once on the synthesised fallback (no real data: the demo must say
so and still finish), once on the real ScenarioNet files where they are present.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from alignadv.scenario.dataset import load_dataset, read_manifest

SYNTH_IDS = ["syn-s0-00000-intersection", "syn-s0-00001-t_junction", "syn-s0-00002-straight", "syn-s0-00003-curved"]


def _demo(tmp_path: Path, scenarionet_dir: Path, *args: str) -> subprocess.CompletedProcess[str]:
    env = os.environ | {
        "ALIGNADV_SCENARIONET_DIR": str(scenarionet_dir),
        "ALIGNADV_RUNS_DIR": str(tmp_path / "runs"),
        "CI": "true",
        "COLUMNS": "400",  # rich wraps its console at the terminal width: keep each message on one line
    }
    out = subprocess.run(
        [sys.executable, "-m", "alignadv.demo", *args],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert out.returncode == 0, f"demo exited {out.returncode}: {out.stderr[-2000:]}"
    return out


def _check_renders(render: Path, ids: list[str], gif_id: str) -> None:
    assert sorted(p.name for p in render.glob("*.png")) == sorted(f"{i}.png" for i in ids)
    for i in ids:
        with Image.open(render / f"{i}.png") as png:
            assert png.format == "PNG" and min(png.size) >= 400, i
    assert [p.name for p in render.glob("*.gif")] == [f"{gif_id}.gif"]
    with Image.open(render / f"{gif_id}.gif") as gif:
        assert gif.n_frames > 10


def _check_closed_loop(folder: Path, stderr: str) -> None:
    """The closed loop ran through the real services: its summary, every service's log, an MLflow store."""
    m = re.search(r"closed loop:\s+(\d+) env steps, (\d+) episodes \((\d+) on adversarial variants\)", stderr)
    assert m and int(m[1]) >= 1500 and int(m[2]) >= 1, stderr[-2000:]
    m = re.search(r"variants generated (\d+), evicted (\d+), weight versions (\d+)", stderr)
    assert m and int(m[1]) >= 1 and int(m[3]) >= 1, stderr[-2000:]
    logs = {p.stem for p in (folder / "logs").glob("*.log")}
    assert {"redis", "mlflow", "evaluator-0", "evaluator-1", "generator", "predictor", "coordinator", "learner"} <= logs
    assert (folder / "mlflow" / "mlflow.db").is_file() and f"MLFLOW_STORE={folder / 'mlflow'}" in stderr


def _check_generation(folder: Path, stderr: str, ids: set[str]) -> None:
    """The recorded generator perturbed up to 3 scenarios: one PNG each, each named in the summary."""
    pngs = sorted(folder.glob("*.png"))
    assert 1 <= len(pngs) <= 3 and {p.stem for p in pngs} <= ids
    assert stderr.count("generated:") == len(pngs) and "make mlflow-ui" in stderr
    for p in pngs:
        with Image.open(p) as png:
            assert png.format == "PNG" and min(png.size) >= 400


def test_demo_on_synthesised_scenarios_when_real_data_is_absent(tmp_path: Path) -> None:
    out = _demo(tmp_path, tmp_path / "no-such-folder", "--synth-n", "4", "--gifs", "1", "--closed-loop-steps", "1500",
                "--closed-loop-every", "500")  # fmt: skip
    assert f"Real ScenarioNet data not found at {tmp_path / 'no-such-folder'}" in out.stderr
    assert "using synthesised scenarios instead" in out.stderr
    demo = tmp_path / "runs" / "demo"
    assert f"dataset:        {demo / 'dataset'}" in out.stderr
    manifest = read_manifest(demo / "dataset")
    assert manifest.name == "demo" and manifest.ids == SYNTH_IDS
    assert [s.id for s in load_dataset(demo / "dataset")] == SYNTH_IDS  # hashes verified on read
    assert all(i in out.stdout for i in SYNTH_IDS), "the summary table lists every scenario"
    _check_renders(demo / "render", SYNTH_IDS, gif_id=SYNTH_IDS[0])
    _check_generation(demo / "generate", out.stderr, set(SYNTH_IDS))
    _check_closed_loop(demo / "closed_loop", out.stderr)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["runs"], "the demo wrote outside its runs dir"


@pytest.mark.realdata
def test_demo_on_the_real_scenarios(tmp_path: Path, real_data_dir: Path, real_files: list[Path]) -> None:
    out = _demo(tmp_path, real_data_dir, "--gifs", "1", "--closed-loop-steps", "0")  # the loop: the test above
    assert f"data used:      real ScenarioNet scenarios from {real_data_dir}" in out.stderr
    demo = tmp_path / "runs" / "demo"
    ids = read_manifest(demo / "dataset").ids
    assert len(ids) == len(real_files) and len(set(ids)) == len(ids)
    _check_renders(demo / "render", ids, gif_id=ids[0])
    _check_generation(demo / "generate", out.stderr, set(ids))
