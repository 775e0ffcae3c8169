"""One loaded ScenarioNet dict -> `SourceLog`: tracks, traffic lights, time and metadata, normalised.

Handles every track/light quirk of FORMAT.md in one place: Waymo layouts A/B/C (per-frame box as
(T,), (T, 1) or `size` (T, 3)); nuScenes float64 0/1 `valid`; unwrapped Waymo headings (wrapped to
[-pi, pi)); the swapped nuScenes ego box (length and width swapped when the SDC's length < width);
traffic lights in layout A (strings, top-level `lane` and `stop_point`) and B/C (Waymo int codes,
per-frame `lane`/`stop_point`: the most common non-zero lane and its first stop point are used);
logs that are not 10 Hz are resampled (`resample.py`). The map is read by `scenarionet_map.py`.
Agent box = median over valid frames of the per-frame (length, width, height). The current-frame
rule is applied here: current_index = max(metadata.current_time_index or 0, 10).

A `SourceLog` keeps the source's global frame and raw values at invalid frames (the route rule
needs them); `scenarionet.py` cuts, re-centres and zeroes them into `Scenario`s. Errors are
`ScenarioFormatError` naming the file; this module must never execute code from a file or write.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import AlignADVError, ScenarioFormatError
from alignadv.scenario.resample import resample_to_10hz
from alignadv.scenario.scenarionet_map import SourceMap, as_points, parse_map, quantize
from alignadv.scenario.types import (
    DT,
    HISTORY_FRAMES,
    AgentType,
    LightState,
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
LIGHT_STATE_CODES: dict[str | None, LightState] = {
    **{f"LANE_STATE_{s.name}": s for s in LightState},
    None: LightState.UNKNOWN,
    "TRAFFIC_LIGHT_UNKNOWN": LightState.UNKNOWN,
    "TRAFFIC_LIGHT_RED": LightState.STOP,
    "TRAFFIC_LIGHT_YELLOW": LightState.CAUTION,
    "TRAFFIC_LIGHT_GREEN": LightState.GO,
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


def _frames(state: Mapping[str, Any], key: str, frames: int, cols: int, path: str, tid: str) -> NDArray[np.float64]:
    """state[key] as float64[T, cols] (accepts (T,), (T, 1) and (T, >=cols))."""
    try:
        arr = np.asarray(state[key], dtype=np.float64)
    except KeyError:
        raise ScenarioFormatError(path, f"track {tid}: state has no '{key}'") from None
    except (TypeError, ValueError) as exc:
        raise ScenarioFormatError(path, f"track {tid}: state '{key}' is not numeric ({exc})") from exc
    arr = arr.reshape(arr.shape[0], -1) if arr.ndim >= 1 else arr.reshape(1, 1)
    if arr.shape[0] != frames or arr.shape[1] < cols:
        want = f"({frames}, {cols})"
        raise ScenarioFormatError(path, f"track {tid}: state '{key}' has shape {arr.shape}, expected {want}")
    return arr[:, :cols]


def _box(state: Mapping[str, Any], frames: int, path: str, tid: str) -> NDArray[np.float64]:
    """Per-frame (length, width, height), float64[T, 3]: `size` (layout C) or separate columns."""
    if "size" in state:
        return _frames(state, "size", frames, 3, path, tid)
    cols = [
        _frames(state, k, frames, 1, path, tid)[:, 0] if k in state else np.zeros(frames)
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


def _parse_tracks(tracks: Mapping[Any, Any], frames: int, path: str) -> dict[str, Any]:
    """All tracks as stacked arrays (see SourceLog); ids in insertion order."""
    if not isinstance(tracks, Mapping) or not tracks:
        raise ScenarioFormatError(path, "tracks is empty or not a dict")
    ids, types, pos, head, vel, boxes, valid = [], [], [], [], [], [], []
    kinds: dict[str, str] = {}
    for key, track in tracks.items():
        tid = str(key)
        state = track.get("state") if isinstance(track, Mapping) else None
        if not isinstance(state, Mapping):
            raise ScenarioFormatError(path, f"track {tid}: no state dict")
        ids.append(tid)
        raw_type = str(track.get("type", ""))
        types.append(TRACK_TYPES.get(raw_type, AgentType.OTHER))
        if raw_type in STATIC_OBJECT_KINDS:
            kinds[tid] = raw_type
        valid.append(_frames(state, "valid", frames, 1, path, tid)[:, 0] != 0)
        boxes.append(_box(state, frames, path, tid))
        pos.append(_frames(state, "position", frames, 2, path, tid))
        head.append(_frames(state, "heading", frames, 1, path, tid)[:, 0])
        vel.append(_frames(state, "velocity", frames, 2, path, tid) if "velocity" in state else np.zeros((frames, 2)))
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
# traffic lights


_MAX_LIGHT_CODE = int(max(LightState))


def _light_codes(raw: Any, frames: int, path: str, lid: str) -> NDArray[np.int8]:
    """Per-frame light states (strings, None or Waymo int codes) as int8[T] LightState codes."""
    values = list(raw) if raw is not None else []
    if len(values) != frames:
        raise ScenarioFormatError(path, f"traffic light {lid}: {len(values)} states for {frames} frames")
    try:
        codes = [
            v if isinstance(v, int) else LIGHT_STATE_CODES[v] if v is None or isinstance(v, str) else int(v)
            for v in values
        ]
    except KeyError as exc:
        raise ScenarioFormatError(path, f"traffic light {lid}: unknown state {exc.args[0]!r}") from None
    except (TypeError, ValueError) as exc:
        raise ScenarioFormatError(path, f"traffic light {lid}: state is not a code or name ({exc})") from exc
    out = np.asarray(codes, dtype=np.int64)
    if out.size and (out.min() < 0 or out.max() > _MAX_LIGHT_CODE):
        raise ScenarioFormatError(path, f"traffic light {lid}: state code outside the Waymo enum 0..{_MAX_LIGHT_CODE}")
    return out.astype(np.int8)


def _light_lane_and_stop(light: Mapping[str, Any], frames: int, path: str, lid: str) -> tuple[str | None, Any]:
    """(controlled lane id or None, stop point) for layout A (top level) or B/C (per frame)."""
    if "lane" in light:
        stop = light.get("stop_point")
        return str(light["lane"]), stop if stop is not None else ()
    state = light.get("state", {})
    lanes = np.asarray(state.get("lane", np.zeros(frames)), dtype=np.int64).reshape(-1)
    nonzero = lanes[lanes != 0]
    if not nonzero.size:
        return None, ()
    lane = Counter(nonzero.tolist()).most_common(1)[0][0]
    stops = np.asarray(state.get("stop_point", np.zeros((frames, 3))), dtype=np.float64).reshape(len(lanes), -1)
    return str(lane), stops[int(np.argmax(lanes == lane))]


def _parse_lights(states: Any, frames: int, lane_index: dict[str, int], path: str) -> dict[str, Any]:
    ids, lanes, stops, codes = [], [], [], []
    missing = 0
    for key, light in (states or {}).items():
        lid = str(key)
        if not isinstance(light, Mapping):
            raise ScenarioFormatError(path, f"traffic light {lid}: not a dict")
        lane, stop = _light_lane_and_stop(light, frames, path, lid)
        stop_xy = as_points(stop, f"traffic light {lid} stop_point", path)
        ids.append(lid)
        lanes.append(lane_index.get(lane, -1) if lane is not None else -1)
        missing += lanes[-1] < 0
        stops.append(stop_xy[0] if len(stop_xy) else np.zeros(2))
        codes.append(_light_codes(light.get("state", {}).get("object_state"), frames, path, lid))
    return {
        "light_ids": tuple(ids),
        "light_lane": np.asarray(lanes, dtype=np.int32),
        "light_stop": np.asarray(stops, dtype=np.float64).reshape(-1, 2),
        "light_state": np.asarray(codes, dtype=np.int8).reshape(-1, frames),
        "lights_without_lane": missing,
    }


# --------------------------------------------------------------------------------------------
# whole file


def _length(raw: Mapping[str, Any], path: str) -> int:
    try:
        frames = int(raw["length"])
    except (KeyError, TypeError, ValueError):
        raise ScenarioFormatError(path, "missing or non-integer 'length'") from None
    if frames < 1:
        raise ScenarioFormatError(path, f"length {frames} < 1")
    return frames


def _timestamps(metadata: Mapping[str, Any], frames: int, path: str) -> NDArray[np.float64]:
    """metadata.ts (float[T], seconds) or, without it, multiples of `sample_rate` (a step in seconds) or DT."""
    if metadata.get("ts") is not None:
        ts = np.asarray(metadata["ts"], dtype=np.float64).reshape(-1)
        if len(ts) != frames:
            raise ScenarioFormatError(path, f"metadata.ts has {len(ts)} entries for {frames} frames")
        return ts
    step = float(metadata.get("sample_rate") or DT)
    return step * np.arange(frames, dtype=np.float64)


def _layout(tracks: Mapping[Any, Any], source: str) -> str:
    """Converter generation (FORMAT.md): C has `size`, B has (T, 1) Waymo box columns, else A."""
    state = next(iter(tracks.values()))["state"]
    if "size" in state:
        return "C"
    if source != "nuscenes" and np.ndim(state.get("length", ())) == 2:
        return "B"
    return "A"


def _describe(raw: Mapping[str, Any], path: str, source: str, layout: str, extra: dict[str, Any]) -> dict[str, str]:
    """Scenario.metadata (str -> str); a file our exporter wrote carries its scenario's own metadata."""
    metadata = raw["metadata"]
    if isinstance(metadata.get(ALIGNADV_METADATA_KEY), Mapping):
        return {str(k): str(v) for k, v in metadata[ALIGNADV_METADATA_KEY].items()}
    out = {"dataset": source, "version": str(raw.get("version", "")), "source_file": Path(path).name, "layout": layout}
    for key, name in (("source_file", "original_source_file"), ("map", "map"), ("date", "date")):
        if metadata.get(key) is not None:
            out[name] = str(metadata[key])
    for key in ("coordinate", "scenario_token", "scenario_id"):
        if metadata.get(key) is not None:
            out[key] = str(metadata[key])
    out.update({k: str(v) for k, v in extra.items()})
    return out


