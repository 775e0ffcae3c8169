"""`Scenario` -> ScenarioNet pickles that MetaDrive 0.4.3's ScenarioEnv replays (layout A).

`scenario_to_scenarionet` builds the dict MetaDrive's reader expects (checked against
`ScenarioDescription.sanity_check`, `ScenarioMapManager`, `ScenarioLightManager` and `ScenarioLane`
of MetaDrive 0.4.3): top keys id, version, length, tracks, dynamic_map_states, map_features,
metadata; per-track state position (T, 3) float32 (z = 0, origin added back), heading (T,),
velocity (T, 2), length/width/height (T,) float32 and valid (T,) bool, all 0 at invalid frames;
lanes with polyline, width (N, 2) (half width each side), speed limits, entry/exit lanes and
neighbour dicts; traffic lights in layout A (string states, top-level `lane` and `stop_point`),
keyed by their id (MetaDrive treats that key as the controlled lane's id, as in the Waymo files).
Lane and feature ids are written as the map keys and referenced as int where they are numeric,
so our importer maps them back identically; `Scenario.metadata` travels under
`metadata["alignadv_metadata"]`. Every scalar is a native Python type (MetaDrive's type check).

`export_scenarionet` writes `sd_<id>.pkl` files (MetaDrive only accepts names starting with `sd_`
or all digits) plus `dataset_summary.pkl`, `dataset_mapping.pkl` (pickle protocol 4) and
`alignadv_export.json` (the files it wrote), atomically: everything is built in a hidden sibling
folder and renamed into place (`folders.write_atomically`), so a killed export leaves no
half-written folder, and the importer refuses an export whose listed files are missing. An existing
folder is replaced only with `overwrite` and only when it is itself a complete export of ours
(`ExportKind`). This module never reads pickles; it writes only inside `out_dir`.
"""

from __future__ import annotations

import json
import logging
import pickle
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv import __version__
from alignadv.errors import DatasetError
from alignadv.scenario import folders
from alignadv.scenario.scenarionet import EXPORT_MARKER, MAPPING_FILE, SUMMARY_FILE
from alignadv.scenario.scenarionet_log import ALIGNADV_METADATA_KEY
from alignadv.scenario.scenarionet_map import KMH_TO_MS, MPH_TO_MS
from alignadv.scenario.types import (
    AgentType,
    AreaType,
    LaneType,
    LightState,
    Polylines,
    RoadEdgeType,
    RoadLineType,
    Scenario,
)

_log = logging.getLogger(__name__)
PICKLE_PROTOCOL = 4
"""The protocol of the published ScenarioNet files (readable by numpy >= 1.26.1 and numpy 2)."""

AGENT_TYPE_NAMES: dict[int, str] = {
    AgentType.UNSET: "OTHER",  # MetaDrive's sanity check refuses UNSET objects
    AgentType.VEHICLE: "VEHICLE",
    AgentType.PEDESTRIAN: "PEDESTRIAN",
    AgentType.CYCLIST: "CYCLIST",
    AgentType.OTHER: "OTHER",
}
LANE_TYPE_NAMES = {t: f"LANE_{t.name}" for t in LaneType}
ROAD_LINE_NAMES = {t: f"ROAD_LINE_{t.name}" for t in RoadLineType} | {RoadLineType.UNKNOWN: "UNKNOWN_LINE"}
ROAD_EDGE_NAMES = {t: f"ROAD_EDGE_{t.name}" for t in RoadEdgeType} | {RoadEdgeType.UNKNOWN: "UNKNOWN"}
AREA_NAMES = {AreaType.CROSSWALK: "CROSSWALK", AreaType.SPEED_BUMP: "SPEED_BUMP", AreaType.DRIVEWAY: "DRIVEWAY"}
LIGHT_NAMES = {s: f"LANE_STATE_{s.name}" for s in LightState}


def file_name(scenario_id: str) -> str:
    """The exported file's name for a scenario id."""
    return f"sd_{scenario_id}.pkl"


def _ref(feature_id: str) -> int | str:
    """A lane reference as ScenarioNet writes it: int when the id is numeric, else the id itself."""
    return int(feature_id) if feature_id.isdigit() and str(int(feature_id)) == feature_id else feature_id


def _xyz(points: NDArray[np.floating], origin: NDArray[np.float64]) -> NDArray[np.float32]:
    """float[P, 2] scenario-frame points -> float32[P, 3] global points with z = 0."""
    out = np.zeros((len(points), 3), dtype=np.float32)
    out[:, :2] = np.asarray(points, dtype=np.float64) + origin
    return out


