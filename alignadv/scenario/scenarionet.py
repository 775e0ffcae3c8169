"""Import real ScenarioNet / MetaDrive scenario pickles as `Scenario`s (files, folders, datasets).

`read_scenarionet_file` turns one file into one `Scenario`; `import_scenarionet` reads a folder tree
of `*.pkl` or a ScenarioNet dataset (`dataset_summary.pkl` + `dataset_mapping.pkl`, both loaded with
the restricted unpickler) and reports every file it refuses, with a one-line reason, instead of
stopping (`ImportResult.partial`). Every file is bounded by `ImportLimits` (size, agents, frames,
map points, nesting, allocations); a summary or mapping must be dicts whose entries name files
inside the folder; a folder that is the unfinished output of a killed write, or an AlignADV export
whose `alignadv_export.json` lists files that are missing (e.g. no `dataset_summary.pkl`), is
refused as incomplete. All loading goes through `unpickle.restricted_load`; this module must never
call plain `pickle.load`, run code from a file, or write anything.

Frame rule (shared with `scenarionet_log.py`): current_index = max(metadata.current_time_index or
0, 10), i.e. 1 s = 10 frames of history; frames before current_index - 10 are dropped, so an
imported scenario has current_index = 10. Re-centring: origin = the SDC's xy at current_index
(float64); every coordinate (agents, map, traffic lights, route) is stored minus origin, and values
at invalid frames are 0. Route = the SDC's xy over all kept frames (valid or not), cut at the first
jump > 100 m between consecutive frames, keeping the frames before that jump (MetaDrive's
`parse_full_trajectory`); at least the first point is kept.

Windows (`window=True`): a long recording is cut into paper-length windows of `window_frames` = 91
frames (10 history + current + 80 future) starting every `stride` = 80 frames, ids `<id>_w<k>`;
agents never valid inside a window are left out; a window whose SDC moves less than
`min_sdc_motion_m` over its future (summed xy displacement over valid frames from current_index on),
or is not valid at its current frame, is skipped and counted. A recording shorter than one window
gives one window with all its frames.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import AlignADVError, DatasetError, ScenarioFormatError
from alignadv.scenario.folders import is_temp_folder
from alignadv.scenario.limits import DEFAULT_LIMITS, ImportLimits
from alignadv.scenario.scenarionet_log import ROUTE_JUMP_M, SourceLog, load_source_log, parse_source_dict
from alignadv.scenario.types import HISTORY_FRAMES, Agents, Scenario, TrafficLights
from alignadv.scenario.unpickle import restricted_load, restricted_loads_dict

SUMMARY_FILE = "dataset_summary.pkl"
MAPPING_FILE = "dataset_mapping.pkl"
EXPORT_MARKER = "alignadv_export.json"
"""Written by `scenarionet_export` into every export: format, version and the files it holds."""
PAPER_WINDOW_FRAMES = 91
"""10 history frames + the current frame + 80 future frames (9.1 s at 10 Hz), the paper's scenario length."""
PAPER_WINDOW_STRIDE = 80


@dataclass
class ImportResult:
    """Outcome of `import_scenarionet`.

    scenarios:       imported scenarios, in file order (windows in time order).
    refused:         (file, one-line reason) for every file that could not be imported.
    windows_skipped: windows left out (SDC nearly static over the future, or not valid at current).
    skipped:         (window id, reason) for each skipped window.
    files:           number of scenario files looked at.
    partial:         some files were refused but others imported (the CLI exits with its "partial" code).
    """

    scenarios: list[Scenario] = field(default_factory=list)
    refused: list[tuple[str, str]] = field(default_factory=list)
    windows_skipped: int = 0
    skipped: list[tuple[str, str]] = field(default_factory=list)
    files: int = 0

    @property
    def partial(self) -> bool:
        return bool(self.refused) and bool(self.scenarios)

    def report(self) -> dict[str, object]:
        """A JSON-ready summary (for a dataset manifest's report)."""
        return {
            "files": self.files,
            "imported": len(self.scenarios),
            "refused": [{"file": f, "reason": r} for f, r in self.refused],
            "windows_skipped": self.windows_skipped,
            "skipped_windows": [{"id": i, "reason": r} for i, r in self.skipped],
        }


