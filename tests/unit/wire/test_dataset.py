"""Dataset folders: atomic writes, manifests with hashes, verified reads, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from alignadv.errors import DatasetError, ScenarioValidationError
from alignadv.scenario.dataset import load_dataset, load_scenario, read_manifest, write_dataset
from alignadv.scenario.types import scenario_arrays_equal

from .conftest import random_scenario


def test_write_then_load_round_trip(tmp_path: Path) -> None:
    scenarios = [random_scenario(i, f"s{i}") for i in range(4)]
    manifest = write_dataset(tmp_path / "ds", scenarios, name="t", splits={"train": ["s0", "s1"], "test": ["s2"]})
    assert manifest.ids == ["s0", "s1", "s2", "s3"] and len(manifest.content_hash) == 64
    again = read_manifest(tmp_path / "ds")
    assert again.content_hash == manifest.content_hash and again.splits["test"] == ["s2"]
    loaded = load_dataset(tmp_path / "ds")
    assert all(scenario_arrays_equal(a, b) == [] for a, b in zip(scenarios, loaded, strict=True))
    assert [s.id for s in load_dataset(tmp_path / "ds", split="train")] == ["s0", "s1"]
    assert load_scenario(tmp_path / "ds", "s3").id == "s3"
    assert load_scenario(tmp_path / "ds" / "scenarios" / "s1.pb").id == "s1"
    assert not list(tmp_path.glob(".ds.*")), "temporary folders left behind"


def test_content_hash_names_the_data(tmp_path: Path) -> None:
    a = write_dataset(tmp_path / "a", [random_scenario(1, "x")], name="a")
    b = write_dataset(tmp_path / "b", [random_scenario(1, "x")], name="b")
    c = write_dataset(tmp_path / "c", [random_scenario(2, "x")], name="c")
    assert a.content_hash == b.content_hash != c.content_hash


def test_failed_write_leaves_existing_dataset_intact(tmp_path: Path) -> None:
    write_dataset(tmp_path / "ds", [random_scenario(0, "keep")], name="orig")
    with pytest.raises(DatasetError, match="duplicate"):
        write_dataset(tmp_path / "ds", [random_scenario(1, "d"), random_scenario(2, "d")], name="bad", overwrite=True)
    assert read_manifest(tmp_path / "ds").ids == ["keep"]
    assert not list(tmp_path.glob(".ds.*"))


def test_refuses_non_empty_target_without_overwrite(tmp_path: Path) -> None:
    write_dataset(tmp_path / "ds", [random_scenario(0, "a")], name="x")
    with pytest.raises(DatasetError, match="not empty"):
        write_dataset(tmp_path / "ds", [random_scenario(0, "b")], name="y")
    assert write_dataset(tmp_path / "ds", [random_scenario(0, "b")], name="y", overwrite=True).ids == ["b"]


@pytest.mark.parametrize("bad_id", ["../evil", "a b", "x/y", ".hidden"])
def test_unsafe_ids_refused(tmp_path: Path, bad_id: str) -> None:
    with pytest.raises(ScenarioValidationError, match="not a safe id"):  # refused where the scenario is built
        write_dataset(tmp_path / "ds", [random_scenario(0, "ok").replace(id=bad_id)], name="x")
    assert not (tmp_path / "ds").exists()


def test_unknown_split_ids_refused(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="unknown scenario"):
        write_dataset(tmp_path / "ds", [random_scenario(0, "a")], name="x", splits={"train": ["zz"]})


def test_tampered_file_detected(tmp_path: Path) -> None:
    write_dataset(tmp_path / "ds", [random_scenario(0, "a")], name="x")
    blob = tmp_path / "ds" / "scenarios" / "a.pb"
    blob.write_bytes(blob.read_bytes()[:-1] + b"\x00")
    with pytest.raises(DatasetError, match="does not match the manifest"):
        load_dataset(tmp_path / "ds")


def test_missing_and_malformed_manifests(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="not an AlignADV dataset"):
        read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(DatasetError, match="malformed manifest"):
        read_manifest(tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(DatasetError, match="format is 'other'"):
        read_manifest(tmp_path)


def test_unknown_split_and_id_named(tmp_path: Path) -> None:
    write_dataset(tmp_path / "ds", [random_scenario(0, "a")], name="x", splits={"train": ["a"]})
    with pytest.raises(DatasetError, match="no split 'test'"):
        load_dataset(tmp_path / "ds", split="test")
    with pytest.raises(DatasetError, match="no scenario 'b'"):
        load_scenario(tmp_path / "ds", "b")
    with pytest.raises(DatasetError, match="no such file"):
        load_scenario(tmp_path / "missing.pb")
    with pytest.raises(DatasetError, match="unknown scenario file type"):
        (tmp_path / "x.txt").write_text("hi")
        load_scenario(tmp_path / "x.txt")