# --------------------------------------------------------------------------------------------
# tracks and lights


def _tracks(s: Scenario) -> dict[str, Any]:
    a, frames, origin = s.agents, s.num_frames, s.origin
    tracks: dict[str, Any] = {}
    object_kinds = json.loads(s.metadata.get("object_kinds", "{}"))
    for i, tid in enumerate(a.ids):
        valid = a.valid[i]
        position = _xyz(a.position[i], origin)
        position[~valid] = 0.0
        state = {
            "position": position,
            "heading": np.where(valid, a.heading[i], 0.0).astype(np.float32),
            "velocity": np.where(valid[:, None], a.velocity[i], 0.0).astype(np.float32),
            **{
                key: np.where(valid, a.size[i, k], 0.0).astype(np.float32)
                for k, key in enumerate(("length", "width", "height"))
            },
            "valid": valid.astype(bool).copy(),
        }
        kind = AGENT_TYPE_NAMES.get(int(a.type[i]), "OTHER")
        if a.type[i] == AgentType.OTHER:
            kind = object_kinds.get(tid, kind)  # cones and barriers keep their ScenarioNet kind
        meta = {"track_length": frames, "type": kind, "object_id": tid, "dataset": s.source}
        tracks[tid] = {"type": kind, "state": state, "metadata": meta}
    return tracks


def _lights(s: Scenario) -> dict[str, Any]:
    lights: dict[str, Any] = {}
    tl, lane_ids = s.traffic_lights, s.map.lanes.ids
    for k, lid in enumerate(tl.ids):
        lane = int(tl.lane_index[k])
        lights[lid] = {
            "type": "TRAFFIC_LIGHT",
            "lane": _ref(lane_ids[lane]) if lane >= 0 else -1,
            "stop_point": _xyz(tl.stop_point[k : k + 1], s.origin)[0],
            "state": {"object_state": [LIGHT_NAMES[LightState(int(c))] for c in tl.state[k]]},
            "metadata": {"track_length": s.num_frames, "type": "TRAFFIC_LIGHT", "object_id": lid, "dataset": s.source},
        }
    return lights


# --------------------------------------------------------------------------------------------
# map


def _adjacency(m: Any) -> tuple[dict[int, list[int]], dict[int, list[int]], dict[tuple[int, int], list[int]]]:
    """(exits per lane, entries per lane, neighbours per (lane, side)) in the map's edge order."""
    exits: dict[int, list[int]] = {}
    entries: dict[int, list[int]] = {}
    sides: dict[tuple[int, int], list[int]] = {}
    for a, b in m.lane_successors.tolist():
        exits.setdefault(a, []).append(b)
        entries.setdefault(b, []).append(a)
    for a, b, side in m.lane_neighbors.tolist():
        sides.setdefault((a, side), []).append(b)
    return exits, entries, sides


def _neighbor(ids: tuple[str, ...], lengths: list[int], lane: int, other: int) -> dict[str, Any]:
    """A neighbour entry spanning both whole lanes (index values are strings, as in Waymo files)."""
    return {
        "feature_id": ids[other],
        "self_start_index": "0",
        "self_end_index": str(max(lengths[lane] - 1, 0)),
        "neighbor_start_index": "0",
        "neighbor_end_index": str(max(lengths[other] - 1, 0)),
        "boundaries": [],
    }


def _lane_features(s: Scenario) -> dict[str, dict[str, Any]]:
    m, origin = s.map, s.origin
    ids, lengths = m.lanes.ids, m.lanes.lengths().tolist()
    exits, entries, sides = _adjacency(m)
    outlines = {fid: i for i, fid in enumerate(m.lane_outlines.ids)}
    out: dict[str, dict[str, Any]] = {}
    for i, fid in enumerate(ids):
        polyline = _xyz(m.lanes[i], origin)
        speed = float(m.lane_speed_limit[i])
        feature: dict[str, Any] = {
            "type": LANE_TYPE_NAMES[LaneType(int(m.lanes.types[i]))],
            "polyline": polyline,
            "width": np.full((len(polyline), 2), float(m.lane_width[i]) / 2.0, dtype=np.float32),
            "interpolating": False,
            "entry_lanes": [_ref(ids[j]) for j in entries.get(i, [])],
            "exit_lanes": [_ref(ids[j]) for j in exits.get(i, [])],
            "left_boundaries": [],
            "right_boundaries": [],
            "left_neighbor": [_neighbor(ids, lengths, i, j) for j in sides.get((i, 0), [])],
            "right_neighbor": [_neighbor(ids, lengths, i, j) for j in sides.get((i, 1), [])],
        }
        if speed > 0:  # 0 means unknown: leave the keys out and MetaDrive uses its default limit
            feature["speed_limit_kmh"] = speed / KMH_TO_MS
            feature["speed_limit_mph"] = speed / MPH_TO_MS
        if fid in outlines:
            feature["polygon"] = _xyz(m.lane_outlines[outlines[fid]], origin)[:, :2].copy()
        out[fid] = feature
    return out


