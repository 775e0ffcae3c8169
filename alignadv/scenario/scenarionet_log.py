"""One loaded ScenarioNet dict -> `SourceLog`: tracks, traffic lights, time and metadata, normalised.

Handles every track quirk of FORMAT.md in one place: Waymo layouts A/B/C (per-frame box as
(T,), (T, 1) or `size` (T, 3)); nuScenes float64 0/1 `valid`; unwrapped Waymo headings (wrapped to
[-pi, pi)); the swapped nuScenes ego box (length and width swapped when the SDC's length < width);
logs that are not 10 Hz are resampled (`resample.py`). The map is read by `scenarionet_map.py`,
the traffic lights (layouts A and B/C) by `scenarionet_lights.py`.
Agent box = median over valid frames of the per-frame (length, width, height). The current-frame
rule is applied here: current_index = max(metadata.current_time_index or 0, 10).

A `SourceLog` keeps the source's global frame and raw values at invalid frames (the route rule
needs them); `scenarionet.py` cuts, re-centres and zeroes them into `Scenario`s. Errors are
`ScenarioFormatError` naming the file; this module must never execute code from a file or write.
Every value from the file is read through the bounded helpers of `limits.py`, and every count that
sizes an allocation (tracks, frames before and after resampling) is checked against `ImportLimits`
first (`LimitExceededError`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import AlignADVError, ScenarioFormatError
from alignadv.scenario.limits import (
    DEFAULT_LIMITS,
    ImportLimits,
    as_int,
    check_alloc,
    check_count,
    describe_exception,
    numeric_array,
    text,
)
from alignadv.scenario.resample import resample_to_10hz
from alignadv.scenario.scenarionet_lights import parse_lights
from alignadv.scenario.scenarionet_map import SourceMap, parse_map, quantize
from alignadv.scenario.types import (
    DT,
    HISTORY_FRAMES,
    AgentType,
    wrap_angle,
)
from alignadv.scenario.unpickle import restricted_load

ROUTE_JUMP_M: float = 100.0
"""MetaDrive cuts the SDC reference trajectory at the first frame-to-frame jump above this (metres)."""
RESAMPLE_TOLERANCE_S: float = 1e-3
"""Logs whose median time step differs from DT by more than this (seconds) are resampled."""
ALIGNADV_METADATA_KEY = "alignadv_metadata"
"""ScenarioNet metadata key under which our exporter stores `Scenario.metadata` (restored on import)."""

STATIC_OBJECT_KINDS = frozenset({"TRAFFIC_CONE", "TRAFFIC_BARRIER", "TRAFFIC_OBJECT"})
"""Source track types that become AgentType.OTHER; the exact kind is kept in metadata["object_kinds"]
(JSON id -> kind) so the exporter writes it back (MetaDrive only spawns cones and barriers by name)."""

TRACK_TYPES: dict[str, AgentType] = {
    "VEHICLE": AgentType.VEHICLE,
    "PEDESTRIAN": AgentType.PEDESTRIAN,
    "CYCLIST": AgentType.CYCLIST,
    "TRAFFIC_CONE": AgentType.OTHER,
    "TRAFFIC_BARRIER": AgentType.OTHER,
    "TRAFFIC_OBJECT": AgentType.OTHER,
    "OTHER": AgentType.OTHER,
    "UNSET": AgentType.UNSET,
}


@dataclass(frozen=True)
class SourceLog:
    """One whole recording, normalised, in the source's global frame (before windowing/re-centring).

    position: float64[N, T, 2] m, raw (values at invalid frames kept: the route rule needs them).
    heading:  float64[N, T] rad, wrapped.   velocity: float64[N, T, 2] m/s.   valid: bool[N, T].
    size:     float32[N, 3] m.   types: int8[N] AgentType.   current_index: frame (rule applied).
    light_lane: int32[S] lane index or -1; light_stop: float64[S, 2] m; light_state: int8[S, T].
    """

    scenario_id: str
    source: str
    ids: tuple[str, ...]
    types: NDArray[np.int8]
    position: NDArray[np.float64]
    heading: NDArray[np.float64]
    velocity: NDArray[np.float64]
    size: NDArray[np.float32]
    valid: NDArray[np.bool_]
    sdc_index: int
    objects_of_interest: tuple[int, ...]
    current_index: int
    map: SourceMap
    light_ids: tuple[str, ...]
    light_lane: NDArray[np.int32]
    light_stop: NDArray[np.float64]
    light_state: NDArray[np.int8]
    metadata: dict[str, str]

    @property
    def num_frames(self) -> int:
        return int(self.valid.shape[1])


# --------------------------------------------------------------------------------------------
# tracks


def _frames(
    state: Mapping[str, Any], key: str, frames: int, cols: int, path: str, tid: str, limits: ImportLimits
) -> NDArray[np.float64]:
    """state[key] as float64[T, cols] (accepts (T,), (T, 1) and (T, >=cols))."""
    if key not in state:
        raise ScenarioFormatError(path, f"track {tid}: state has no '{key}'")
    arr = numeric_array(state[key], np.float64, f"track {tid}: state '{key}'", path, limits)
    arr = arr.reshape(arr.shape[0], -1) if arr.ndim >= 1 else arr.reshape(1, 1)
    if arr.shape[0] != frames or arr.shape[1] < cols:
        want = f"({frames}, {cols})"
        raise ScenarioFormatError(path, f"track {tid}: state '{key}' has shape {arr.shape}, expected {want}")
    return arr[:, :cols]


def _box(state: Mapping[str, Any], frames: int, path: str, tid: str, limits: ImportLimits) -> NDArray[np.float64]:
    """Per-frame (length, width, height), float64[T, 3]: `size` (layout C) or separate columns."""
    if "size" in state:
        return _frames(state, "size", frames, 3, path, tid, limits)
    cols = [
        _frames(state, k, frames, 1, path, tid, limits)[:, 0] if k in state else np.zeros(frames)
        for k in ("length", "width", "height")
    ]
    return np.stack(cols, axis=1)


def _wrap(heading: NDArray[np.float64]) -> NDArray[np.float64]:
    """Wrap to [-pi, pi), leaving already-wrapped values untouched so float32 round trips are exact."""
    return np.where(np.abs(heading) <= np.pi + 1e-6, heading, wrap_angle(heading))


def median_over_valid(box: NDArray[np.float64], valid: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Per-agent median over valid frames: box float[N, T, K], valid bool[N, T] -> float64[N, K] (0 if none)."""
    count = valid.sum(axis=1)
    ordered = np.sort(np.where(valid[..., None], box, np.inf), axis=1)  # valid values first, in order

    def at(index: NDArray[np.intp]) -> NDArray[np.float64]:
        return np.take_along_axis(ordered, index[:, None, None], axis=1)[:, 0]

    middle = (at(np.maximum(count - 1, 0) // 2) + at(count // 2)) / 2.0
    return np.where(count[:, None] > 0, middle, 0.0)


def _parse_tracks(tracks: Mapping[Any, Any], frames: int, path: str, limits: ImportLimits) -> dict[str, Any]:
    """All tracks as stacked arrays (see SourceLog); ids in insertion order."""
    if not isinstance(tracks, Mapping) or not tracks:
        raise ScenarioFormatError(path, "tracks is empty or not a dict")
    check_count(path, "tracks", len(tracks), "max_agents", limits)
    check_alloc(path, "track positions", (len(tracks), frames, 3), 8, limits)  # the largest stacked array
    ids, types, pos, head, vel, boxes, valid = [], [], [], [], [], [], []
    kinds: dict[str, str] = {}
    for key, track in tracks.items():
        tid = text(key, "track id", path)
        state = track.get("state") if isinstance(track, Mapping) else None
        if not isinstance(state, Mapping):
            raise ScenarioFormatError(path, f"track {tid}: no state dict")
        ids.append(tid)
        raw_type = text(track.get("type", ""), f"track {tid}: type", path)
        types.append(TRACK_TYPES.get(raw_type, AgentType.OTHER))
        if raw_type in STATIC_OBJECT_KINDS:
            kinds[tid] = raw_type
        valid.append(_frames(state, "valid", frames, 1, path, tid, limits)[:, 0] != 0)
        boxes.append(_box(state, frames, path, tid, limits))
        pos.append(_frames(state, "position", frames, 2, path, tid, limits))
        head.append(_frames(state, "heading", frames, 1, path, tid, limits)[:, 0])
        has_velocity = "velocity" in state
        vel.append(_frames(state, "velocity", frames, 2, path, tid, limits) if has_velocity else np.zeros((frames, 2)))
    mask = np.stack(valid)
    stacked = {"position": np.stack(pos), "heading": np.stack(head), "velocity": np.stack(vel)}
    for arr in stacked.values():  # garbage at invalid frames may be NaN: zero it
        arr[~np.isfinite(arr) & ~mask.reshape(mask.shape + (1,) * (arr.ndim - 2))] = 0.0
    stacked["position"] = quantize(stacked["position"])
    stacked["heading"] = _wrap(stacked["heading"])
    size = np.maximum(median_over_valid(np.stack(boxes), mask), 0.0)
    return {
        "ids": tuple(ids),
        "types": np.asarray(types, dtype=np.int8),
        "size": size.astype(np.float32),
        "valid": mask,
        "object_kinds": kinds,
        **stacked,
    }


# --------------------------------------------------------------------------------------------
# whole file


def _length(raw: Mapping[str, Any], path: str, limits: ImportLimits) -> int:
    frames = as_int(raw["length"], "length", path)
    if frames < 1:
        raise ScenarioFormatError(path, f"length {frames} < 1")
    check_count(path, "length (frames)", frames, "max_frames", limits)
    return frames


def _timestamps(metadata: Mapping[str, Any], frames: int, path: str, limits: ImportLimits) -> NDArray[np.float64]:
    """metadata.ts (float[T], seconds) or, without it, multiples of `sample_rate` (a step in seconds) or DT.

    The number of 10 Hz frames the times span is checked against `max_frames` before any resampling.
    """
    if metadata.get("ts") is not None:
        ts = numeric_array(metadata["ts"], np.float64, "metadata.ts", path, limits).reshape(-1)
        if len(ts) != frames:
            raise ScenarioFormatError(path, f"metadata.ts has {len(ts)} entries for {frames} frames")
    else:
        step = metadata.get("sample_rate") or DT
        if isinstance(step, bool) or not isinstance(step, int | float | np.number) or not 0 < float(step) < 1e6:
            raise ScenarioFormatError(path, f"metadata.sample_rate {str(step)[:40]!r} is not a step in (0, 1e6) s")
        ts = float(step) * np.arange(frames, dtype=np.float64)
    if not np.all(np.isfinite(ts)):
        raise ScenarioFormatError(path, "metadata.ts has non-finite times")
    if len(ts) > 1 and np.any(np.diff(ts) <= 0):
        raise ScenarioFormatError(path, "metadata.ts is not strictly increasing")
    span = float(ts[-1] - ts[0]) if len(ts) else 0.0
    check_count(path, "frames at 10 Hz", int(span / DT) + 1, "max_frames", limits)
    return ts


def _layout(tracks: Mapping[Any, Any], source: str) -> str:
    """Converter generation (FORMAT.md): C has `size`, B has (T, 1) Waymo box columns, else A."""
    state = next(iter(tracks.values()))["state"]
    if "size" in state:
        return "C"
    if source != "nuscenes" and getattr(state.get("length"), "ndim", 0) == 2:
        return "B"
    return "A"


MAX_METADATA_ENTRIES = 1000
"""Entries of an exported scenario's own metadata (`alignadv_metadata`) taken from a file."""


def _describe(raw: Mapping[str, Any], path: str, source: str, layout: str, extra: dict[str, Any]) -> dict[str, str]:
    """Scenario.metadata (str -> str); a file our exporter wrote carries its scenario's own metadata."""
    metadata = raw["metadata"]
    own = metadata.get(ALIGNADV_METADATA_KEY)
    if isinstance(own, Mapping):
        if len(own) > MAX_METADATA_ENTRIES:
            too_many = f"{ALIGNADV_METADATA_KEY} has {len(own):,} entries (> {MAX_METADATA_ENTRIES})"
            raise ScenarioFormatError(path, too_many)
        keys = [text(k, "metadata key", path) for k in own]
        return {k: text(v, f"metadata {k[:40]}", path) for k, v in zip(keys, own.values(), strict=True)}
    version = text(raw.get("version", ""), "version", path)
    out = {"dataset": source, "version": version, "source_file": Path(path).name, "layout": layout}
    for key, name in (("source_file", "original_source_file"), ("map", "map"), ("date", "date")):
        if metadata.get(key) is not None:
            out[name] = text(metadata[key], f"metadata.{key}", path)
    for key in ("coordinate", "scenario_token", "scenario_id"):
        if metadata.get(key) is not None:
            out[key] = text(metadata[key], f"metadata.{key}", path)
    out.update({k: str(v) for k, v in extra.items()})
    return out


def _sdc_and_interest(
    metadata: Mapping[str, Any], ids: tuple[str, ...], path: str, limits: ImportLimits
) -> tuple[int, tuple[int, ...]]:
    sdc_id = text(metadata.get("sdc_id", ""), "metadata.sdc_id", path)
    if sdc_id not in ids:
        raise ScenarioFormatError(path, f"metadata.sdc_id {sdc_id[:80]!r} is not a track id")
    position = {tid: i for i, tid in enumerate(ids)}
    listed = metadata.get("objects_of_interest") or ()
    if not isinstance(listed, list | tuple | set | np.ndarray):
        raise ScenarioFormatError(path, f"metadata.objects_of_interest is {type(listed).__name__}, not a list")
    check_count(path, "objects_of_interest", len(listed), "max_agents", limits)
    names = [text(t, "metadata.objects_of_interest", path) for t in listed]
    return position[sdc_id], tuple(position[t] for t in names if t in position)


def _to_10hz(arrays: dict[str, Any], lights: dict[str, Any], ts: NDArray[np.float64], source_current: int) -> int:
    # (`_timestamps` has checked the 10 Hz frame count against max_frames)
    """Resample `arrays`/`lights` in place when the step is not DT; returns current_index on the new grid."""
    step = float(np.median(np.diff(ts))) if len(ts) > 1 else DT
    if abs(step - DT) <= RESAMPLE_TOLERANCE_S:
        return source_current
    out = resample_to_10hz(
        ts, arrays["position"], arrays["heading"], arrays["velocity"], arrays["valid"], lights["light_state"]
    )
    arrays.update(position=out.position, heading=out.heading, velocity=out.velocity, valid=out.valid)
    lights["light_state"] = out.light_state
    arrays["resampled_from_dt_s"] = f"{step:.6g}"
    t_current = ts[min(source_current, len(ts) - 1)]
    return round(float(t_current - ts[0]) / DT)


def parse_source_log(raw: Mapping[str, Any], path: str, limits: ImportLimits = DEFAULT_LIMITS) -> SourceLog:
    """Normalise one loaded ScenarioNet dict (see FORMAT.md) into a `SourceLog`."""
    missing = {"id", "length", "tracks", "map_features", "metadata"} - set(raw)
    if missing:
        raise ScenarioFormatError(path, f"missing top-level keys {sorted(missing)}")
    metadata, frames = raw["metadata"], _length(raw, path, limits)
    if not isinstance(metadata, Mapping):
        raise ScenarioFormatError(path, "metadata is not a dict")
    source = text(metadata.get("dataset") or "unknown", "metadata.dataset", path)
    scenario_id = text(raw["id"], "id", path)
    ts = _timestamps(metadata, frames, path, limits)
    arrays = _parse_tracks(raw["tracks"], frames, path, limits)
    road = parse_map(raw["map_features"], path, limits)
    lights = parse_lights(raw.get("dynamic_map_states"), frames, road.lane_index(), path, limits)
    source_current = as_int(metadata.get("current_time_index") or 0, "metadata.current_time_index", path)
    current = max(_to_10hz(arrays, lights, ts, source_current), HISTORY_FRAMES)
    if current >= arrays["valid"].shape[1]:
        have = arrays["valid"].shape[1]
        raise ScenarioFormatError(path, f"{have} frames at 10 Hz: need more than {HISTORY_FRAMES} (1 s of history)")
    sdc, interest = _sdc_and_interest(metadata, arrays["ids"], path, limits)
    if arrays["size"][sdc, 0] < arrays["size"][sdc, 1]:  # nuScenes ego box is stored as width x length
        arrays["size"][sdc, :2] = arrays["size"][sdc, 1::-1].copy()
    kinds = arrays.pop("object_kinds")
    extra = {
        **({"object_kinds": json.dumps(kinds, sort_keys=True)} if kinds else {}),
        "source_current_time_index": source_current,
        "source_frames": frames,
        "dropped_lane_refs": road.dropped_lane_refs,
        "skipped_map_features": road.skipped_features,
        "lights_without_lane": lights.pop("lights_without_lane"),
    }
    if "resampled_from_dt_s" in arrays:
        extra["resampled_from_dt_s"] = arrays.pop("resampled_from_dt_s")
    return SourceLog(
        scenario_id=scenario_id,
        source=source,
        sdc_index=sdc,
        objects_of_interest=interest,
        current_index=current,
        map=road,
        metadata=_describe(raw, path, source, _layout(raw["tracks"], source), extra),
        **arrays,
        **lights,
    )


def load_source_log(path: str | Path, limits: ImportLimits = DEFAULT_LIMITS) -> SourceLog:
    """Restricted-unpickle `path` and normalise it; raises only project errors (naming the file)."""
    return parse_source_dict(restricted_load(path, limits), str(path), limits)


def parse_source_dict(raw: Mapping[str, Any], path: str, limits: ImportLimits = DEFAULT_LIMITS) -> SourceLog:
    """`parse_source_log` turning any unexpected failure into a ScenarioFormatError naming `path`."""
    try:
        return parse_source_log(raw, path, limits)
    except AlignADVError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError, RecursionError) as exc:
        raise ScenarioFormatError(path, f"unexpected layout ({describe_exception(exc)})") from exc
