"""A dataset's `manifest.json`: its dataclasses and a strict schema that every read goes through.

The manifest names exactly the data an experiment used: each entry's sha256 is the hash of its
file's bytes, and `content_hash` hashes all (id, sha256) pairs. `parse_manifest` checks a manifest
completely before anything trusts it — the JSON shape against a pydantic schema (unknown keys,
wrong types and bad values are errors), then the meaning: ids are safe and unique, each entry's
file is exactly `scenarios/<id>.pb` (so no entry can point outside the dataset), splits name
listed ids, `num_scenarios` matches, and `content_hash` is recomputed and compared. Every error is
one `DatasetError` line naming the manifest file. This module does no I/O.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from alignadv.errors import DatasetError, ScenarioValidationError
from alignadv.scenario.types import check_scenario_id

MANIFEST_NAME = "manifest.json"
SCENARIO_DIR = "scenarios"
FORMAT_NAME = "alignadv-dataset"
FORMAT_VERSION = 1
MAX_MANIFEST_BYTES = 64 << 20
"""A manifest larger than this (64 MiB, ~300 k scenarios) is refused before it is read."""
_SHA256 = r"^[0-9a-f]{64}$"


@dataclass(frozen=True)
class ManifestEntry:
    """One scenario of a dataset (sizes in bytes)."""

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


def entry_file(scenario_id: str) -> str:
    """The one file name an entry may have: `scenarios/<id>.pb`."""
    return f"{SCENARIO_DIR}/{scenario_id}.pb"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class EntryDoc(_Strict):
    """Schema of one `scenarios[]` entry."""

    id: str = Field(max_length=200)
    file: str = Field(max_length=300)
    sha256: str = Field(pattern=_SHA256)
    bytes: int = Field(ge=0)
    source: str = Field(max_length=200)
    num_agents: int = Field(ge=0)
    num_frames: int = Field(ge=0)
    num_vehicles: int = Field(ge=0)
    num_lanes: int = Field(ge=0)
    road_family: str = Field(max_length=200)


class ManifestDoc(_Strict):
    """Schema of `manifest.json` (FORMAT_VERSION 1)."""

    format: Literal["alignadv-dataset"]
    version: int = Field(ge=1, le=FORMAT_VERSION)
    name: str = Field(max_length=500)
    created: str = Field(max_length=100)
    content_hash: str = Field(pattern=_SHA256)
    num_scenarios: int = Field(ge=0)
    splits: dict[str, list[str]] = Field(default_factory=dict)
    report: dict[str, Any] = Field(default_factory=dict)
    scenarios: list[EntryDoc]


def _first_error(exc: ValidationError) -> str:
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "manifest"
    more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
    return f"{where}: {err['msg']}{more}"


def _check_meaning(doc: ManifestDoc, where: str) -> None:
    seen: set[str] = set()
    for e in doc.scenarios:
        try:
            check_scenario_id(e.id)
        except ScenarioValidationError as exc:
            raise DatasetError(f"{where}: scenario {exc}") from None
        if e.id in seen:
            raise DatasetError(f"{where}: duplicate scenario id '{e.id}'")
        seen.add(e.id)
        if e.file != entry_file(e.id):
            raise DatasetError(f"{where}: entry '{e.id}' names file {e.file[:80]!r}, expected '{entry_file(e.id)}'")
    if doc.num_scenarios != len(doc.scenarios):
        raise DatasetError(f"{where}: num_scenarios is {doc.num_scenarios}, but {len(doc.scenarios)} are listed")
    for split, ids in doc.splits.items():
        unknown = sorted(set(ids) - seen)
        if unknown:
            raise DatasetError(f"{where}: split '{split[:40]}' names unknown scenario(s): {', '.join(unknown[:5])}")
        if len(set(ids)) != len(ids):
            raise DatasetError(f"{where}: split '{split[:40]}' lists a scenario twice")


def parse_manifest(text: str, where: str) -> Manifest:
    """Parse and fully check a manifest's text (`where` names the file in errors); see the module docstring."""
    try:
        raw = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise DatasetError(f"{where}: malformed manifest (not JSON: {type(exc).__name__})") from None
    if not isinstance(raw, dict):
        raise DatasetError(f"{where}: malformed manifest (top level is {type(raw).__name__}, expected an object)")
    if raw.get("format") != FORMAT_NAME:
        raise DatasetError(f"{where}: format is {str(raw.get('format'))[:40]!r}, expected '{FORMAT_NAME}'")
    version = raw.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version > FORMAT_VERSION:
        raise DatasetError(f"{where}: dataset version {version} is newer than supported {FORMAT_VERSION}")
    try:
        doc = ManifestDoc.model_validate(raw)
    except ValidationError as exc:
        raise DatasetError(f"{where}: malformed manifest ({_first_error(exc)})") from None
    _check_meaning(doc, where)
    entries = tuple(ManifestEntry(**e.model_dump()) for e in doc.scenarios)
    recomputed = content_hash(entries)
    if recomputed != doc.content_hash:
        raise DatasetError(
            f"{where}: content_hash {doc.content_hash[:12]}… does not match its entries (recomputed {recomputed[:12]}…)"
        )
    return Manifest(doc.name, doc.created, entries, dict(doc.splits), dict(doc.report), doc.content_hash)