def _line_features(lines: Polylines, names: dict[Any, str], key: str, origin: NDArray[np.float64]) -> list[Any]:
    return [
        (fid, {"type": names.get(int(lines.types[i]), "UNKNOWN"), key: _xyz(lines[i], origin)})
        for i, fid in enumerate(lines.ids)
        if int(lines.types[i]) in names
    ]


def _map_features(s: Scenario) -> dict[str, dict[str, Any]]:
    """All map features keyed by str id; an id repeated across families gets a `#k` suffix."""
    m, origin = s.map, s.origin
    features = _lane_features(s)
    rest = (
        _line_features(m.road_lines, ROAD_LINE_NAMES, "polyline", origin)
        + _line_features(m.road_edges, ROAD_EDGE_NAMES, "polyline", origin)
        + _line_features(m.areas, AREA_NAMES, "polygon", origin)
    )
    for k, xy in enumerate(m.stop_signs):
        rest.append((f"stop_sign_{k}", {"type": "STOP_SIGN", "position": _xyz(xy[None], origin)[0], "lane": []}))
    for fid, feature in rest:
        key, n = fid, 0
        while key in features:
            n += 1
            key = f"{fid}#{n}"
        features[key] = feature
    return features


# --------------------------------------------------------------------------------------------
# metadata and the whole dict


def _object_summary(track: dict[str, Any], tid: str) -> dict[str, Any]:
    """MetaDrive's `ScenarioDescription.get_object_summary` for one track."""
    state = track["state"]
    valid = state["valid"]
    xy = state["position"][valid][:, :2].astype(np.float64)
    distance = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()) if len(xy) > 1 else 0.0
    first = int(np.argmax(valid)) if valid.any() else len(valid)
    run = valid[first:]
    continuous = int(np.argmin(run)) if (~run).any() else len(run)
    return {
        "type": track["type"],
        "object_id": tid,
        "track_length": len(valid),
        "moving_distance": distance,
        "valid_length": int(valid.sum()),
        "continuous_valid_length": continuous,
    }


def _number_summary(tracks: dict[str, Any], summaries: dict[str, Any], lights: dict[str, Any], n_map: int) -> Any:
    """MetaDrive's `ScenarioDescription.get_number_summary` (plain dicts and sets)."""
    types = [t["type"] for t in tracks.values()]
    moving = [v["type"] for v in summaries.values() if v["moving_distance"] > 1]
    states = [x for light in lights.values() for x in light["state"]["object_state"] if x is not None]
    return {
        "num_objects": len(tracks),
        "object_types": set(types),
        "num_objects_each_type": {t: types.count(t) for t in dict.fromkeys(types)},
        "num_moving_objects": len(moving),
        "num_moving_objects_each_type": {t: moving.count(t) for t in dict.fromkeys(moving)},
        "num_traffic_lights": len(lights),
        "num_traffic_light_types": set(states),
        "num_traffic_light_each_step": {x: states.count(x) for x in dict.fromkeys(states)},
        "num_map_features": n_map,
        "map_height_diff": 0.0,
    }


def _metadata(s: Scenario, tracks: dict[str, Any], lights: dict[str, Any], n_map: int) -> dict[str, Any]:
    summaries = {tid: _object_summary(t, tid) for tid, t in tracks.items()}
    meta = dict(s.metadata)
    return {
        "id": s.id,
        "scenario_id": s.id,
        "dataset": s.source,
        "coordinate": meta.get("coordinate", "waymo"),
        "ts": (np.arange(s.num_frames) * s.dt).astype(np.float32),
        "metadrive_processed": False,
        "sdc_id": s.sdc_id,
        "sdc_track_index": int(s.sdc_index),
        "current_time_index": int(s.current_index),
        "track_length": s.num_frames,
        "objects_of_interest": [s.agents.ids[i] for i in s.objects_of_interest],
        "tracks_to_predict": {},
        "source_file": meta.get("original_source_file", meta.get("source_file", s.id)),
        "object_summary": summaries,
        "number_summary": _number_summary(tracks, summaries, lights, n_map),
        ALIGNADV_METADATA_KEY: meta,
    }