def _sdc_and_interest(metadata: Mapping[str, Any], ids: tuple[str, ...], path: str) -> tuple[int, tuple[int, ...]]:
    sdc_id = str(metadata.get("sdc_id", ""))
    if sdc_id not in ids:
        raise ScenarioFormatError(path, f"metadata.sdc_id {sdc_id!r} is not a track id")
    position = {tid: i for i, tid in enumerate(ids)}
    interest = tuple(position[str(t)] for t in (metadata.get("objects_of_interest") or ()) if str(t) in position)
    return position[sdc_id], interest


def _to_10hz(arrays: dict[str, Any], lights: dict[str, Any], ts: NDArray[np.float64], source_current: int) -> int:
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


def parse_source_log(raw: Mapping[str, Any], path: str) -> SourceLog:
    """Normalise one loaded ScenarioNet dict (see FORMAT.md) into a `SourceLog`."""
    missing = {"id", "length", "tracks", "map_features", "metadata"} - set(raw)
    if missing:
        raise ScenarioFormatError(path, f"missing top-level keys {sorted(missing)}")
    metadata, frames = raw["metadata"], _length(raw, path)
    if not isinstance(metadata, Mapping):
        raise ScenarioFormatError(path, "metadata is not a dict")
    source = str(metadata.get("dataset") or "unknown")
    arrays = _parse_tracks(raw["tracks"], frames, path)
    road = parse_map(raw["map_features"], path)
    lights = _parse_lights(raw.get("dynamic_map_states"), frames, road.lane_index(), path)
    ts = _timestamps(metadata, frames, path)
    if len(ts) > 1 and np.any(np.diff(ts) <= 0):
        raise ScenarioFormatError(path, "metadata.ts is not strictly increasing")
    source_current = int(metadata.get("current_time_index") or 0)
    current = max(_to_10hz(arrays, lights, ts, source_current), HISTORY_FRAMES)
    if current >= arrays["valid"].shape[1]:
        have = arrays["valid"].shape[1]
        raise ScenarioFormatError(path, f"{have} frames at 10 Hz: need more than {HISTORY_FRAMES} (1 s of history)")
    sdc, interest = _sdc_and_interest(metadata, arrays["ids"], path)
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
        scenario_id=str(raw["id"]),
        source=source,
        sdc_index=sdc,
        objects_of_interest=interest,
        current_index=current,
        map=road,
        metadata=_describe(raw, path, source, _layout(raw["tracks"], source), extra),
        **arrays,
        **lights,
    )


def load_source_log(path: str | Path) -> SourceLog:
    """Restricted-unpickle `path` and normalise it; raises only project errors (naming the file)."""
    raw = restricted_load(path)
    try:
        return parse_source_log(raw, str(path))
    except AlignADVError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise ScenarioFormatError(str(path), f"unexpected layout ({type(exc).__name__}: {exc})") from exc
