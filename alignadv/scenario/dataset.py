"""Dataset folders: a manifest plus one protobuf file per scenario, written atomically, read verified.

Layout of a dataset folder::

    manifest.json            ids, files, sha256 per scenario, splits, import/synthesis report
    scenarios/<id>.pb        alignadv.v1.Scenario messages (alignadv/wire/codec.py)

`write_dataset` builds the folder under a hidden sibling and renames it into place
(`folders.write_atomically`), so a crash never leaves half a dataset; it replaces an existing
folder only with `overwrite` and only when that folder is itself a complete dataset and not the
job's source (`folders.check_target`). Reads trust nothing: the manifest is checked completely
(`manifest.parse_manifest`: schema, safe unique ids, files exactly `scenarios/<id>.pb`, recomputed
content hash), each file must resolve inside the dataset, match its size and sha256, decode, and
hold the scenario its entry names. Every error is one line naming the file.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import logging
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from alignadv.errors import CodecError, DatasetError, ScenarioValidationError
from alignadv.scenario import folders
from alignadv.scenario.codec import decode_scenario, encode_scenario
from alignadv.scenario.limits import DEFAULT_LIMITS, ImportLimits, check_count
from alignadv.scenario.manifest import (
    FORMAT_NAME,
    FORMAT_VERSION,
    MANIFEST_NAME,
    MAX_MANIFEST_BYTES,
    SCENARIO_DIR,
    Manifest,
    ManifestEntry,
    content_hash,
    entry_file,
    parse_manifest,
)
from alignadv.scenario.types import AgentType, Scenario

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "MANIFEST_NAME",
    "SCENARIO_DIR",
    "DatasetKind",
    "Manifest",
    "ManifestEntry",
    "content_hash",
    "iter_dataset",
    "load_dataset",
    "load_scenario",
    "read_entry",
    "read_manifest",
    "write_dataset",
]
_log = logging.getLogger(__name__)


class DatasetKind:
    """`folders.FolderKind` of a dataset folder: replaceable when its manifest is valid and it holds
    nothing but the manifest and the files the manifest lists."""

    label = "dataset"

    def replace_problem(self, folder: Path) -> str | None:
        try:
            manifest = read_manifest(folder)
        except DatasetError as exc:
            return f"it is not a valid dataset ({exc})"
        listed = {Path(e.file).name for e in manifest.entries}
        extra = [p.name for p in folder.iterdir() if p.name not in (MANIFEST_NAME, SCENARIO_DIR)]
        scenarios = folder / SCENARIO_DIR
        if scenarios.is_dir() and not scenarios.is_symlink():
            unlisted = [p.name for p in scenarios.iterdir() if p.name not in listed or not p.is_file()]
            extra += [f"{SCENARIO_DIR}/{name}" for name in unlisted]
        elif scenarios.exists():
            extra.append(SCENARIO_DIR)
        if extra:
            return f"it holds {len(extra)} item(s) its manifest does not list ({', '.join(sorted(extra)[:3])})"
        return None

    def is_own_leftover(self, folder: Path) -> bool:
        if any(p.name not in (MANIFEST_NAME, SCENARIO_DIR) for p in folder.iterdir()):
            return False
        scenarios = folder / SCENARIO_DIR
        if scenarios.is_symlink() or (scenarios.exists() and not scenarios.is_dir()):
            return False
        return not scenarios.exists() or all(p.suffix == ".pb" and p.is_file() for p in scenarios.iterdir())


def _entry(s: Scenario, blob: bytes) -> ManifestEntry:
    return ManifestEntry(
        id=s.id,
        file=entry_file(s.id),
        sha256=hashlib.sha256(blob).hexdigest(),
        bytes=len(blob),
        source=s.source,
        num_agents=s.num_agents,
        num_frames=s.num_frames,
        num_vehicles=int((s.agents.type == AgentType.VEHICLE).sum()),
        num_lanes=len(s.map.lanes),
        road_family=s.road_family,
    )


def prepare_target(
    out_dir: Path | str,
    *,
    overwrite: bool = False,
    sources: Sequence[Path | str] = (),
    notice: Callable[[str], None] | None = None,
) -> None:
    """Check (and clean the leftovers of killed writes at) a dataset target before any long work."""
    out = Path(out_dir)
    for line in folders.clean_stale(out, DatasetKind()):
        (notice or _log.warning)(line)
    folders.check_target(out, DatasetKind(), overwrite=overwrite, sources=[Path(s) for s in sources])


def write_dataset(
    out_dir: Path | str,
    scenarios: Iterable[Scenario],
    *,
    name: str,
    report: dict[str, Any] | None = None,
    splits: dict[str, list[str]] | None = None,
    overwrite: bool = False,
    sources: Sequence[Path | str] = (),
    notice: Callable[[str], None] | None = None,
) -> Manifest:
    """Write `scenarios` as a dataset folder at `out_dir`, atomically; returns its manifest.

    Raises DatasetError on duplicate ids, splits naming unknown ids, or a target `prepare_target`
    refuses (non-empty without `overwrite`, not a dataset, one of `sources`); `notice` receives one
    line per stale leftover cleaned. On any error the target is left as it was.
    """
    out = Path(out_dir)
    prepare_target(out, overwrite=overwrite, sources=sources, notice=notice)

    def build(tmp: Path) -> Manifest:
        (tmp / SCENARIO_DIR).mkdir()
        entries: list[ManifestEntry] = []
        seen: set[str] = set()
        for s in scenarios:  # ids were checked by the Scenario constructor (types.SCENARIO_ID_PATTERN)
            if s.id in seen:
                raise DatasetError(f"duplicate scenario id '{s.id}'")
            seen.add(s.id)
            blob = encode_scenario(s)
            folders.inside(tmp / SCENARIO_DIR, f"{s.id}.pb").write_bytes(blob)
            entries.append(_entry(s, blob))
        split_ids = {k: list(v) for k, v in (splits or {}).items()}
        for split, ids in split_ids.items():
            unknown = sorted(set(ids) - seen)
            if unknown:
                raise DatasetError(f"split '{split}' names unknown scenario(s): {', '.join(unknown[:5])}")
        manifest = Manifest(
            name=name,
            created=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
            entries=tuple(entries),
            splits=split_ids,
            report=dict(report or {}),
            content_hash=content_hash(entries),
        )
        (tmp / MANIFEST_NAME).write_text(json.dumps(manifest.to_json(), indent=1, default=str) + "\n")
        return manifest

    return folders.write_atomically(out, build)


def read_manifest(dataset_dir: Path | str) -> Manifest:
    """Read and fully check a dataset's manifest (`manifest.parse_manifest`); raises DatasetError."""
    path = Path(dataset_dir) / MANIFEST_NAME
    if not path.is_file():
        raise DatasetError(f"{dataset_dir} is not an AlignADV dataset (no {MANIFEST_NAME})")
    try:
        if path.stat().st_size > MAX_MANIFEST_BYTES:
            raise DatasetError(f"{path}: {path.stat().st_size:,} bytes, more than {MAX_MANIFEST_BYTES:,}")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    except UnicodeDecodeError:
        raise DatasetError(f"{path}: malformed manifest (not UTF-8 text)") from None
    return parse_manifest(text, str(path))


