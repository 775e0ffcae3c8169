"""Rough edges of the command line: --version, flags shown as flags, render/expert views and captions,
`data compare` writing under runs/ unless told otherwise."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from alignadv.cli import app, version_text
from alignadv.cli.expert import gif_caption
from alignadv.scenario.dataset import write_dataset
from alignadv.settings import REPO_ROOT
from tests.unit.cli.runner import run
from tests.unit.scenario.builders import AgentSpec, make_scenario


def _commands(group: object = app, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    """Every command path of the app (`train`, `data import`, ...)."""
    import typer.main

    click_group = typer.main.get_command(group)  # type: ignore[arg-type]
    out = []
    for name, cmd in getattr(click_group, "commands", {}).items():
        sub = getattr(cmd, "commands", None)
        out.extend([(*prefix, name, n) for n in sub] if sub else [(*prefix, name)])
    return out


def test_version(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    done = run(monkeypatch, capsys, "--version")
    assert done.code == 0 and done.stdout.strip() == version_text() and version_text().startswith("alignadv 0.")


def test_help_shows_flags_as_flags_everywhere(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    commands = _commands()
    assert ("train",) in commands and ("data", "import") in commands and ("publish",) in commands
    for path in [(), *commands]:
        monkeypatch.setenv("COLUMNS", "160")
        done = run(monkeypatch, capsys, *path, "--help")
        assert done.code == 0 and "--help" in done.stdout, path
        assert "<bool>" not in done.stdout, f"alignadv {' '.join(path)} --help shows <bool>"
    train = run(monkeypatch, capsys, "train", "--help").stdout
    assert "--resume" in train and "--publish" in train and "--set" in train and "--print-config" in train


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    lead = AgentSpec(position=(30.0, 0.0), velocity=(9.0, 0.0))
    write_dataset(tmp_path / "ds", [make_scenario([lead], scenario_id="s0", num_frames=40)], name="tiny")
    return tmp_path / "ds"


def test_render_view_and_size(dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                              capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    args = ["render", str(dataset), "--gif", "--out", str(tmp_path / "o"), "--json"]
    doc = json.loads(run(monkeypatch, capsys, *args).stdout)
    assert doc["view"] == "follow" and doc["size_m"] == 80.0 and Image.open(doc["gif"]).n_frames == 20
    full = json.loads(run(monkeypatch, capsys, *args, "--view", "full").stdout)
    assert full["view"] == "full" and full["size_m"] is None
    run(monkeypatch, capsys, *args, "--view", "zoom").one_line_error("unknown view 'zoom' (views: follow, full)")
    run(monkeypatch, capsys, *args, "--size", "5").one_line_error("window side 5.0 m outside")


def test_expert_gif_captions_say_what_they_show() -> None:
    log = gif_caption(0, "veh_7", False, 0.96, True)
    assert log == (
        "rule expert rollout · candidate 0 (the logged future) · adversary veh_7 · "
        "verdict: solvable (RC 0.96, no collision)"
    )
    bad = gif_caption(3, "veh_7", True, 0.41, False)
    assert "candidate 3 (perturbed future)" in bad and "not solvable (RC 0.41, collision)" in bad
    assert "no adversary (no vehicle valid at the current frame)" in gif_caption(0, None, False, 1.0, True)


@pytest.mark.slow
def test_expert_eval_gif_names_the_adversary(dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    out = tmp_path / "gifs"
    args = ["expert", "eval", str(dataset), "--rule-only", "--candidates", "2", "--gif", "--gif-candidate", "1"]
    done = run(monkeypatch, capsys, *args, "--out", str(out), "--json")
    assert done.code == 0, done.stderr
    doc = json.loads(done.stdout)
    assert [Path(p).name for p in doc["gifs"]] == ["s0.candidate1.expert.gif"] and Image.open(
        doc["gifs"][0]
    ).n_frames > 20
    bad = run(monkeypatch, capsys, *args[:-2], "--gif-candidate", "5", "--out", str(out))
    assert bad.code == 2 and "--gif-candidate" in bad.stderr


def test_data_compare_writes_under_runs_by_default(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                   capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    synth = tmp_path / "synth"
    write_dataset(synth, [make_scenario(scenario_id=f"s{i}", sdc_speed=6.0 + i) for i in range(3)], name="synth")
    monkeypatch.setenv("ALIGNADV_RUNS_DIR", str(tmp_path / "runs"))
    done = run(monkeypatch, capsys, "data", "compare", str(synth), str(synth), "--real-source", "synthetic", "--json")
    assert done.code == 0, done.stderr
    files = json.loads(done.stdout)["files"]
    assert {Path(p).parent for p in files.values()} == {tmp_path / "runs" / "data" / "compare"}


def test_the_module_entry_point_is_the_same_app() -> None:
    done = subprocess.run([sys.executable, "-m", "alignadv.cli.rl", "--version"], capture_output=True, text=True,
                          timeout=120, cwd=REPO_ROOT)  # fmt: skip
    assert done.returncode == 0 and done.stdout.strip() == version_text()