# --------------------------------------------------------------------------------------------
# one file


def reference_route(sdc_xy: NDArray[np.float64]) -> NDArray[np.float64]:
    """MetaDrive's `parse_full_trajectory`: float64[T, 2] positions cut before the first > 100 m jump."""
    jumps = np.flatnonzero(np.linalg.norm(np.diff(sdc_xy, axis=0), axis=1) > ROUTE_JUMP_M)
    end = int(jumps[0]) if len(jumps) else len(sdc_xy)
    return sdc_xy[: max(end, 1)]


def sdc_path_length(position: NDArray[np.floating], valid: NDArray[np.bool_]) -> float:
    """Summed xy displacement (metres) between consecutive valid frames of one track (float[T, 2], bool[T])."""
    xy = np.asarray(position, dtype=np.float64)[np.asarray(valid, dtype=bool)]
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()) if len(xy) > 1 else 0.0


def log_to_scenario(
    log: SourceLog, start: int, stop: int, *, scenario_id: str | None = None, keep_unseen: bool = True
) -> Scenario:
    """Frames [start, stop) of `log` as a re-centred Scenario with current_index = log-frame start + 10.

    keep_unseen=False leaves out agents with no valid frame in the span (never the SDC).
    """
    span = slice(start, stop)
    current = min(HISTORY_FRAMES, stop - start - 1)
    valid = log.valid[:, span]
    keep = np.ones(len(log.ids), dtype=bool) if keep_unseen else np.asarray(valid.any(axis=1), dtype=bool)
    keep[log.sdc_index] = True
    index = np.flatnonzero(keep)
    new_index = {int(old): new for new, old in enumerate(index)}
    valid = valid[index]
    origin = log.position[log.sdc_index, start + current].copy()
    mask = valid[..., None]
    agents = Agents(
        ids=tuple(log.ids[i] for i in index),
        type=log.types[index],
        position=np.where(mask, log.position[index, span] - origin, 0.0),
        heading=np.where(valid, log.heading[index, span], 0.0),
        velocity=np.where(mask, log.velocity[index, span], 0.0),
        size=log.size[index],
        valid=valid,
    )
    lights = TrafficLights(log.light_ids, log.light_lane, log.light_stop - origin, log.light_state[:, span])
    metadata = dict(log.metadata)
    if start:
        metadata["first_source_frame"] = str(start)
    return Scenario(
        id=scenario_id or log.scenario_id,
        source=log.source,
        agents=agents,
        sdc_index=new_index[log.sdc_index],
        current_index=current,
        map=log.map.to_road_map(origin),
        traffic_lights=lights,
        route=reference_route(log.position[log.sdc_index, span]) - origin,
        objects_of_interest=tuple(new_index[i] for i in log.objects_of_interest if i in new_index),
        origin=origin,
        metadata=metadata,
    )


def _validated(path: Path, log: SourceLog, start: int, stop: int, scenario_id: str | None = None) -> Scenario:
    """`log_to_scenario`, turning a contract violation into a ScenarioFormatError naming the file."""
    try:
        return log_to_scenario(log, start, stop, scenario_id=scenario_id, keep_unseen=scenario_id is None)
    except ScenarioFormatError:
        raise
    except AlignADVError as exc:
        raise ScenarioFormatError(str(path), str(exc)) from exc


