"""Issue 11, case 5: dataset reads verify everything, and every error is one line naming the file."""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from alignadv.errors import AlignADVError, CodecError, DatasetError, ScenarioValidationError
from alignadv.scenario.dataset import load_dataset, load_scenario, read_manifest, write_dataset
from alignadv.scenario.manifest import content_hash, parse_manifest
from tests.unit.scenario.builders import make_scenario


@pytest.fixture
def ds(tmp_path: Path) -> Path:
    write_dataset(tmp_path / "ds", [make_scenario(scenario_id=f"s{i}", sdc_speed=5.0 + i) for i in range(3)], name="t")
    return tmp_path / "ds"


def edit_manifest(ds: Path, change: Callable[[dict[str, Any]], None], rehash: bool = True) -> Path:
    """Change the manifest's JSON; with `rehash`, recompute content_hash so only the change is wrong."""
    path = ds / "manifest.json"
    doc = json.loads(path.read_text())
    change(doc)
    if rehash and "scenarios" in doc:
        from alignadv.scenario.manifest import ManifestEntry

        doc["content_hash"] = content_hash([ManifestEntry(**e) for e in doc["scenarios"]])
    path.write_text(json.dumps(doc))
    return path


def one_line(exc: AlignADVError, *names: str) -> str:
    text = str(exc)
    assert "\n" not in text and all(n in text for n in names), text
    return text


def test_a_stored_content_hash_that_does_not_match_its_entries_is_refused(ds: Path) -> None:
    path = edit_manifest(ds, lambda d: d.update(content_hash="0" * 64), rehash=False)
    with pytest.raises(DatasetError, match="content_hash 000000000000… does not match its entries") as info:
        read_manifest(ds)
    one_line(info.value, str(path))


def test_swapped_files_with_rehashed_entries_are_caught_by_the_decoded_id(ds: Path) -> None:
    a, b = ds / "scenarios" / "s1.pb", ds / "scenarios" / "s2.pb"
    blob_a, blob_b = a.read_bytes(), b.read_bytes()
    a.write_bytes(blob_b)
    b.write_bytes(blob_a)

    def rehash(doc: dict[str, Any]) -> None:  # a forger who also fixes every hash and size
        for e in doc["scenarios"]:
            blob = (ds / e["file"]).read_bytes()
            e["sha256"], e["bytes"] = hashlib.sha256(blob).hexdigest(), len(blob)

    edit_manifest(ds, rehash)
    with pytest.raises(DatasetError, match="holds scenario 's2', but the manifest lists it as 's1'") as info:
        load_scenario(ds, "s1")
    one_line(info.value, str(a))


@pytest.mark.parametrize("file", ["../../../../etc/hostname", "/etc/hostname", "scenarios/s2.pb", "scenarios/../s0.pb"])
def test_entries_can_only_name_their_own_file(ds: Path, file: str) -> None:
    path = edit_manifest(ds, lambda d: d["scenarios"][0].update(file=file))
    with pytest.raises(DatasetError, match=r"expected 'scenarios/s0\.pb'") as info:
        load_dataset(ds)
    one_line(info.value, str(path))


def test_another_datasets_file_reached_by_a_symlink_is_refused(ds: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.pb"
    other.write_bytes((ds / "scenarios" / "s0.pb").read_bytes())
    (ds / "scenarios" / "s0.pb").unlink()
    os.symlink(other, ds / "scenarios" / "s0.pb")
    with pytest.raises(DatasetError, match="outside"):
        load_scenario(ds, "s0")


def test_duplicate_ids_are_refused(ds: Path) -> None:
    edit_manifest(ds, lambda d: d["scenarios"].append(dict(d["scenarios"][0])) or d.update(num_scenarios=4))
    with pytest.raises(DatasetError, match="duplicate scenario id 's0'"):
        read_manifest(ds)


def test_a_flipped_byte_with_a_rematched_hash_names_the_file(ds: Path) -> None:
    pb = ds / "scenarios" / "s0.pb"
    blob = bytearray(pb.read_bytes())
    blob[2] ^= 0xFF  # the length of the id field: the message no longer parses
    pb.write_bytes(bytes(blob))
    edit_manifest(ds, lambda d: d["scenarios"][0].update(sha256=hashlib.sha256(bytes(blob)).hexdigest()))
    with pytest.raises(CodecError, match="not a Scenario message") as info:
        load_dataset(ds)
    one_line(info.value, str(pb))


def test_a_size_that_differs_from_the_manifest_is_refused_before_reading(ds: Path) -> None:
    with (ds / "scenarios" / "s1.pb").open("ab") as fh:
        fh.write(b"\x00" * 10)
    with pytest.raises(DatasetError, match="bytes, the manifest lists"):
        load_scenario(ds, "s1")


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[1, 2]", "top level is list"),
        ('{"format": "alignadv-dataset", "version": "one"}', "version: Input should be a valid integer"),
        ("{not json", "not JSON"),
        ("[" * 100_000 + "]" * 100_000, "not JSON"),
        ('{"format": "alignadv-dataset", "version": 2}', "newer than supported"),
        ('{"format": "other"}', "format is 'other'"),
    ],
    ids=["list", "version-one", "bad-json", "deep-json", "newer", "other-format"],
)
def test_malformed_manifests_are_one_line_errors(tmp_path: Path, text: str, message: str) -> None:
    (tmp_path / "manifest.json").write_text(text)
    with pytest.raises(DatasetError, match=message) as info:
        read_manifest(tmp_path)
    one_line(info.value, str(tmp_path / "manifest.json"))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(extra_key=1), "extra_key: Extra inputs are not permitted"),
        (lambda d: d["scenarios"][0].update(bytes=-1), "scenarios.0.bytes"),
        (lambda d: d["scenarios"][0].update(sha256="xyz"), "scenarios.0.sha256"),
        (lambda d: d["scenarios"][0].update(id="../evil"), "not a safe id"),
        (lambda d: d.update(splits={"train": ["nope"]}), "split 'train' names unknown scenario"),
        (lambda d: d.update(num_scenarios=99), "num_scenarios is 99"),
        (lambda d: d.pop("scenarios"), "scenarios: Field required"),
    ],
    ids=["extra-key", "negative-bytes", "bad-sha", "unsafe-id", "unknown-split-id", "count", "no-scenarios"],
)
def test_every_manifest_field_is_checked(ds: Path, change: Callable[[dict[str, Any]], None], message: str) -> None:
    edit_manifest(ds, change)
    with pytest.raises(DatasetError, match=message):
        read_manifest(ds)


def test_a_crafted_pb_with_an_unsafe_id_is_refused_naming_the_file(tmp_path: Path) -> None:
    from alignadv.scenario.codec import scenario_to_pb

    msg = scenario_to_pb(make_scenario(scenario_id="fine"))
    msg.id = "../../evil"
    path = tmp_path / "crafted.pb"
    path.write_bytes(msg.SerializeToString())
    with pytest.raises(ScenarioValidationError, match="not a safe id") as info:
        load_scenario(path)
    one_line(info.value, str(path))


def test_parse_manifest_accepts_what_write_dataset_writes(ds: Path) -> None:
    manifest = parse_manifest((ds / "manifest.json").read_text(), "m")
    assert manifest.ids == ["s0", "s1", "s2"] and manifest.content_hash == content_hash(manifest.entries)
    assert [s.id for s in load_dataset(ds)] == ["s0", "s1", "s2"]
