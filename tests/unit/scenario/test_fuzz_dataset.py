"""Issue 11: fuzzing the dataset reader. Mutated manifests and scenario files must fail only with the
project's error types, never read a file outside the dataset, and never return a scenario that is
not the one its manifest entry names.

A bait scenario lies next to the dataset (and in a second dataset); the manifest mutations point
entries at it in every way a path can be written. Examples are derandomised and small.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import shutil
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from alignadv.errors import AlignADVError
from alignadv.scenario.dataset import load_dataset, write_dataset
from alignadv.scenario.manifest import ManifestEntry, content_hash
from tests.unit.scenario.builders import make_scenario

FUZZ = settings(max_examples=200, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])  # fmt: skip


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """root/ds (s0, s1, s2), root/bait.pb (id "bait") and root/other (a dataset holding "bait")."""
    root = tmp_path_factory.mktemp("fuzz-datasets")
    write_dataset(root / "ds", [make_scenario(scenario_id=f"s{i}", sdc_speed=4.0 + i) for i in range(3)], name="ds")
    write_dataset(root / "other", [make_scenario(scenario_id="bait")], name="other")
    shutil.copy(root / "other" / "scenarios" / "bait.pb", root / "bait.pb")
    return root


def fresh(world: Path) -> tempfile.TemporaryDirectory[str]:
    """A fresh copy of the dataset per example (hypothesis runs many examples in one test)."""
    tmp = tempfile.TemporaryDirectory(dir=world)
    shutil.copytree(world / "ds", Path(tmp.name) / "ds")
    return tmp


def paths_to_bait(world: Path) -> list[str]:
    return [
        "../bait.pb", "../../bait.pb", str(world / "bait.pb"), str(world / "other" / "scenarios" / "bait.pb"),
        "scenarios/../../bait.pb", "scenarios/../../../other/scenarios/bait.pb", "scenarios/bait.pb", "", ".",
        "scenarios", "scenarios/s0.pb\x00", "/dev/zero", "/proc/self/environ",
    ]  # fmt: skip


JSON: st.SearchStrategy[Any] = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**64), 2**64) | st.floats(allow_nan=False) | st.text(max_size=10),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3),
    max_leaves=8,
)


def _doc_paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _doc_paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _doc_paths(v, (*prefix, i))
    return out


def _set(doc: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return doc


def _rehash(doc: Any) -> None:
    """Recompute content_hash when the entries still allow it (so deeper checks are reached too)."""
    with contextlib.suppress(KeyError, TypeError, AttributeError):
        doc["content_hash"] = content_hash([ManifestEntry(**e) for e in doc["scenarios"]])


def _load(ds: Path) -> list[str] | AlignADVError:
    try:
        return [s.id for s in load_dataset(ds)]
    except AlignADVError as exc:
        assert "\n" not in str(exc)
        return exc


@FUZZ
@given(data=st.data())
def test_mutated_manifests_fail_only_with_project_errors_and_never_read_outside(
    world: Path, data: st.DataObject
) -> None:
    original = json.loads((world / "ds" / "manifest.json").read_text())
    doc = json.loads(json.dumps(original))
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(_doc_paths(doc)))
        value = data.draw(st.one_of(JSON, st.sampled_from(paths_to_bait(world)), st.just("0" * 64)))
        doc = _set(doc, path, value)
    if data.draw(st.booleans()):
        _rehash(doc)
    with fresh(world) as tmp:
        ds = Path(tmp) / "ds"
        (ds / "manifest.json").write_text(json.dumps(doc))
        result = _load(ds)
    if isinstance(result, list):  # accepted: then it is exactly what the manifest lists, never the bait
        assert "bait" not in result and result == [e["id"] for e in doc["scenarios"]]


@settings(FUZZ, max_examples=150)
@given(flips=st.lists(st.tuples(st.integers(0, 10_000), st.integers(1, 255)), min_size=1, max_size=4),
       cut=st.none() | st.integers(0, 10_000), which=st.integers(0, 2))  # fmt: skip
def test_mutated_scenario_files_with_rematched_hashes_fail_only_with_project_errors(
    world: Path, flips: list[tuple[int, int]], cut: int | None, which: int
) -> None:
    with fresh(world) as tmp:
        ds = Path(tmp) / "ds"
        pb = ds / "scenarios" / f"s{which}.pb"
        blob = bytearray(pb.read_bytes())
        for pos, mask in flips:
            blob[pos % len(blob)] ^= mask
        if cut is not None:
            del blob[cut % len(blob) :]
        pb.write_bytes(bytes(blob))
        doc = json.loads((ds / "manifest.json").read_text())
        entry = doc["scenarios"][which]
        entry["sha256"], entry["bytes"] = hashlib.sha256(bytes(blob)).hexdigest(), len(blob)
        _rehash(doc)
        (ds / "manifest.json").write_text(json.dumps(doc))
        result = _load(ds)
    if isinstance(result, list):
        assert result == ["s0", "s1", "s2"]
    else:
        assert f"s{which}.pb" in str(result) or "manifest" in str(result)


@settings(FUZZ, max_examples=100)
@given(st.binary(max_size=200) | st.text(max_size=200))
def test_garbage_manifests_are_dataset_errors(world: Path, garbage: bytes | str) -> None:
    with fresh(world) as tmp:
        ds = Path(tmp) / "ds"
        path = ds / "manifest.json"
        path.write_bytes(garbage if isinstance(garbage, bytes) else garbage.encode())
        result = _load(ds)
    assert isinstance(result, AlignADVError) and str(path) in str(result)