def read_scenarionet_file(path: str | Path, limits: ImportLimits = DEFAULT_LIMITS) -> Scenario:
    """One ScenarioNet pickle -> one Scenario (the frame, re-centring and route rules of this module).

    Raises UnsafePickleError for a forbidden global, LimitExceededError for a file over `limits`,
    ScenarioFormatError for anything unreadable (all naming the file).
    """
    path = Path(path)
    log = load_source_log(path, limits)
    start = log.current_index - HISTORY_FRAMES
    return _validated(path, log, start, log.num_frames)


def read_scenarionet_bytes(data: bytes, name: str, limits: ImportLimits = DEFAULT_LIMITS) -> Scenario:
    """`read_scenarionet_file` for bytes that did not come from a file (an upload); `name` names them."""
    log = parse_source_dict(restricted_loads_dict(data, name, limits), name, limits)
    return _validated(Path(name), log, log.current_index - HISTORY_FRAMES, log.num_frames)


def windowed_scenarios(
    log: SourceLog, path: Path, *, window_frames: int, stride: int, min_sdc_motion_m: float
) -> tuple[list[Scenario], list[tuple[str, str]]]:
    """Cut `log` into windows (see the module docstring); returns (scenarios, [(id, skip reason)])."""
    first = log.current_index - HISTORY_FRAMES
    starts = list(range(first, log.num_frames - window_frames + 1, stride)) or [first]
    out: list[Scenario] = []
    skipped: list[tuple[str, str]] = []
    for k, start in enumerate(starts):
        wid = f"{log.scenario_id}_w{k}"
        stop = min(start + window_frames, log.num_frames)
        current = start + HISTORY_FRAMES
        sdc_valid = log.valid[log.sdc_index, current:stop]
        if not log.valid[log.sdc_index, current]:
            skipped.append((wid, "SDC not valid at the current frame"))
            continue
        motion = sdc_path_length(log.position[log.sdc_index, current:stop], sdc_valid)
        if motion < min_sdc_motion_m:
            skipped.append((wid, f"SDC moves {motion:.2f} m over the future (< {min_sdc_motion_m} m)"))
            continue
        scenario = _validated(path, log, start, stop, scenario_id=wid)
        extra = {"window": str(k), "parent_id": log.scenario_id}
        out.append(scenario.replace(metadata=dict(scenario.metadata) | extra))
    return out, skipped


# --------------------------------------------------------------------------------------------
# folders and datasets


def check_complete(src_dir: Path) -> None:
    """Refuse (DatasetError) a folder that is the unfinished output of a write."""
    if is_temp_folder(src_dir):
        raise DatasetError(f"{src_dir}: the temporary folder of an unfinished (killed) write; refusing to import it")
    marker = src_dir / EXPORT_MARKER
    if marker.is_file():
        try:
            doc = json.loads(marker.read_text(encoding="utf-8")) if marker.stat().st_size < 64 << 20 else None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
            doc = None
        listed = doc.get("files") if isinstance(doc, dict) else None
        if not isinstance(listed, list) or not all(isinstance(n, str) and "/" not in n for n in listed):
            raise DatasetError(f"{marker}: malformed export marker; refusing an export that cannot be checked")
        absent = [n for n in [*listed, SUMMARY_FILE, MAPPING_FILE] if not (src_dir / n).is_file()]
        if absent:
            raise DatasetError(f"{src_dir}: incomplete export ({len(absent)} listed file(s) missing, e.g. {absent[0]})")
    elif (src_dir / MAPPING_FILE).is_file() and not (src_dir / SUMMARY_FILE).is_file():
        raise DatasetError(f"{src_dir}: incomplete ScenarioNet dataset ({MAPPING_FILE} without {SUMMARY_FILE})")


def _listed_path(src_dir: Path, name: Any, folder: Any) -> Path | None:
    """src_dir / folder / name when both are plain text that stays inside src_dir, else None."""
    if not isinstance(name, str) or not isinstance(folder, str | None) or "/" in name or "\\" in name:
        return None
    path = (src_dir / (folder or "") / name).resolve()
    return path if path.is_relative_to(src_dir.resolve()) else None


