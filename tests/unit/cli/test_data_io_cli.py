"""`alignadv data import` / `data export` through the real entry point (`alignadv.cli.main`)."""

from __future__ import annotations

import json
import os
import pickle
import sys
from pathlib import Path

import pytest

from alignadv import cli
from alignadv.cli.common import EXIT_PARTIAL
from alignadv.scenario.dataset import load_dataset, read_manifest
from alignadv.scenario.scenarionet_export import export_scenarionet
from alignadv.scenario.types import scenario_arrays_equal
from tests.unit.scenario.builders import make_scenario


def run_cli(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run `alignadv ARGS` in-process; returns (exit code, stdout, stderr)."""
    monkeypatch.setattr(sys, "argv", ["alignadv", *args])
    monkeypatch.setenv("CI", "true")  # no progress bars
    with pytest.raises(SystemExit) as info:
        cli.main()
    out, err = capsys.readouterr()
    code = info.value.code
    return (code if isinstance(code, int) else 1), out, err


class _Evil:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (os.system, (f"touch {self.marker}",))


@pytest.fixture
def source_dir(tmp_path: Path) -> Path:
    """Two exported synthetic scenarios (as a plain folder) plus a malicious pickle."""
    src = tmp_path / "src"
    export_scenarionet([make_scenario(scenario_id="cli-a"), make_scenario(scenario_id="cli-b", sdc_speed=6.0)], src)
    for name in ("dataset_summary.pkl", "dataset_mapping.pkl", "alignadv_export.json"):
        (src / name).unlink()  # a plain folder of pickles
    (src / "sd_evil.pkl").write_bytes(pickle.dumps({"id": _Evil(tmp_path / "pwned")}, protocol=4))
    return src


def test_import_json_writes_a_dataset_with_the_report(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], source_dir: Path, tmp_path: Path
) -> None:
    out = tmp_path / "ds"
    code, stdout, stderr = run_cli(
        monkeypatch, capsys, "data", "import", "--scenarionet", str(source_dir), "--out", str(out), "--json"
    )
    assert code == EXIT_PARTIAL  # the malicious file was refused and skipped, the others imported
    assert stderr.strip().splitlines()[-1].startswith("warning: partial import: 1 of 3 file(s) refused")
    doc = json.loads(stdout)  # exactly one JSON document
    assert doc["partial"] is True
    assert [r["id"] for r in doc["scenarios"]] == ["cli-a", "cli-b"]
    assert doc["scenarios"][0]["agents"] == {"veh": 2, "ped": 1, "cyc": 0, "oth": 0}
    assert len(doc["refused"]) == 1 and "UnsafePickleError" in doc["refused"][0]["reason"]
    assert not (tmp_path / "pwned").exists()
    manifest = read_manifest(out)
    assert manifest.ids == ["cli-a", "cli-b"]
    assert manifest.report["refused"] == doc["refused"] and manifest.report["windows_skipped"] == 0


def test_import_prints_a_table_on_stderr_only(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], source_dir: Path, tmp_path: Path
) -> None:
    code, stdout, stderr = run_cli(
        monkeypatch, capsys, "data", "import", "--scenarionet", str(source_dir), "--out", str(tmp_path / "ds")
    )
    assert code == EXIT_PARTIAL and stdout == ""
    assert "cli-a" in stderr and "cli-b" in stderr and "refused" in stderr and "SDC path m" in stderr


def test_import_refuses_to_overwrite_without_the_flag(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], source_dir: Path, tmp_path: Path
) -> None:
    args = ("data", "import", "--scenarionet", str(source_dir), "--out", str(tmp_path / "ds"), "--json")
    assert run_cli(monkeypatch, capsys, *args)[0] == EXIT_PARTIAL
    code, _, stderr = run_cli(monkeypatch, capsys, *args)
    assert code != 0 and stderr.strip().startswith("error:") and len(stderr.strip().splitlines()) == 1
    assert run_cli(monkeypatch, capsys, *args, "--overwrite")[0] == EXIT_PARTIAL


def test_window_flag(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    src = tmp_path / "long"
    export_scenarionet([make_scenario(scenario_id="long", num_frames=200)], src)
    out = tmp_path / "ds"
    code, stdout, _ = run_cli(
        monkeypatch, capsys, "data", "import", "--scenarionet", str(src), "--out", str(out), "--window", "--json"
    )
    assert code == 0
    assert [r["id"] for r in json.loads(stdout)["scenarios"]] == ["long_w0", "long_w1"]
    assert all(r["frames"] == 91 for r in json.loads(stdout)["scenarios"])


@pytest.mark.parametrize("kind", ["missing", "empty", "only-bad"])
def test_nothing_to_import_is_one_line_and_non_zero(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path, kind: str
) -> None:
    src = tmp_path / "src"
    if kind != "missing":
        src.mkdir()
    if kind == "only-bad":
        (src / "sd_bad.pkl").write_bytes(b"garbage")
    code, stdout, stderr = run_cli(
        monkeypatch, capsys, "data", "import", "--scenarionet", str(src), "--out", str(tmp_path / "ds")
    )
    assert code != 0 and stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:")
    assert ("no such folder" in lines[0]) if kind == "missing" else ("nothing importable" in lines[0])
    assert not (tmp_path / "ds").exists()


def test_export_round_trips_through_import(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], source_dir: Path, tmp_path: Path
) -> None:
    ds, exported, again = tmp_path / "ds", tmp_path / "exported", tmp_path / "again"
    assert (
        run_cli(monkeypatch, capsys, "data", "import", "--scenarionet", str(source_dir), "--out", str(ds), "--json")[0]
        == EXIT_PARTIAL
    )
    code, stdout, _ = run_cli(
        monkeypatch, capsys, "data", "export", "--scenarionet", "--out", str(exported), str(ds), "--json"
    )
    assert code == 0
    assert json.loads(stdout)["files"] == ["sd_cli-a.pkl", "sd_cli-b.pkl"]
    assert {p.name for p in exported.iterdir()} == {
        "sd_cli-a.pkl",
        "sd_cli-b.pkl",
        "dataset_summary.pkl",
        "dataset_mapping.pkl",
        "alignadv_export.json",
    }
    assert (
        run_cli(monkeypatch, capsys, "data", "import", "--scenarionet", str(exported), "--out", str(again), "--json")[0]
        == 0
    )
    for a, b in zip(load_dataset(ds), load_dataset(again), strict=True):
        assert scenario_arrays_equal(a, b, atol=1e-6) == []


def test_export_of_one_pb_file(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], source_dir: Path, tmp_path: Path
) -> None:
    ds = tmp_path / "ds"
    run_cli(monkeypatch, capsys, "data", "import", "--scenarionet", str(source_dir), "--out", str(ds), "--json")
    code, _, stderr = run_cli(
        monkeypatch,
        capsys,
        "data",
        "export",
        "--scenarionet",
        "--out",
        str(tmp_path / "one"),
        str(ds / "scenarios" / "cli-b.pb"),
    )
    assert code == 0 and "wrote 1 of 1" in stderr
    assert (tmp_path / "one" / "sd_cli-b.pkl").is_file()


def test_export_needs_a_format_and_a_source(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, stderr = run_cli(monkeypatch, capsys, "data", "export", "--out", str(tmp_path / "x"), str(tmp_path))
    assert code == 2 and "--scenarionet" in stderr
    code, _, stderr = run_cli(
        monkeypatch, capsys, "data", "export", "--scenarionet", "--out", str(tmp_path / "x"), str(tmp_path / "nope")
    )
    assert code != 0 and stderr.strip() == f"error: {tmp_path / 'nope'}: no such file or folder"


@pytest.mark.realdata
def test_real_import_with_windows(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], real_data_dir: Path, tmp_path: Path
) -> None:
    out = tmp_path / "real"
    code, stdout, _ = run_cli(
        monkeypatch,
        capsys,
        "data",
        "import",
        "--scenarionet",
        str(real_data_dir),
        "--out",
        str(out),
        "--window",
        "--json",
    )
    assert code == 0
    doc = json.loads(stdout)
    assert doc["refused"] == [] and doc["windows_skipped"] >= 2
    assert {"scene-0553_w0", "scene-0553_w1"} <= {w["id"] for w in doc["skipped_windows"]}
    assert read_manifest(out).report["windows_skipped"] == doc["windows_skipped"]
