"""Dataset folders: a manifest plus one protobuf file per scenario, written atomically.

Layout of a dataset folder::

    manifest.json            ids, files, sha256 per scenario, splits, import/synthesis report
    scenarios/<id>.pb        alignadv.v1.Scenario messages (alignadv/wire/codec.py)

The manifest names exactly the data an experiment used: each entry's sha256 is the hash of its
file's bytes, and `content_hash` hashes all (id, sha256) pairs. `write_dataset` builds the folder
under a temporary sibling name and renames it into place, so a crash never leaves half a dataset;
readers verify every file against the manifest and refuse a mismatch.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import os
import re
import shutil
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from alignadv.errors import DatasetError
from alignadv.scenario.codec import decode_scenario, encode_scenario
from alignadv.scenario.types import AgentType, Scenario

MANIFEST_NAME = "manifest.json"
SCENARIO_DIR = "scenarios"
FORMAT_NAME = "alignadv-dataset"
FORMAT_VERSION = 1
_SAFE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,199}$")


@dataclass(frozen=True)
class ManifestEntry:
    """One scenario of a dataset (sizes in bytes, duration in seconds)."""

    id: str
    file: str
    sha256: str
    bytes: int
    source: str
    num_agents: int
    num_frames: int
    num_vehicles: int
    num_lanes: int
    road_family: str


@dataclass(frozen=True)
class Manifest:
    """A dataset's table of contents."""

    name: str
    created: str
    entries: tuple[ManifestEntry, ...]
    splits: dict[str, list[str]] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)
    content_hash: str = ""

    @property
    def ids(self) -> list[str]:
        return [e.id for e in self.entries]

    def entry(self, scenario_id: str) -> ManifestEntry:
        for e in self.entries:
            if e.id == scenario_id:
                return e
        raise DatasetError(f"dataset '{self.name}' has no scenario '{scenario_id}'")

    def to_json(self) -> dict[str, Any]:
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "name": self.name,
            "created": self.created,
            "content_hash": self.content_hash,
            "num_scenarios": len(self.entries),
            "splits": self.splits,
            "report": self.report,
            "scenarios": [asdict(e) for e in self.entries],
        }


def content_hash(entries: Sequence[ManifestEntry]) -> str:
    """sha256 over the sorted (id, sha256) pairs: one name for the exact data of a dataset."""
    h = hashlib.sha256()
    for e in sorted(entries, key=lambda e: e.id):
        h.update(f"{e.id}:{e.sha256}\n".encode())
    return h.hexdigest()


def _entry(s: Scenario, file: str, blob: bytes) -> ManifestEntry:
    return ManifestEntry(
        id=s.id,
        file=file,
        sha256=hashlib.sha256(blob).hexdigest(),
        bytes=len(blob),
        source=s.source,
        num_agents=s.num_agents,
        num_frames=s.num_frames,
        num_vehicles=int((s.agents.type == AgentType.VEHICLE).sum()),
        num_lanes=len(s.map.lanes),
        road_family=s.road_family,
    )


