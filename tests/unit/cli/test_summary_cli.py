"""`alignadv data summary`: a rich table and totals, or exactly one JSON document."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import pytest
from rich.console import Console

from alignadv import cli
from alignadv.cli.data_summary import print_summary
from alignadv.errors import DatasetError
from alignadv.scenario.dataset import write_dataset
from tests.unit.scenario.builders import AgentSpec, make_scenario


def _main(monkeypatch: pytest.MonkeyPatch, *args: str) -> int:
    monkeypatch.setattr(sys, "argv", ["alignadv", *args])
    try:
        cli.main()
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    near = make_scenario(scenario_id="near", metadata={"road_family": "straight"})
    far = make_scenario([AgentSpec(position=(0.0, 60.0))], scenario_id="far", metadata={"road_family": "straight"})
    crossing = make_scenario(
        [AgentSpec(position=(40.0, -10.0), velocity=(0.0, 5.0))],
        scenario_id="cross",
        metadata={"road_family": "junction"},
        objects_of_interest=(1,),
    )
    write_dataset(tmp_path / "ds", [near, far, crossing], name="tiny")
    return tmp_path / "ds"


def test_summary_table(monkeypatch, capsys, dataset: Path) -> None:  # type: ignore[no-untyped-def]
    assert _main(monkeypatch, "data", "summary", str(dataset)) == 0
    out = capsys.readouterr().out
    for text in ("tiny", "near", "far", "cross", "totals", "straight 2", "junction 1", "66.7 %"):
        assert text in out, text
    assert "a1 *" in out  # the candidate of "cross" came from objects_of_interest


def test_summary_json_is_one_document(monkeypatch, capsys, dataset: Path) -> None:  # type: ignore[no-untyped-def]
    assert _main(monkeypatch, "data", "summary", str(dataset), "--json") == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)  # raises if anything else was printed on stdout
    assert doc["name"] == "tiny" and [r["scenario_id"] for r in doc["scenarios"]] == ["near", "far", "cross"]
    assert doc["totals"]["num_scenarios"] == 3
    assert doc["totals"]["road_families"] == {"junction": 1, "straight": 2}
    assert doc["totals"]["pct_vehicle_near_path"] == pytest.approx(200 / 3)
    far = doc["scenarios"][1]
    assert far["vehicles_near_path"] == 0 and far["adversary_path_distance_m"] == pytest.approx(60.0)


def test_summary_bad_dir_is_one_line(monkeypatch, capsys, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    code = _main(monkeypatch, "data", "summary", str(tmp_path / "missing"), "--json")
    captured = capsys.readouterr()
    assert code == DatasetError.exit_code and captured.out == ""
    assert captured.err.startswith("error: ") and captured.err.strip().count("\n") == 0


@pytest.mark.realdata
def test_summary_of_real_scenarios(monkeypatch, capsys, real_files: list, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from alignadv.scenario.dataset import load_scenario

    write_dataset(tmp_path / "real", [load_scenario(p) for p in real_files], name="real")
    assert _main(monkeypatch, "data", "summary", str(tmp_path / "real"), "--json") == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["totals"]["num_scenarios"] == len(real_files)
    assert doc["totals"]["road_families"] == {"real": len(real_files)}


def test_print_summary_for_library_callers(dataset: Path) -> None:
    buffer = io.StringIO()
    doc = print_summary(dataset, console=Console(file=buffer, width=200))
    assert doc["totals"]["num_scenarios"] == 3 and doc["scenarios"][0].scenario_id == "near"
    assert "totals" in buffer.getvalue() and "cross" in buffer.getvalue()