def _select(manifest: Manifest, split: str | None, ids: Sequence[str] | None) -> list[ManifestEntry]:
    if split is not None and split not in manifest.splits:
        have = ", ".join(sorted(manifest.splits)) or "none"
        raise DatasetError(f"dataset '{manifest.name}' has no split '{split}' (splits: {have})")
    wanted = list(ids) if ids is not None else (manifest.splits[split] if split is not None else manifest.ids)
    return [manifest.entry(i) for i in wanted]


def decode_file(blob: bytes, path: Path | str) -> Scenario:
    """Decode a scenario file's bytes; a CodecError / ScenarioValidationError names `path`."""
    try:
        return decode_scenario(blob)
    except CodecError as exc:
        raise CodecError(f"{path}: {exc}") from exc
    except ScenarioValidationError as exc:
        reason = str(exc).removeprefix(f"{exc.field}: ")
        raise ScenarioValidationError(f"{path}: {exc.field}", reason) from exc


def read_entry(dataset_dir: Path | str, entry: ManifestEntry, limits: ImportLimits = DEFAULT_LIMITS) -> Scenario:
    """Load one scenario: inside the dataset, its size and sha256 as listed, its id the entry's."""
    root = Path(dataset_dir)
    path = folders.inside(root, entry_file(entry.id))  # resolved: a symlink out of the dataset is refused
    try:
        size = path.stat().st_size
        check_count(str(path), "file size in bytes", size, "max_file_bytes", limits)
        if size != entry.bytes:
            raise DatasetError(f"{path}: {size} bytes, the manifest lists {entry.bytes}")
        blob = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read ({exc.strerror or exc})") from exc
    digest = hashlib.sha256(blob).hexdigest()
    if digest != entry.sha256:
        raise DatasetError(f"{path}: content hash {digest[:12]}… does not match the manifest ({entry.sha256[:12]}…)")
    scenario = decode_file(blob, path)
    if scenario.id != entry.id:
        raise DatasetError(f"{path}: holds scenario '{scenario.id}', but the manifest lists it as '{entry.id}'")
    return scenario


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


def load_scenario(path: Path | str, scenario_id: str | None = None, limits: ImportLimits = DEFAULT_LIMITS) -> Scenario:
    """Load one scenario from a .pb file, a ScenarioNet .pkl, or a dataset folder (+ id).

    With a dataset folder and no id, the first scenario of the manifest is returned.
    """
    path = Path(path)
    if path.is_dir():
        manifest = read_manifest(path)
        if not manifest.entries:
            raise DatasetError(f"{path}: dataset is empty")
        entry = manifest.entry(scenario_id) if scenario_id else manifest.entries[0]
        return read_entry(path, entry, limits)
    if not path.exists():
        raise DatasetError(f"{path}: no such file or folder")
    if path.suffix == ".pb":
        try:
            check_count(str(path), "file size in bytes", path.stat().st_size, "max_file_bytes", limits)
            blob = path.read_bytes()
        except OSError as exc:
            raise DatasetError(f"{path}: cannot read ({exc.strerror})") from exc
        return decode_file(blob, path)
    if path.suffix == ".pkl":
        from alignadv.scenario.scenarionet import read_scenarionet_file

        return read_scenarionet_file(path, limits)
    raise DatasetError(f"{path}: unknown scenario file type (expected .pb, .pkl or a dataset folder)")
