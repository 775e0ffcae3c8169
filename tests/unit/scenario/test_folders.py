"""Issue 11, cases 1, 2 and 6: --overwrite never deletes what it did not write, nothing escapes --out,
writes are atomic, and the leftovers of killed runs are cleaned, restored or reported on the next write."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import pytest

from alignadv.errors import DatasetError, ScenarioValidationError
from alignadv.scenario import folders
from alignadv.scenario.dataset import DatasetKind, load_dataset, read_manifest, write_dataset
from alignadv.scenario.scenarionet import import_scenarionet
from alignadv.scenario.scenarionet_export import ExportKind, export_scenarionet
from alignadv.scenario.types import Scenario
from alignadv.settings import REPO_ROOT
from tests.unit.scenario.builders import make_scenario


def scenarios(*ids: str) -> list[Scenario]:
    return [make_scenario(scenario_id=i) for i in ids]


def tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


# --- --overwrite -------------------------------------------------------------------------------


def test_overwrite_refuses_a_folder_that_is_not_a_dataset(tmp_path: Path) -> None:
    out = tmp_path / "notds"
    (out / "deep").mkdir(parents=True)
    (out / "deep" / "thesis.tex").write_text("years of work")
    with pytest.raises(DatasetError, match=r"refusing to replace .*not a valid dataset"):
        write_dataset(out, scenarios("a"), name="x", overwrite=True)
    assert (out / "deep" / "thesis.tex").read_text() == "years of work"


def test_overwrite_refuses_a_dataset_holding_files_it_does_not_list(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    write_dataset(out, scenarios("a"), name="x")
    (out / "notes.txt").write_text("mine")
    (out / "scenarios" / "extra.pb").write_bytes(b"x")
    with pytest.raises(DatasetError, match=r"holds 2 item\(s\) its manifest does not list"):
        write_dataset(out, scenarios("b"), name="y", overwrite=True)
    assert (out / "notes.txt").read_text() == "mine" and read_manifest(out).ids == ["a"]


def test_overwrite_replaces_a_complete_dataset(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    write_dataset(out, scenarios("a"), name="x")
    write_dataset(out, scenarios("b", "c"), name="y", overwrite=True)
    assert [s.id for s in load_dataset(out)] == ["b", "c"]
    assert tree(tmp_path) == {"ds", "ds/manifest.json", "ds/scenarios", "ds/scenarios/b.pb", "ds/scenarios/c.pb"}


@pytest.mark.parametrize("where", ["same", "parent", "inside"])
def test_never_the_source_or_a_folder_around_it(tmp_path: Path, where: str) -> None:
    src = tmp_path / "p" / "src"
    export_scenarionet(scenarios("a"), src)
    (tmp_path / "p" / "important.txt").write_text("keep")
    out = {"same": src, "parent": tmp_path / "p", "inside": src / "out"}[where]
    before = tree(tmp_path)
    with pytest.raises(DatasetError, match="source of this job"):
        write_dataset(out, import_scenarionet(src).scenarios, name="x", overwrite=True, sources=[src])
    assert tree(tmp_path) == before


def test_a_symlinked_or_file_target_is_refused(tmp_path: Path) -> None:
    (tmp_path / "real").mkdir()
    os.symlink(tmp_path / "real", tmp_path / "link")
    with pytest.raises(DatasetError, match="symbolic link"):
        write_dataset(tmp_path / "link", scenarios("a"), name="x")
    (tmp_path / "file").write_text("x")
    with pytest.raises(DatasetError, match="not a folder"):
        write_dataset(tmp_path / "file", scenarios("a"), name="x")


def test_export_overwrite_replaces_only_an_export_of_ours(tmp_path: Path) -> None:
    out = tmp_path / "exp"
    export_scenarionet(scenarios("a", "b"), out)
    export_scenarionet(scenarios("c"), out, overwrite=True)
    assert sorted(p.name for p in out.iterdir()) == [
        "alignadv_export.json", "dataset_mapping.pkl", "dataset_summary.pkl", "sd_c.pkl"]  # fmt: skip
    foreign = tmp_path / "downloads"
    foreign.mkdir()
    (foreign / "sd_waymo.pkl").write_bytes(b"someone else's data")
    with pytest.raises(DatasetError, match=r"no valid alignadv_export\.json"):
        export_scenarionet(scenarios("a"), foreign, overwrite=True)
    assert (foreign / "sd_waymo.pkl").read_bytes() == b"someone else's data"


# --- nothing escapes --out ---------------------------------------------------------------------


@pytest.mark.parametrize("name", ["../evil.png", "/etc/evil.png", "..", "a/../../evil"])
def test_output_names_are_resolved_inside_the_folder(tmp_path: Path, name: str) -> None:
    with pytest.raises(DatasetError, match="outside"):
        folders.inside(tmp_path / "out", name)
    assert folders.inside(tmp_path / "out", "fine.png") == (tmp_path / "out" / "fine.png").resolve()


@pytest.mark.parametrize("bad", ["../../evil", "a/b", ".hidden", "", "x" * 201, "a\x00b", "-rf"])
def test_unsafe_ids_are_refused_where_a_scenario_is_built(bad: str) -> None:
    with pytest.raises(ScenarioValidationError, match="not a safe id"):
        make_scenario(scenario_id=bad)


# --- atomic writes and stale leftovers ---------------------------------------------------------


def _failing(after: int) -> Iterator[Scenario]:
    for k, s in enumerate(scenarios("a", "b", "c")):
        if k == after:
            raise KeyboardInterrupt  # an interrupt half-way
        yield s


@pytest.mark.parametrize("kind", ["dataset", "export"])
def test_an_interrupted_write_leaves_the_target_as_it_was(tmp_path: Path, kind: str) -> None:
    out = tmp_path / "out"

    def write(items: Iterable[Scenario], overwrite: bool = False) -> object:
        if kind == "dataset":
            return write_dataset(out, items, name="x", overwrite=overwrite)
        return export_scenarionet(items, out, overwrite=overwrite)

    write(scenarios("old"))
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(KeyboardInterrupt):
        write(_failing(2), overwrite=True)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no .partial / .old left


def test_a_swap_that_fails_half_way_puts_the_old_folder_back(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "ds"
    write_dataset(out, scenarios("old"), name="x")
    real_rename = Path.rename

    def rename(self: Path, target: Path) -> Path:
        if Path(target) == out and ".partial-" in self.name:  # the new folder never arrives
            raise OSError("disk gone")
        return real_rename(self, target)

    monkeypatch.setattr(Path, "rename", rename)
    with pytest.raises(OSError, match="disk gone"):
        write_dataset(out, scenarios("new"), name="y", overwrite=True)
    monkeypatch.undo()
    assert read_manifest(out).ids == ["old"] and [p.name for p in tmp_path.iterdir()] == ["ds"]


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_leftovers_are_removed_restored_or_reported(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    dead = _dead_pid()
    partial = folders.temp_sibling(out, folders.PARTIAL, dead)
    write_dataset(partial, scenarios("half"), name="x")  # what a killed write leaves behind
    old = folders.temp_sibling(out, folders.OLD, dead)
    write_dataset(old, scenarios("previous"), name="x")  # killed between the two renames: out is gone
    live = folders.temp_sibling(out, folders.PARTIAL, os.getppid())  # a write still running elsewhere
    live.mkdir()
    notes: list[str] = []
    with pytest.raises(DatasetError, match="not empty"):
        write_dataset(out, scenarios("new"), name="y", notice=notes.append)
    assert read_manifest(out).ids == ["previous"]  # the previous data came back from .old
    assert not partial.exists() and not old.exists() and live.exists()
    assert any("removed" in n and partial.name in n for n in notes)
    assert any("restored" in n for n in notes) and any("still writing" in n for n in notes)


def test_a_stale_old_folder_beside_its_replacement_is_removed(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    write_dataset(out, scenarios("current"), name="x")
    old = folders.temp_sibling(out, folders.OLD, _dead_pid())
    write_dataset(old, scenarios("stale"), name="x")
    notes: list[str] = []
    write_dataset(out, scenarios("next"), name="y", overwrite=True, notice=notes.append)
    assert read_manifest(out).ids == ["next"] and not old.exists() and len(notes) == 1


def test_a_foreign_folder_with_a_leftover_name_is_only_reported(tmp_path: Path) -> None:
    out = tmp_path / "ds"
    odd = folders.temp_sibling(out, folders.PARTIAL, _dead_pid())
    odd.mkdir()
    (odd / "thesis.tex").write_text("not ours")
    notes: list[str] = []
    write_dataset(out, scenarios("a"), name="x", notice=notes.append)
    assert (odd / "thesis.tex").exists() and "does not create" in notes[0]
    assert DatasetKind().is_own_leftover(out) and ExportKind().replace_problem(out) is not None


KILLED_EXPORT = textwrap.dedent(
    """
    import sys, time
    from alignadv.scenario.scenarionet_export import export_scenarionet
    from tests.unit.scenario.builders import make_scenario

    def slow():
        for k in range(400):
            yield make_scenario(scenario_id=f"k{k}")
            time.sleep(0.05)

    export_scenarionet(slow(), sys.argv[1])
    """
)


@pytest.mark.slow
def test_a_killed_export_leaves_nothing_importable_and_is_cleaned_next_time(tmp_path: Path) -> None:
    out = tmp_path / "exported"
    proc = subprocess.Popen([sys.executable, "-c", KILLED_EXPORT, str(out)], cwd=REPO_ROOT)
    partial = folders.temp_sibling(out, folders.PARTIAL, proc.pid)
    deadline = time.monotonic() + 60
    while len(list(partial.glob("sd_*.pkl"))) < 5 and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert len(list(partial.glob("sd_*.pkl"))) >= 5, "the export never got going"
    assert not out.exists()  # no half-written export under the real name
    with pytest.raises(DatasetError, match="unfinished"):
        import_scenarionet(partial)
    notes: list[str] = []
    export_scenarionet(scenarios("a"), out, notice=notes.append)
    assert not partial.exists() and "unfinished write" in notes[0]
    assert [s.id for s in import_scenarionet(out).scenarios] == ["a"]


def test_an_export_missing_its_summary_is_refused_as_incomplete(tmp_path: Path) -> None:
    out = tmp_path / "exp"
    export_scenarionet(scenarios("a", "b"), out)
    (out / "dataset_summary.pkl").unlink()
    with pytest.raises(DatasetError, match=r"incomplete export .*dataset_summary.pkl"):
        import_scenarionet(out)
    (out / "alignadv_export.json").unlink()
    with pytest.raises(DatasetError, match="incomplete ScenarioNet dataset"):
        import_scenarionet(out)


def test_a_summary_naming_files_outside_the_folder_is_reported_not_read(tmp_path: Path) -> None:
    import pickle

    out = tmp_path / "exp"
    export_scenarionet(scenarios("a"), out)
    outside = tmp_path / "secret.pkl"
    outside.write_bytes((out / "sd_a.pkl").read_bytes())
    summary = {"sd_a.pkl": {}, "secret.pkl": {}}
    (out / "dataset_summary.pkl").write_bytes(pickle.dumps(summary, protocol=4))
    (out / "dataset_mapping.pkl").write_bytes(pickle.dumps({"sd_a.pkl": "", "secret.pkl": ".."}, protocol=4))
    (out / "alignadv_export.json").unlink()
    result = import_scenarionet(out)
    assert [s.id for s in result.scenarios] == ["a"] and result.partial
    assert "outside the folder" in result.refused[0][1]
