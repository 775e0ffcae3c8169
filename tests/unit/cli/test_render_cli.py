"""`alignadv render`: PNG/GIF paths printed or as JSON, dataset ids, one-line errors."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from PIL import Image

from alignadv import cli
from alignadv.errors import DatasetError, ScenarioValidationError
from alignadv.scenario.codec import encode_scenario
from alignadv.scenario.dataset import write_dataset
from tests.unit.scenario.builders import make_scenario


def _main(monkeypatch: pytest.MonkeyPatch, *args: str) -> int:
    """Run the console entry point in-process; returns its exit code."""
    monkeypatch.setattr(sys, "argv", ["alignadv", *args])
    try:
        cli.main()
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture
def pb_file(tmp_path: Path) -> Path:
    path = tmp_path / "one.pb"
    path.write_bytes(encode_scenario(make_scenario(scenario_id="one")))
    return path


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    scenarios = [make_scenario(scenario_id=f"s{i}", sdc_speed=5.0 + i) for i in range(3)]
    write_dataset(tmp_path / "ds", scenarios, name="tiny")
    return tmp_path / "ds"


def test_render_pb_prints_the_png_path(monkeypatch, capsys, pb_file: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    assert _main(monkeypatch, "render", str(pb_file), "--out", str(tmp_path / "out")) == 0
    out = capsys.readouterr().out.split()
    assert out == [str(tmp_path / "out" / "one.png")]
    assert Image.open(out[0]).format == "PNG"


def test_render_gif_json(monkeypatch, capsys, pb_file: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code = _main(monkeypatch, "render", str(pb_file), "--gif", "--json", "--frame", "30", "--out", str(tmp_path))
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["scenario_id"] == "one" and doc["frame"] == 30 and doc["adversary_candidate"] == "a1"
    assert Image.open(doc["png"]).size == (880, 880)
    assert Image.open(doc["gif"]).n_frames == 46  # 91 frames, every 2nd


def test_render_dataset_by_id_and_default_first(monkeypatch, capsys, dataset: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    assert _main(monkeypatch, "render", str(dataset), "--id", "s2", "--json", "--out", str(tmp_path / "o")) == 0
    assert json.loads(capsys.readouterr().out)["png"] == str(tmp_path / "o" / "s2.png")
    assert _main(monkeypatch, "render", str(dataset), "--json", "--out", str(tmp_path / "o")) == 0
    assert json.loads(capsys.readouterr().out)["scenario_id"] == "s0"


def test_render_default_out_dir_is_runs_dir(monkeypatch, capsys, pb_file: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.setenv("ALIGNADV_RUNS_DIR", str(tmp_path / "runs"))
    assert _main(monkeypatch, "render", str(pb_file)) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "runs" / "render" / "one.png")


def test_render_missing_file_is_one_line(monkeypatch, capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code = _main(monkeypatch, "render", str(tmp_path / "nope.pb"), "--out", str(tmp_path))
    captured = capsys.readouterr()
    assert code == DatasetError.exit_code != 0
    assert captured.out == ""
    assert captured.err.strip().count("\n") == 0 and captured.err.startswith("error: ") and "nope.pb" in captured.err


def test_render_unknown_id_and_bad_frame(monkeypatch, capsys, dataset: Path, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    assert _main(monkeypatch, "render", str(dataset), "--id", "zzz", "--out", str(tmp_path)) == DatasetError.exit_code
    assert "zzz" in capsys.readouterr().err
    code = _main(monkeypatch, "render", str(dataset), "--frame", "500", "--out", str(tmp_path))
    err = capsys.readouterr().err.strip()
    assert code == ScenarioValidationError.exit_code and err.startswith("error: frame") and "\n" not in err


@pytest.mark.realdata
def test_render_real_pkl(monkeypatch, capsys, real_files: list, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    assert _main(monkeypatch, "render", str(real_files[0]), "--json", "--out", str(tmp_path)) == 0
    doc = json.loads(capsys.readouterr().out)
    assert Path(doc["png"]).is_file() and doc["gif"] is None