def _prepare_target(out_dir: Path, overwrite: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise DatasetError(f"{out_dir} exists and is not a folder")
    if out_dir.is_dir() and any(out_dir.iterdir()) and not overwrite:
        raise DatasetError(f"{out_dir} is not empty (pass overwrite=True / --overwrite to replace it)")


def write_dataset(
    out_dir: Path | str,
    scenarios: Iterable[Scenario],
    *,
    name: str,
    report: dict[str, Any] | None = None,
    splits: dict[str, list[str]] | None = None,
    overwrite: bool = False,
) -> Manifest:
    """Write `scenarios` as a dataset folder at `out_dir`, atomically; returns its manifest.

    Raises DatasetError on duplicate or unsafe ids, splits naming unknown ids, or a non-empty
    `out_dir` without `overwrite`. On any error the target is left as it was.
    """
    out_dir = Path(out_dir)
    _prepare_target(out_dir, overwrite)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_dir.parent / f".{out_dir.name}.partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / SCENARIO_DIR).mkdir(parents=True)
    try:
        entries: list[ManifestEntry] = []
        seen: set[str] = set()
        for s in scenarios:
            if not _SAFE_ID.match(s.id):
                raise DatasetError(f"scenario id '{s.id}' is not a safe file name ([A-Za-z0-9._-], max 200)")
            if s.id in seen:
                raise DatasetError(f"duplicate scenario id '{s.id}'")
            seen.add(s.id)
            blob = encode_scenario(s)
            rel = f"{SCENARIO_DIR}/{s.id}.pb"
            (tmp / rel).write_bytes(blob)
            entries.append(_entry(s, rel, blob))
        splits = {k: list(v) for k, v in (splits or {}).items()}
        for split, ids in splits.items():
            unknown = sorted(set(ids) - seen)
            if unknown:
                raise DatasetError(f"split '{split}' names unknown scenario(s): {', '.join(unknown[:5])}")
        manifest = Manifest(
            name=name,
            created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            entries=tuple(entries),
            splits=splits,
            report=dict(report or {}),
            content_hash=content_hash(entries),
        )
        (tmp / MANIFEST_NAME).write_text(json.dumps(manifest.to_json(), indent=1, default=str) + "\n")
        _swap_into_place(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return manifest


def _swap_into_place(tmp: Path, out_dir: Path) -> None:
    old = out_dir.parent / f".{out_dir.name}.old-{os.getpid()}"
    if out_dir.exists():
        out_dir.rename(old)
    tmp.rename(out_dir)
    shutil.rmtree(old, ignore_errors=True)


def read_manifest(dataset_dir: Path | str) -> Manifest:
    """Read and check a dataset's manifest; raises DatasetError with the reason."""
    path = Path(dataset_dir) / MANIFEST_NAME
    if not path.is_file():
        raise DatasetError(f"{dataset_dir} is not an AlignADV dataset (no {MANIFEST_NAME})")
    try:
        doc = json.loads(path.read_text())
        if doc.get("format") != FORMAT_NAME:
            raise DatasetError(f"{path}: format is '{doc.get('format')}', expected '{FORMAT_NAME}'")
        if int(doc.get("version", 0)) > FORMAT_VERSION:
            raise DatasetError(f"{path}: dataset version {doc['version']} is newer than supported {FORMAT_VERSION}")
        entries = tuple(ManifestEntry(**e) for e in doc["scenarios"])
        return Manifest(
            name=doc["name"],
            created=doc["created"],
            entries=entries,
            splits=doc.get("splits", {}),
            report=doc.get("report", {}),
            content_hash=doc.get("content_hash", ""),
        )
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise DatasetError(f"{path}: malformed manifest ({type(exc).__name__}: {exc})") from exc


def _select(manifest: Manifest, split: str | None, ids: Sequence[str] | None) -> list[ManifestEntry]:
    if split is not None and split not in manifest.splits:
        have = ", ".join(sorted(manifest.splits)) or "none"
        raise DatasetError(f"dataset '{manifest.name}' has no split '{split}' (splits: {have})")
    wanted = list(ids) if ids is not None else (manifest.splits[split] if split is not None else manifest.ids)
    return [manifest.entry(i) for i in wanted]


def read_entry(dataset_dir: Path | str, entry: ManifestEntry) -> Scenario:
    """Load one scenario, verifying its sha256 against the manifest."""
    path = Path(dataset_dir) / entry.file
    try:
        blob = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc.strerror})") from exc
    digest = hashlib.sha256(blob).hexdigest()
    if digest != entry.sha256:
        raise DatasetError(f"{path}: content hash {digest[:12]}… does not match the manifest ({entry.sha256[:12]}…)")
    return decode_scenario(blob)


def iter_dataset(
    dataset_dir: Path | str, *, split: str | None = None, ids: Sequence[str] | None = None
) -> Iterator[Scenario]:
    """Yield the scenarios of a dataset (optionally one split, or given ids), verified."""
    manifest = read_manifest(dataset_dir)
    for entry in _select(manifest, split, ids):
        yield read_entry(dataset_dir, entry)


def load_dataset(
    dataset_dir: Path | str, *, split: str | None = None, ids: Sequence[str] | None = None
) -> list[Scenario]:
    """All scenarios of a dataset (or of one split / given ids) as a list."""
    return list(iter_dataset(dataset_dir, split=split, ids=ids))


def load_scenario(path: Path | str, scenario_id: str | None = None) -> Scenario:
    """Load one scenario from a .pb file, a ScenarioNet .pkl, or a dataset folder (+ id).

    With a dataset folder and no id, the first scenario of the manifest is returned.
    """
    path = Path(path)
    if path.is_dir():
        manifest = read_manifest(path)
        if not manifest.entries:
            raise DatasetError(f"{path}: dataset is empty")
        entry = manifest.entry(scenario_id) if scenario_id else manifest.entries[0]
        return read_entry(path, entry)
    if not path.exists():
        raise DatasetError(f"{path}: no such file or folder")
    if path.suffix == ".pb":
        try:
            return decode_scenario(path.read_bytes())
        except OSError as exc:
            raise DatasetError(f"{path}: cannot read ({exc.strerror})") from exc
    if path.suffix == ".pkl":
        from alignadv.scenario.scenarionet import read_scenarionet_file

        return read_scenarionet_file(path)
    raise DatasetError(f"{path}: unknown scenario file type (expected .pb, .pkl or a dataset folder)")
