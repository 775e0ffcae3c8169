"""Issue 11 through the command line: data loss, paths outside --out, partial imports, bad arguments.

Every bad input is one `error:` line and a non-zero exit, and nothing outside --out changes.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import time
from pathlib import Path

import pytest

from alignadv.cli.common import EXIT_PARTIAL
from alignadv.scenario.dataset import load_dataset, read_manifest, write_dataset
from alignadv.scenario.scenarionet_export import export_scenarionet
from alignadv.scenario.unpickle import restricted_load
from tests.unit.cli.runner import run
from tests.unit.scenario import hostile as h
from tests.unit.scenario.builders import make_scenario

Mp, Cap = pytest.MonkeyPatch, pytest.CaptureFixture[str]


def snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_import_overwrite_never_deletes_its_source_or_a_folder_around_it(
    monkeypatch: Mp, capsys: Cap, tmp_path: Path
) -> None:
    src = tmp_path / "p" / "src"
    export_scenarionet([make_scenario(scenario_id="a")], src)
    (tmp_path / "p" / "important.txt").write_text("keep me")
    before = snapshot(tmp_path)
    for out in (tmp_path / "p", src):
        r = run(monkeypatch, capsys, "data", "import", "--scenarionet", str(src), "--out", str(out), "--overwrite")
        r.one_line_error("refusing to write dataset", "source of this job")
    assert snapshot(tmp_path) == before


def test_synth_overwrite_refuses_a_folder_that_is_not_a_dataset_before_any_work(
    monkeypatch: Mp, capsys: Cap, tmp_path: Path
) -> None:
    (tmp_path / "notds" / "deep").mkdir(parents=True)
    (tmp_path / "notds" / "deep" / "thesis.tex").write_text("chapter 1")
    started = time.perf_counter()
    r = run(monkeypatch, capsys, "data", "synth", "--n", "1000000", "--out", str(tmp_path / "notds"), "--overwrite")
    r.one_line_error("refusing to replace", "not a valid dataset")
    assert time.perf_counter() - started < 60.0  # refused before synthesising (10⁶ scenarios take hours)
    assert (tmp_path / "notds" / "deep" / "thesis.tex").read_text() == "chapter 1"
    r = run(monkeypatch, capsys, "data", "synth", "--n", "1000000", "--out", str(tmp_path / "notds"))
    r.one_line_error("is not empty")


@pytest.mark.parametrize("n", ["1e20", "100000000000000000000", "0", "-3", "many"])
def test_synth_n_out_of_range_is_a_one_line_usage_error(monkeypatch: Mp, capsys: Cap, tmp_path: Path, n: str) -> None:
    r = run(monkeypatch, capsys, "data", "synth", "--n", n, "--out", str(tmp_path / "x"))
    assert r.code == 2
    r.one_line_error("--n")
    assert not (tmp_path / "x").exists()


def test_render_of_a_pickle_with_an_escaping_id_writes_nothing(monkeypatch: Mp, capsys: Cap, tmp_path: Path) -> None:
    evil = h.sd_dict()
    evil["id"] = "../../evil"
    (tmp_path / "a" / "b").mkdir(parents=True)
    path = h.write_pickle(tmp_path / "a" / "b" / "evil.pkl", evil)
    r = run(monkeypatch, capsys, "render", str(path), "--out", str(tmp_path / "a" / "b" / "R"), "--gif")
    r.one_line_error(str(path), "not a safe id")
    assert not [p for p in tmp_path.rglob("*") if p.suffix in (".png", ".gif")]


def test_render_after_two_pb_files_were_swapped_refuses(monkeypatch: Mp, capsys: Cap, tmp_path: Path) -> None:
    ds = tmp_path / "ds"
    write_dataset(ds, [make_scenario(scenario_id="s1"), make_scenario(scenario_id="s2", sdc_speed=4.0)], name="d")
    a, b = ds / "scenarios" / "s1.pb", ds / "scenarios" / "s2.pb"
    blob_a, blob_b = a.read_bytes(), b.read_bytes()
    a.write_bytes(blob_b)
    b.write_bytes(blob_a)
    doc = json.loads((ds / "manifest.json").read_text())
    for e in doc["scenarios"]:  # even with every hash re-matched, the decoded id gives it away
        e["sha256"] = hashlib.sha256((ds / e["file"]).read_bytes()).hexdigest()
        e["bytes"] = (ds / e["file"]).stat().st_size
    from alignadv.scenario.manifest import ManifestEntry, content_hash

    doc["content_hash"] = content_hash([ManifestEntry(**e) for e in doc["scenarios"]])
    (ds / "manifest.json").write_text(json.dumps(doc))
    r = run(monkeypatch, capsys, "render", str(ds), "--id", "s2", "--out", str(tmp_path / "R"))
    r.one_line_error("holds scenario 's1'")
    assert not (tmp_path / "R").exists()


@pytest.mark.parametrize("text", ["[1, 2]", '{"format": "alignadv-dataset", "version": "one"}'])
def test_summary_of_a_malformed_manifest_is_one_line(monkeypatch: Mp, capsys: Cap, tmp_path: Path, text: str) -> None:
    (tmp_path / "manifest.json").write_text(text)
    run(monkeypatch, capsys, "data", "summary", str(tmp_path)).one_line_error(str(tmp_path / "manifest.json"))


@pytest.fixture
def mixed_src(tmp_path: Path) -> Path:
    """Three good exported files, one with length = inf, one with an unsafe id (a plain folder)."""
    src = tmp_path / "src"
    export_scenarionet([make_scenario(scenario_id=f"g{k}", sdc_speed=4.0 + k) for k in range(3)], src)
    for name in ("dataset_summary.pkl", "dataset_mapping.pkl", "alignadv_export.json"):
        (src / name).unlink()
    inf = h.sd_dict("bad-length")
    inf["length"] = float("inf")
    h.write_pickle(src / "sd_inf.pkl", inf)
    unsafe = h.sd_dict()
    unsafe["id"] = "../escape"
    h.write_pickle(src / "sd_unsafe.pkl", unsafe)
    return src


def test_a_directory_import_skips_bad_files_and_exits_partial(
    monkeypatch: Mp, capsys: Cap, mixed_src: Path, tmp_path: Path
) -> None:
    out = tmp_path / "ds"
    r = run(monkeypatch, capsys, "data", "import", "--scenarionet", str(mixed_src), "--out", str(out), "--json")
    assert r.code == EXIT_PARTIAL and "Traceback" not in r.stderr
    doc = json.loads(r.stdout)
    assert [s["id"] for s in doc["scenarios"]] == ["g0", "g1", "g2"] and doc["partial"] is True
    reasons = {Path(item["file"]).name: item["reason"] for item in doc["refused"]}
    assert set(reasons) == {"sd_inf.pkl", "sd_unsafe.pkl"}
    assert "not a finite integer" in reasons["sd_inf.pkl"] and "not a safe id" in reasons["sd_unsafe.pkl"]
    assert read_manifest(out).ids == ["g0", "g1", "g2"]
    assert r.stderr.strip().splitlines()[-1].startswith("warning: partial import: 2 of 5 file(s)")


def test_import_limits_from_the_command_line(monkeypatch: Mp, capsys: Cap, mixed_src: Path, tmp_path: Path) -> None:
    args = ("data", "import", "--scenarionet", str(mixed_src), "--out", str(tmp_path / "ds"))
    run(monkeypatch, capsys, *args, "--limit", "max_agents=1").one_line_error("nothing importable", "max_agents")
    run(monkeypatch, capsys, *args, "--limit", "max_agnts=1").one_line_error("--limit", "NAME=VALUE")
    assert not (tmp_path / "ds").exists()


@pytest.mark.realdata
def test_seven_real_waymo_files_and_one_broken_one_import_partially(
    monkeypatch: Mp, capsys: Cap, real_data_dir: Path, tmp_path: Path
) -> None:
    src = tmp_path / "waymo"
    shutil.copytree(real_data_dir / "waymo", src)
    for p in src.iterdir():
        p.chmod(0o644)
    broken = restricted_load(src / "sd_waymo_250011f460de6135.pkl")
    broken["length"] = float("inf")
    h.write_pickle(src / "sd_broken.pkl", broken)
    r = run(monkeypatch, capsys, "data", "import", "--scenarionet", str(src), "--out", str(tmp_path / "ds"), "--json")
    assert r.code == EXIT_PARTIAL
    doc = json.loads(r.stdout)
    assert len(doc["scenarios"]) == 7 and [Path(x["file"]).name for x in doc["refused"]] == ["sd_broken.pkl"]
    assert len(load_dataset(tmp_path / "ds")) == 7


def test_render_of_a_crafted_pb_with_an_escaping_id_writes_nothing(
    monkeypatch: Mp, capsys: Cap, tmp_path: Path
) -> None:
    from alignadv.scenario.codec import scenario_to_pb

    msg = scenario_to_pb(make_scenario(scenario_id="fine"))
    msg.id = "../../evil"
    path = tmp_path / "a" / "b" / "crafted.pb"
    path.parent.mkdir(parents=True)
    path.write_bytes(msg.SerializeToString())
    r = run(monkeypatch, capsys, "render", str(path), "--out", str(tmp_path / "a" / "b" / "R"), "--gif")
    r.one_line_error(str(path), "not a safe id")
    assert not [p for p in tmp_path.rglob("*") if p.suffix in (".png", ".gif")]