def list_scenario_files(
    src_dir: Path, limits: ImportLimits = DEFAULT_LIMITS
) -> tuple[list[Path], list[tuple[str, str]]]:
    """Scenario files under `src_dir`: from a ScenarioNet dataset's summary + mapping, else every *.pkl.

    Returns (files, [(file, reason)] for files the summary lists but that are missing or unsafe).
    """
    summary_path, mapping_path = src_dir / SUMMARY_FILE, src_dir / MAPPING_FILE
    if not summary_path.is_file():
        skip = {SUMMARY_FILE, MAPPING_FILE}
        return sorted(p for p in src_dir.rglob("*.pkl") if p.name not in skip and p.is_file()), []
    summary = restricted_load(summary_path, limits)
    mapping = restricted_load(mapping_path, limits) if mapping_path.is_file() else {}
    files, missing = [], []
    for name in summary:
        path = _listed_path(src_dir, name, mapping.get(name, ""))
        if path is None:
            missing.append((f"{src_dir}/{str(name)[:80]!r}", f"{SUMMARY_FILE} names a file outside the folder"))
        elif path.is_file():
            files.append(path)
        else:
            missing.append((str(path), f"listed in {SUMMARY_FILE} but missing"))
    return files, missing


def import_scenarionet(
    src_dir: str | Path,
    *,
    window: bool = False,
    window_frames: int = PAPER_WINDOW_FRAMES,
    stride: int = PAPER_WINDOW_STRIDE,
    min_sdc_motion_m: float = 2.0,
    progress: Callable[[list[Path], int], Iterable[Path]] | None = None,
    limits: ImportLimits = DEFAULT_LIMITS,
) -> ImportResult:
    """Import every scenario file under `src_dir` (folder tree or ScenarioNet dataset).

    A refused, broken or over-limit file is reported in `refused` and the import goes on.
    `progress`, if given, wraps the file list: progress(files, total) -> iterable (e.g. around
    `alignadv.cli.common.track`). Raises DatasetError when `src_dir` is not a folder or is an
    incomplete write (`check_complete`).
    """
    if window_frames <= HISTORY_FRAMES or stride < 1:
        raise DatasetError(f"window_frames must exceed {HISTORY_FRAMES} and stride must be >= 1")
    src = Path(src_dir)
    if not src.is_dir():
        raise DatasetError(f"{src}: no such folder")
    check_complete(src)
    files, missing = list_scenario_files(src, limits)
    result = ImportResult(refused=list(missing), files=len(files) + len(missing))
    seen: dict[str, str] = {}
    iterable = progress(files, len(files)) if progress is not None else files
    for path in iterable:
        try:
            scenarios = _import_file(path, result, window, window_frames, stride, min_sdc_motion_m, limits)
        except AlignADVError as exc:
            result.refused.append((str(path), _one_line(exc, path)))
            continue
        for s in scenarios:
            if s.id in seen:
                result.refused.append((str(path), f"duplicate scenario id {s.id!r} (already from {seen[s.id]})"))
                continue
            seen[s.id] = str(path)
            result.scenarios.append(s)
    return result


def _import_file(
    path: Path, result: ImportResult, window: bool, window_frames: int, stride: int, min_motion: float,
    limits: ImportLimits,
) -> list[Scenario]:  # fmt: skip
    if not window:
        return [read_scenarionet_file(path, limits)]
    log = load_source_log(path, limits)
    scenarios, skipped = windowed_scenarios(
        log, path, window_frames=window_frames, stride=stride, min_sdc_motion_m=min_motion
    )
    result.windows_skipped += len(skipped)
    result.skipped.extend(skipped)
    return scenarios


def _one_line(exc: AlignADVError, path: Path) -> str:
    """The error message without the leading file name (the report already names the file)."""
    text = str(exc).replace(f"{path}: ", "", 1)
    return f"{type(exc).__name__}: {' '.join(text.split())}"
