"""`alignadv data synth` / `compare`: JSON output, manifest splits, determinism, one-line errors."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from alignadv import cli
from alignadv.scenario.dataset import read_manifest
from alignadv.scenario.synth.splits import split_sizes


def _main(monkeypatch: pytest.MonkeyPatch, *args: str) -> int:
    monkeypatch.setattr(sys, "argv", ["alignadv", *args])
    try:
        cli.main()
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


@pytest.fixture(scope="module")
def synth_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synth") / "ds"
    monkeypatch = pytest.MonkeyPatch()
    code = _main(
        monkeypatch, "data", "synth", "--n", "12", "--seed", "5", "--workers", "1", "--out", str(out), "--json"
    )
    monkeypatch.undo()
    assert code == 0
    return out


def test_synth_json_and_manifest(
    synth_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    manifest = read_manifest(synth_dir)
    assert len(manifest.entries) == 12 and {e.source for e in manifest.entries} == {"synthetic"}
    assert {len(v) for v in manifest.splits.values()} == {10, 2} and sorted(manifest.splits) == ["test", "train"]
    assert set(manifest.splits["train"]) | set(manifest.splits["test"]) == set(manifest.ids)
    report = manifest.report
    assert report["quality"]["num_ok"] == 12 and report["config"]["seed"] == 5
    assert report["interaction"]["pct_vehicle_near_path"] >= 80.0
    assert all(e.road_family != "real" for e in manifest.entries)
    again = synth_dir.parent / "again"
    assert (
        _main(monkeypatch, "data", "synth", "--n", "12", "--seed", "5", "--workers", "2", "--out", str(again), "--json")
        == 0
    )
    doc = json.loads(capsys.readouterr().out)  # exactly one JSON document
    assert doc["content_hash"] == manifest.content_hash  # same seed, same data (and worker count irrelevant)


def test_paper_split_for_480() -> None:
    assert split_sizes(480) == (382, 98)


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [
        (["--n", "0"], 2, "--n"),
        (["--n", "10", "--train", "3", "--test", "3"], 8, "must equal n"),
        (["--n", "10", "--families", "roundabout=1"], 8, "unknown road families"),
        (["--n", "10", "--families", "straight=x"], 2, "not a number"),
        (["--n", "10", "--test-fraction", "0.2", "--test", "2"], 8, "not both"),
    ],
)
def test_bad_synth_arguments(args: list[str], code: int, text: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                             capsys: pytest.CaptureFixture[str]) -> None:  # fmt: skip
    assert _main(monkeypatch, "data", "synth", *args, "--out", str(tmp_path / "x")) == code
    err = capsys.readouterr().err
    assert text in err
    if code != 2:  # project errors are exactly one line
        assert err.strip().count("\n") == 0 and err.startswith("error: ")


def test_refuses_a_non_empty_folder(
    synth_dir: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _main(monkeypatch, "data", "synth", "--n", "2", "--out", str(synth_dir)) == 6
    assert "not empty" in capsys.readouterr().err


def test_compare_writes_the_report(
    synth_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "res"
    args = [
        "data",
        "compare",
        str(synth_dir),
        str(synth_dir),
        "--real-source",
        "synthetic",
        "--out",
        str(out),
        "--json",
    ]
    assert _main(monkeypatch, *args) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["features"]["speed"]["w1"] == 0.0 and doc["quality"]["real"]["num_ok"] == 12
    assert {p.name for p in out.iterdir()} == {"realism.json", "realism.md", "realism_histograms.png"}


def test_compare_errors_are_one_line(
    synth_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert _main(monkeypatch, "data", "compare", str(synth_dir), str(tmp_path / "nope"), "--out", str(tmp_path)) == 6
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "no manifest.json" in err and "\n" not in err
    assert _main(monkeypatch, "data", "compare", str(synth_dir), str(synth_dir), "--out", str(tmp_path)) == 6
    assert "no scenario with source 'waymo'" in capsys.readouterr().err


def test_map_stats_writes_the_report_and_grades_a_set_against_itself(
    synth_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "maps"
    assert _main(monkeypatch, "data", "map-stats", str(synth_dir), str(synth_dir), "--out", str(out), "--json") == 0
    doc = json.loads(capsys.readouterr().out)
    assert {Path(p).name for p in doc["files"].values()} == {"map_stats.json", "map_stats.md", "map_stats.png"}
    assert json.loads((out / "map_stats.json").read_text())["statistics"] == doc["statistics"]
    rows = doc["statistics"]
    assert rows["lane_count"]["w1_trimmed"] == 0.0 and rows["route_turn_30m"]["grade"] == "close"  # identical sets
    assert doc["scenarios"]["synthetic"] == doc["scenarios"]["real"] == len(doc["real_per_scenario"])
    assert _main(monkeypatch, "data", "map-stats", str(synth_dir), str(tmp_path / "nope")) == 6
    assert "no manifest.json" in capsys.readouterr().err