def scenario_to_scenarionet(s: Scenario) -> dict[str, Any]:
    """One Scenario as a ScenarioNet scenario-description dict (layout A, global coordinates)."""
    tracks = _tracks(s)
    lights = _lights(s)
    features = _map_features(s)
    return {
        "id": s.id,
        "version": f"alignadv {__version__}",
        "length": s.num_frames,
        "tracks": tracks,
        "dynamic_map_states": lights,
        "map_features": features,
        "metadata": _metadata(s, tracks, lights, len(features)),
    }


def _summary_entry(metadata: dict[str, Any]) -> Any:
    """MetaDrive's `dict_recursive_remove_array_and_set`: arrays -> lists, sets -> tuples."""
    if isinstance(metadata, np.ndarray):
        return metadata.tolist()
    if isinstance(metadata, set):
        return tuple(metadata)
    if isinstance(metadata, dict):
        return {k: _summary_entry(v) for k, v in metadata.items()}
    return metadata


def _dump(obj: Any, path: Path) -> None:
    with open(path, "wb") as fh:
        pickle.dump(obj, fh, protocol=PICKLE_PROTOCOL)


EXPORT_FORMAT = "alignadv-scenarionet-export"


def _marker(folder: Path) -> list[str] | None:
    """The scenario files an export marker lists, or None when it is missing or malformed."""
    try:
        doc = json.loads((folder / EXPORT_MARKER).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError):
        return None
    files = doc.get("files") if isinstance(doc, dict) and doc.get("format") == EXPORT_FORMAT else None
    return files if isinstance(files, list) and all(isinstance(f, str) for f in files) else None


class ExportKind:
    """`folders.FolderKind` of an export folder: replaceable when its marker is valid, every file
    it lists is there, and it holds nothing else."""

    label = "ScenarioNet export"
    _FIXED = (SUMMARY_FILE, MAPPING_FILE, EXPORT_MARKER)

    def replace_problem(self, folder: Path) -> str | None:
        files = _marker(folder)
        if files is None:
            return f"it has no valid {EXPORT_MARKER} (not an AlignADV export)"
        own = {*files, *self._FIXED}
        missing = sorted(n for n in own if not (folder / n).is_file())
        extra = sorted(p.name for p in folder.iterdir() if p.name not in own or not p.is_file())
        if missing:
            return f"it is an incomplete export ({missing[0]} is missing)"
        if extra:
            return f"it holds {len(extra)} item(s) the export did not write ({', '.join(extra[:3])})"
        return None

    def is_own_leftover(self, folder: Path) -> bool:
        return all(
            p.is_file() and (p.name in self._FIXED or (p.name.startswith("sd_") and p.suffix == ".pkl"))
            for p in folder.iterdir()
        )


def export_scenarionet(
    scenarios: Iterable[Scenario],
    out_dir: str | Path,
    *,
    overwrite: bool = False,
    sources: Sequence[Path | str] = (),
    notice: Callable[[str], None] | None = None,
) -> list[Path]:
    """Write `sd_<id>.pkl` per scenario plus summary, mapping and marker as the folder `out_dir`, atomically.

    Raises DatasetError when `out_dir` is not empty and `overwrite` is False, when it is not an
    export of ours, when it is (or holds, or lies in) one of `sources`, or on duplicate ids; on any
    error `out_dir` is left as it was. Returns the scenario files written (their final paths).
    """
    out = Path(out_dir)
    for line in folders.clean_stale(out, ExportKind()):
        (notice or _log.warning)(line)
    folders.check_target(out, ExportKind(), overwrite=overwrite, sources=[Path(s) for s in sources])

    def build(tmp: Path) -> list[str]:
        summary: dict[str, Any] = {}
        for s in scenarios:
            name = file_name(s.id)
            if name in summary:
                raise DatasetError(f"duplicate scenario id {s.id!r} in the export")
            sd = scenario_to_scenarionet(s)
            _dump(sd, folders.inside(tmp, name))
            summary[name] = _summary_entry(sd["metadata"])
        _dump(summary, tmp / SUMMARY_FILE)
        _dump(dict.fromkeys(summary, ""), tmp / MAPPING_FILE)
        marker = {"format": EXPORT_FORMAT, "version": 1, "generator": f"alignadv {__version__}", "files": list(summary)}
        (tmp / EXPORT_MARKER).write_text(json.dumps(marker, indent=1) + "\n")
        return list(summary)

    return [out / name for name in folders.write_atomically(out, build)]
