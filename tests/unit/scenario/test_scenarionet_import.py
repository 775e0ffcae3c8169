"""ScenarioNet import: every layout and quirk of FORMAT.md, folder/dataset import, and the real files.

Synthetic files are built here in the three Waymo converter layouts (A, B, C) and the nuScenes
layout; the real-data tests check each of the 17 shipped files against FORMAT.md's table.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from alignadv.errors import DatasetError, ScenarioFormatError, UnsafePickleError
from alignadv.scenario.scenarionet import (
    ImportResult,
    import_scenarionet,
    read_scenarionet_file,
    reference_route,
    sdc_path_length,
)
from alignadv.scenario.scenarionet_log import median_over_valid
from alignadv.scenario.types import AgentType, AreaType, LaneType, LightState, RoadEdgeType, RoadLineType, Scenario

ORIGIN = np.array([5000.0, -3000.0])
"""Global position of the synthetic Waymo SDC at frame 10."""

# --------------------------------------------------------------------------------------------
# synthetic files


def _box_columns(layout: str, frames: int, lwh: tuple[float, float, float], valid: np.ndarray) -> dict[str, Any]:
    per_frame = np.tile(np.float32(lwh), (frames, 1)) * valid[:, None]
    if layout == "C":
        return {"size": per_frame}
    if layout == "B":
        return {k: per_frame[:, [i]].astype(np.float64) for i, k in enumerate(("length", "width", "height"))}
    return {k: per_frame[:, i].copy() for i, k in enumerate(("length", "width", "height"))}


def _waymo_track(layout: str, kind: str, xy: np.ndarray, heading: np.ndarray, valid: np.ndarray, lwh: Any) -> dict:
    frames = len(valid)
    position = np.zeros((frames, 3), np.float32)
    position[:, :2] = xy
    position[:, 2] = 12.0  # a real z, also at invalid frames
    position[~valid, :2] = 0.0  # Waymo garbage: x = y = 0 but z kept
    velocity = np.gradient(xy, 0.1, axis=0).astype(np.float32) * valid[:, None]
    state = {"position": position, "heading": (heading * valid).astype(np.float32), "velocity": velocity}
    state |= _box_columns(layout, frames, lwh, valid) | {"valid": valid.copy()}
    return {"type": kind, "state": state, "metadata": {"track_length": frames, "type": kind, "object_id": "x"}}


def _waymo_map(layout: str) -> dict[str, Any]:
    def line(y: float, x0: float = -50.0, x1: float = 150.0) -> np.ndarray:
        xs = np.linspace(x0, x1, 11)
        return np.stack([xs + ORIGIN[0], np.full_like(xs, y + ORIGIN[1]), np.full_like(xs, 12.0)], axis=1).astype(
            np.float32
        )

    def square(x: float) -> np.ndarray:
        pts = np.array([[x, -5, 12], [x + 4, -5, 12], [x + 4, 5, 12], [x, 5, 12]], np.float32)
        pts[:, :2] += ORIGIN
        return pts

    area_key = "polygon" if layout == "A" else "polyline"
    speed = {"speed_limit_mph": 25.0} | ({"speed_limit_kmh": 40.2336} if layout != "C" else {})
    width = np.tile(np.float32([1.5, 2.0]), (11, 1))
    features: dict[str, Any] = {
        "100": {
            "type": "LANE_SURFACE_STREET",
            "polyline": line(0.0),
            "width": width,
            **speed,
            "entry_lanes": [],
            "exit_lanes": [101, 999],
            "left_neighbor": [{"feature_id": "102", "self_start_index": "0"}],
            "right_neighbor": [],
        },
        "101": {
            "type": "LANE_SURFACE_STREET",
            "polyline": line(0.0, 150.0, 300.0),
            "width": width,
            **speed,
            "entry_lanes": [100],
            "exit_lanes": [],
            "left_neighbor": [],
            "right_neighbor": [],
        },
        "102": {
            "type": "LANE_FREEWAY",
            "polyline": line(3.5),
            "speed_limit_mph": 65.0,
            "entry_lanes": [],
            "exit_lanes": [],
            "left_neighbor": [],
            "right_neighbor": [{"feature_id": "100"}],
        },
        "200": {"type": "ROAD_LINE_BROKEN_SINGLE_WHITE", "polyline": line(1.75)},
        "201": {"type": "ROAD_EDGE_BOUNDARY", "polyline": line(-2.0)},
        "300": {"type": "CROSSWALK" if layout == "A" else "CROSS_WALK", area_key: square(60.0)},
        "301": {"type": "SPEED_BUMP", area_key: square(80.0)},
        "400": {"type": "STOP_SIGN", "position": np.float32([ORIGIN[0] + 58, ORIGIN[1] - 2, 12]), "lane": [100]},
    }
    if layout == "A":
        features["302"] = {"type": "DRIVEWAY", "polygon": square(100.0)}
    return features


def light_strings(frames: int) -> list[str | None]:
    """Not observed for 5 frames, GO until frame 20, ARROW_CAUTION for 5 frames, then STOP."""
    head = [None] * 5 + ["LANE_STATE_GO"] * 15 + ["LANE_STATE_ARROW_CAUTION"] * 5
    return (head + ["LANE_STATE_STOP"] * max(frames - 25, 0))[:frames]


def _waymo_lights(layout: str, frames: int) -> dict[str, Any]:
    stop = np.float32([ORIGIN[0] + 58, ORIGIN[1], 12])
    meta = {"type": "TRAFFIC_LIGHT", "track_length": frames}
    if layout == "A":
        return {
            "100": {
                "type": "TRAFFIC_LIGHT",
                "lane": 100,
                "stop_point": stop,
                "state": {"object_state": light_strings(frames)},
                "metadata": meta,
            }
        }
    codes = np.array(
        [0 if s is None else int(LightState[s.removeprefix("LANE_STATE_")]) for s in light_strings(frames)]
    )
    lane = np.where(np.arange(frames) < 5, 0, 100)
    lane[min(30, frames - 1)] = 101  # one stray frame: the most common non-zero lane wins
    stops = np.zeros((frames, 3), np.float32)
    stops[lane != 0] = stop
    return {
        "100": {
            "type": "TRAFFIC_LIGHT",
            "metadata": meta,
            "state": {"object_state": codes, "lane": lane, "stop_point": stops},
        }
    }


def waymo_dict(
    layout: str = "A", frames: int = 40, current: int | None = 10, sdc_speed: float = 10.0
) -> dict[str, Any]:
    """A Waymo-style scenario in `layout`: SDC "7" drives +x, "8" has gaps and unwrapped headings."""
    t = (np.arange(frames) - 10) * 0.1
    all_valid = np.ones(frames, bool)
    sdc_xy = ORIGIN + np.stack([sdc_speed * t, np.zeros(frames)], axis=1)
    gappy = all_valid.copy()
    gappy[[i for i in (0, 1, 2, 20, 21) if i < frames]] = False
    tracks = {
        "7": _waymo_track(layout, "VEHICLE", sdc_xy, np.zeros(frames), all_valid, (5.29, 2.33, 2.33)),
        "8": _waymo_track(
            layout, "VEHICLE", sdc_xy + np.array([20.0, 3.5]), np.full(frames, 4 * np.pi + 0.5), gappy, (4.5, 2.0, 1.6)
        ),
        "9": _waymo_track(
            layout,
            "PEDESTRIAN",
            np.tile(ORIGIN + np.array([62.0, -6.0]), (frames, 1)),
            np.full(frames, 1.57),
            all_valid,
            (0.6, 0.6, 1.8),
        ),
        "10": _waymo_track(
            layout, "CYCLIST", sdc_xy + np.array([-10.0, 0.0]), np.zeros(frames), all_valid, (1.8, 0.7, 1.7)
        ),
    }
    metadata: dict[str, Any] = {
        "dataset": "waymo",
        "scenario_id": f"syn{layout}",
        "sdc_id": "7",
        "ts": (np.arange(frames) * 0.1).astype(np.float32),
        "coordinate": "waymo",
        "metadrive_processed": False,
        "source_file": "training_20s.tfrecord-00000-of-01000",
    }
    if layout == "A":
        metadata |= {"current_time_index": current, "objects_of_interest": ["8", "nope"], "sdc_track_index": 0}
    return {
        "id": f"syn{layout}",
        "version": "MetaDrive v0.3.0.1",
        "length": frames,
        "tracks": tracks,
        "dynamic_map_states": _waymo_lights(layout, frames),
        "map_features": _waymo_map(layout),
        "metadata": metadata,
    }


def nuscenes_dict(frames: int = 30, as_lists: bool = False) -> dict[str, Any]:
    """A nuScenes-style scenario: float64 (T, 1) boxes, float64 valid, swapped ego box, lane yaw column."""
    t = np.arange(frames) * 0.1

    def track(kind: str, xy: np.ndarray, lwh: tuple[float, float, float], valid: np.ndarray) -> dict:
        position = np.zeros((frames, 3))
        position[:, :2] = np.where(valid[:, None], xy, [7.0, -3.0])  # re-centring offset at invalid frames
        state = {
            "position": position,
            "heading": np.where(valid, 0.3, 0.0),
            "velocity": np.zeros((frames, 2)),
            "valid": valid.astype(np.float64),
        }
        state |= {k: np.full((frames, 1), v) for k, v in zip(("length", "width", "height"), lwh, strict=True)}
        return {"type": kind, "state": state, "metadata": {"type": "vehicle.car", "original_id": "x"}}

    ones = np.ones(frames, bool)
    late = ones.copy()
    late[:12] = False
    ego_xy = np.stack([4.0 * t, 0.5 * t], axis=1)
    lane = np.stack([np.linspace(-10, 30, 5), np.zeros(5), np.full(5, 0.04)], axis=1)  # 3rd column = yaw
    polygon = np.array([[-10, -1.8], [30, -1.8], [30, 1.8], [-10, 1.8]])
    if as_lists:
        lane_value: Any = [tuple(p) for p in lane.tolist()]
        polygon_value: Any = polygon.tolist()
        line_value: Any = [[-10.0, 1.9], [30.0, 1.9]]
    else:
        lane_value, polygon_value, line_value = lane, polygon, np.array([[-10.0, 1.9], [30.0, 1.9]])
    return {
        "id": "scene-9999",
        "version": "nuscenesv1.0-mini",
        "length": frames,
        "tracks": {
            "ego": track("VEHICLE", ego_xy, (1.73, 4.08, 1.56), ones),
            "c0ffee": track("TRAFFIC_CONE", np.tile([5.0, 2.0], (frames, 1)), (0.4, 0.4, 1.0), late),
            "beef": track("PEDESTRIAN", np.tile([8.0, -4.0], (frames, 1)), (0.7, 0.6, 1.7), ones),
        },
        "dynamic_map_states": {},
        "map_features": {
            "lane-a": {
                "type": "LANE_SURFACE_STREET",
                "polyline": lane_value,
                "polygon": polygon_value,
                "speed_limit_kmh": 100,
            },
            "lane-b": {
                "type": "LANE_SURFACE_STREET",
                "polyline": lane_value,
                "polygon": polygon_value,
                "speed_limit_kmh": None,
            },
            "boundary_0": {"type": "ROAD_LINE_SOLID_SINGLE_WHITE", "polyline": line_value},
        },
        "metadata": {
            "dataset": "nuscenes",
            "sdc_id": "ego",
            "ts": t,
            "map": "boston-seaport",
            "sample_rate": 0.1,
            "coordinate": "right-handed",
            "scenario_token": "tok",
            "date": "2018-07-24",
        },
    }


def write(path: Path, obj: Any) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(obj, protocol=4))
    return path


def load(tmp_path: Path, raw: dict[str, Any], name: str = "sd_x.pkl") -> Scenario:
    return read_scenarionet_file(write(tmp_path / name, raw))


def _without_metadata(s: Scenario) -> Scenario:
    return dataclasses.replace(s, metadata={})


# --------------------------------------------------------------------------------------------
# tracks


def test_the_three_waymo_layouts_normalise_identically(tmp_path: Path) -> None:
    from alignadv.scenario.types import scenario_arrays_equal

    a, b, c = (load(tmp_path, waymo_dict(k), f"sd_{k}.pkl") for k in "ABC")
    assert [s.metadata["layout"] for s in (a, b, c)] == ["A", "B", "C"]
    for other in (b, c):
        diffs = scenario_arrays_equal(_without_metadata(a), _without_metadata(other).replace(id=a.id), atol=1e-6)
        areas = {f"map.areas.{k}" for k in ("points", "offsets", "ids", "types")}
        assert set(diffs) <= {"objects_of_interest"} | areas, diffs  # only layout A has these and driveways


def test_tracks_types_boxes_and_garbage(tmp_path: Path) -> None:
    s = load(tmp_path, waymo_dict("B"))
    a = s.agents
    assert a.ids == ("7", "8", "9", "10") and s.sdc_index == 0
    assert list(a.type) == [AgentType.VEHICLE, AgentType.VEHICLE, AgentType.PEDESTRIAN, AgentType.CYCLIST]
    np.testing.assert_allclose(a.size[0], [5.29, 2.33, 2.33], atol=1e-6)  # median over valid frames
    np.testing.assert_allclose(a.size[1], [4.5, 2.0, 1.6], atol=1e-6)  # zeros at invalid frames ignored
    gaps = ~a.valid[1]
    assert gaps.sum() == 5
    assert np.all(a.position[1, gaps] == 0) and np.all(a.heading[1, gaps] == 0) and np.all(a.velocity[1, gaps] == 0)
    np.testing.assert_allclose(a.heading[1, ~gaps], 0.5, atol=1e-5)  # 4 pi + 0.5 wrapped
    assert np.all(np.abs(a.heading) <= np.pi)


@pytest.mark.parametrize("frames", [1, 2, 7, 40])
def test_median_over_valid_frames_matches_numpy(frames: int) -> None:
    rng = np.random.default_rng(frames)
    box, valid = rng.normal(size=(30, frames, 3)), rng.random((30, frames)) > 0.4
    expected = [np.median(box[i][valid[i]], axis=0) if valid[i].any() else np.zeros(3) for i in range(30)]
    np.testing.assert_allclose(median_over_valid(box, valid), expected)


def test_recentred_on_the_sdc_at_current_index(tmp_path: Path) -> None:
    s = load(tmp_path, waymo_dict("A"))
    assert s.current_index == 10
    np.testing.assert_allclose(s.origin, ORIGIN)
    np.testing.assert_allclose(s.agents.position[0, 10], [0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(s.agents.position[0, 20], [10.0, 0.0], atol=1e-4)
    np.testing.assert_allclose(s.map.lanes[0][0], [-50.0, 0.0], atol=1e-4)
    np.testing.assert_allclose(s.traffic_lights.stop_point[0], [58.0, 0.0], atol=1e-4)
    np.testing.assert_allclose(s.map.stop_signs, [[58.0, -2.0]], atol=1e-4)
    assert s.objects_of_interest == (1,)  # "8"; the unknown id "nope" is ignored
    assert s.source == "waymo" and s.metadata["original_source_file"].startswith("training_20s")


@pytest.mark.parametrize(("cti", "dropped"), [(None, 0), (0, 0), (10, 0), (25, 15)])
def test_current_index_rule_and_dropped_history(tmp_path: Path, cti: int | None, dropped: int) -> None:
    s = load(tmp_path, waymo_dict("A", frames=60, current=cti))
    assert s.current_index == 10
    assert s.num_frames == 60 - dropped
    assert s.metadata.get("first_source_frame", "0") == str(dropped)
    np.testing.assert_allclose(s.agents.position[0, 10], [0.0, 0.0], atol=1e-6)


def test_route_is_cut_before_the_first_100m_jump(tmp_path: Path) -> None:
    raw = waymo_dict("A", frames=40)
    state = raw["tracks"]["7"]["state"]
    state["valid"][35:] = False
    state["position"][35:, :2] = 0.0  # Waymo invalid frames: x = y = 0, thousands of metres away
    s = load(tmp_path, raw)
    assert len(s.route) == 34  # MetaDrive keeps positions[:i] for a jump between frames i and i + 1
    np.testing.assert_allclose(s.route[10], [0.0, 0.0], atol=1e-6)
    xy = np.array([[0.0, 0.0], [1.0, 0.0], [500.0, 0.0], [501.0, 0.0]])
    np.testing.assert_array_equal(reference_route(xy), xy[:1])
    np.testing.assert_array_equal(reference_route(xy[2:]), xy[2:])


# --------------------------------------------------------------------------------------------
# map and lights


@pytest.mark.parametrize("layout", ["A", "B", "C"])
def test_map_features_and_connectivity(tmp_path: Path, layout: str) -> None:
    m = load(tmp_path, waymo_dict(layout)).map
    assert m.lanes.ids == ("100", "101", "102")
    assert list(m.lanes.types) == [LaneType.SURFACE_STREET, LaneType.SURFACE_STREET, LaneType.FREEWAY]
    np.testing.assert_array_equal(m.lane_successors, [[0, 1]])  # exit 999 is not in the map: dropped
    np.testing.assert_array_equal(m.lane_neighbors, [[0, 2, 0], [2, 0, 1]])
    np.testing.assert_allclose(m.lane_width, [3.5, 3.5, 0.0])
    np.testing.assert_allclose(m.lane_speed_limit, [25 * 0.44704, 25 * 0.44704, 65 * 0.44704], rtol=1e-6)
    assert list(m.road_lines.types) == [RoadLineType.BROKEN_SINGLE_WHITE]
    assert list(m.road_edges.types) == [RoadEdgeType.BOUNDARY]
    expected = [AreaType.CROSSWALK, AreaType.SPEED_BUMP] + ([AreaType.DRIVEWAY] if layout == "A" else [])
    assert list(m.areas.types) == expected
    assert len(m.stop_signs) == 1 and len(m.lane_outlines) == 0
    assert m.lanes.points.shape[1] == 2


def test_dropped_lane_references_are_counted(tmp_path: Path) -> None:
    s = load(tmp_path, waymo_dict("A"))
    assert s.metadata["dropped_lane_refs"] == "1"
    assert s.metadata["lights_without_lane"] == "0"


@pytest.mark.parametrize("layout", ["A", "B", "C"])
def test_traffic_lights_in_every_layout(tmp_path: Path, layout: str) -> None:
    tl = load(tmp_path, waymo_dict(layout)).traffic_lights
    assert tl.ids == ("100",)
    assert list(tl.lane_index) == [0]  # lane 100 (B/C: most common non-zero per-frame lane)
    np.testing.assert_allclose(tl.stop_point, [[58.0, 0.0]], atol=1e-4)
    codes = tl.state[0]
    assert list(codes[:5]) == [LightState.UNKNOWN] * 5  # None = not observed
    assert codes[5] == LightState.GO and codes[20] == LightState.ARROW_CAUTION and codes[30] == LightState.STOP


def test_light_lane_outside_the_map_is_minus_one(tmp_path: Path) -> None:
    raw = waymo_dict("A")
    raw["dynamic_map_states"]["100"]["lane"] = 777
    s = load(tmp_path, raw)
    assert list(s.traffic_lights.lane_index) == [-1] and s.metadata["lights_without_lane"] == "1"


def test_unknown_light_state_is_a_format_error(tmp_path: Path) -> None:
    raw = waymo_dict("A")
    raw["dynamic_map_states"]["100"]["state"]["object_state"][7] = "PURPLE"
    with pytest.raises(ScenarioFormatError, match="unknown state 'PURPLE'"):
        load(tmp_path, raw)


@pytest.mark.parametrize("as_lists", [False, True])
def test_nuscenes_quirks(tmp_path: Path, as_lists: bool) -> None:
    s = load(tmp_path, nuscenes_dict(as_lists=as_lists))
    a = s.agents
    assert s.source == "nuscenes" and s.metadata["layout"] == "A" and s.metadata["map"] == "boston-seaport"
    np.testing.assert_allclose(a.size[0], [4.08, 1.73, 1.56], atol=1e-6)  # ego box swapped back
    assert list(a.type) == [AgentType.VEHICLE, AgentType.OTHER, AgentType.PEDESTRIAN]
    assert a.valid.dtype == bool and a.valid[1].sum() == 18
    assert np.all(a.position[1, ~a.valid[1]] == 0.0)  # the re-centring offset at invalid frames is zeroed
    lane = s.map.lanes[0]
    assert lane.shape == (5, 2)  # the yaw column is not a coordinate
    np.testing.assert_allclose(lane[:, 1] + s.origin[1], 0.0, atol=1e-5)
    assert s.map.lane_outlines.ids == ("lane-a", "lane-b")
    np.testing.assert_allclose(s.map.lane_speed_limit, [100 / 3.6, 0.0], rtol=1e-6)
    np.testing.assert_allclose(s.map.lane_width, [0.0, 0.0])
    assert len(s.traffic_lights) == 0 and len(s.map.road_lines) == 1


# --------------------------------------------------------------------------------------------
# errors


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda raw: raw["metadata"].update(sdc_id="404"), "sdc_id"),
        (lambda raw: raw.pop("tracks"), "missing top-level keys"),
        (lambda raw: raw["tracks"]["8"]["state"].update(heading=np.zeros(3)), "track 8"),
        (lambda raw: raw["tracks"]["8"]["state"].pop("position"), "no 'position'"),
        (lambda raw: raw["map_features"]["200"].update(polyline="nonsense"), "road line 200"),
        (lambda raw: raw.update(length="many"), "length"),
    ],
)
def test_broken_files_raise_format_errors_naming_the_file(tmp_path: Path, mutate: Any, message: str) -> None:
    raw = waymo_dict("A")
    mutate(raw)
    path = write(tmp_path / "sd_broken.pkl", raw)
    with pytest.raises(ScenarioFormatError, match=message) as info:
        read_scenarionet_file(path)
    assert info.value.path == str(path)


def test_too_short_for_one_second_of_history(tmp_path: Path) -> None:
    with pytest.raises(ScenarioFormatError, match="1 s of history"):
        load(tmp_path, waymo_dict("B", frames=10))


def test_sdc_invalid_at_current_index_is_a_format_error(tmp_path: Path) -> None:
    raw = waymo_dict("A")
    raw["tracks"]["7"]["state"]["valid"][10] = False
    with pytest.raises(ScenarioFormatError, match="SDC is not valid"):
        load(tmp_path, raw)


# --------------------------------------------------------------------------------------------
# windows, folders and datasets


def test_windows_cut_long_logs_and_skip_static_ones(tmp_path: Path) -> None:
    write(tmp_path / "moving" / "sd_m.pkl", waymo_dict("B", frames=200))
    static = waymo_dict("C", frames=200, sdc_speed=0.0)
    static["id"] = "still"
    write(tmp_path / "static" / "sd_s.pkl", static)
    result = import_scenarionet(tmp_path, window=True)
    assert [s.id for s in result.scenarios] == ["synB_w0", "synB_w1"]
    assert result.windows_skipped == 2 and [i for i, _ in result.skipped] == ["still_w0", "still_w1"]
    for k, s in enumerate(result.scenarios):
        assert s.num_frames == 91 and s.current_index == 10
        assert s.metadata["window"] == str(k) and s.metadata["parent_id"] == "synB"
        np.testing.assert_allclose(s.agents.position[s.sdc_index, 10], [0.0, 0.0], atol=1e-6)
        np.testing.assert_allclose(s.origin[0], ORIGIN[0] + 10.0 * 8.0 * k, atol=1e-3)  # 80 frames at 10 m/s
    assert result.scenarios[1].metadata["first_source_frame"] == "80"
    assert result.report()["windows_skipped"] == 2


def test_window_leaves_out_agents_never_seen_in_it(tmp_path: Path) -> None:
    raw = waymo_dict("A", frames=200)
    raw["tracks"]["9"]["state"]["valid"][60:] = False
    s0, s1 = import_scenarionet(write(tmp_path / "sd_w.pkl", raw).parent, window=True).scenarios
    assert "9" in s0.agents.ids and "9" not in s1.agents.ids
    assert s1.sdc_id == "7"


def test_a_log_shorter_than_a_window_is_one_window(tmp_path: Path) -> None:
    write(tmp_path / "sd_short.pkl", waymo_dict("A", frames=40))
    (s,) = import_scenarionet(tmp_path, window=True).scenarios
    assert s.id == "synA_w0" and s.num_frames == 40


def test_folder_import_reports_bad_files_and_keeps_going(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self) -> tuple[object, tuple[str]]:
            return (os.system, (f"touch {marker}",))

    write(tmp_path / "a" / "sd_good.pkl", waymo_dict("A"))
    write(tmp_path / "a" / "sd_evil.pkl", {"id": "evil", "tracks": Evil()})
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "sd_corrupt.pkl").write_bytes(pickle.dumps(waymo_dict("B"), protocol=4)[:5000])
    write(tmp_path / "b" / "sd_list.pkl", [1, 2, 3])
    write(tmp_path / "b" / "sd_nosdc.pkl", waymo_dict("C") | {"metadata": {"sdc_id": "404"}})
    result = import_scenarionet(tmp_path)
    assert [s.id for s in result.scenarios] == ["synA"]
    assert result.files == 5 and not marker.exists()
    reasons = {Path(f).name: r for f, r in result.refused}
    assert set(reasons) == {"sd_evil.pkl", "sd_corrupt.pkl", "sd_list.pkl", "sd_nosdc.pkl"}
    assert reasons["sd_evil.pkl"].startswith("UnsafePickleError:") and "system" in reasons["sd_evil.pkl"]
    assert reasons["sd_corrupt.pkl"].startswith("ScenarioFormatError: corrupt pickle")
    assert all("\n" not in r for r in reasons.values())


def test_scenarionet_dataset_with_summary_and_mapping(tmp_path: Path) -> None:
    write(tmp_path / "part0" / "sd_a.pkl", waymo_dict("A"))
    write(tmp_path / "part1" / "sd_n.pkl", nuscenes_dict())
    write(tmp_path / "stray" / "sd_not_listed.pkl", waymo_dict("B"))
    names = ["sd_a.pkl", "sd_n.pkl", "sd_gone.pkl"]
    write(tmp_path / "dataset_summary.pkl", {n: {"id": n} for n in names})
    write(tmp_path / "dataset_mapping.pkl", {"sd_a.pkl": "part0", "sd_n.pkl": "part1", "sd_gone.pkl": "part0"})
    result = import_scenarionet(tmp_path)
    assert [s.id for s in result.scenarios] == ["synA", "scene-9999"]
    assert len(result.refused) == 1 and result.refused[0][1].endswith("missing")


def test_an_unsafe_dataset_summary_is_an_error(tmp_path: Path) -> None:
    class Evil:
        def __reduce__(self) -> tuple[object, tuple[str]]:
            return (os.system, ("echo x",))

    write(tmp_path / "dataset_summary.pkl", {"x": Evil()})
    with pytest.raises(UnsafePickleError):
        import_scenarionet(tmp_path)


def test_duplicate_ids_are_refused(tmp_path: Path) -> None:
    write(tmp_path / "sd_1.pkl", waymo_dict("A"))
    write(tmp_path / "sd_2.pkl", waymo_dict("A"))
    result = import_scenarionet(tmp_path)
    assert len(result.scenarios) == 1 and "duplicate scenario id 'synA'" in result.refused[0][1]


def test_missing_folder_is_a_dataset_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no such folder"):
        import_scenarionet(tmp_path / "nope")
    assert import_scenarionet(tmp_path).scenarios == []


# --------------------------------------------------------------------------------------------
# the real files (FORMAT.md's table)

# file: (source, id, layout, frames, vehicles, peds, cyclists, other objs, lanes, traffic lights, SDC path m)
FORMAT_TABLE: dict[str, tuple[str, str, str, int, int, int, int, int, int, int, float]] = {
    "nuscenes/sd_nuscenes_v1.0-mini_scene-0061.pkl": ("nuscenes", "scene-0061", "A", 191, 24, 60, 6, 136, 460, 0, 91.9),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-0103.pkl": ("nuscenes", "scene-0103", "A", 196, 61, 46, 7, 8, 703, 0, 118.7),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-0553.pkl": ("nuscenes", "scene-0553", "A", 201, 28, 12, 1, 16, 1103, 0, 0.0),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-0655.pkl": ("nuscenes", "scene-0655", "A", 201, 111, 7, 0, 23, 985, 0, 166.7),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-0757.pkl": ("nuscenes", "scene-0757", "A", 201, 22, 2, 1, 5, 358, 0, 27.3),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-0796.pkl": ("nuscenes", "scene-0796", "A", 196, 39, 11, 1, 1, 416, 0, 236.9),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-0916.pkl": ("nuscenes", "scene-0916", "A", 201, 62, 23, 10, 0, 429, 0, 93.6),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-1077.pkl": ("nuscenes", "scene-1077", "A", 201, 59, 0, 1, 13, 320, 0, 254.9),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-1094.pkl": ("nuscenes", "scene-1094", "A", 196, 26, 55, 5, 0, 688, 0, 128.4),
    "nuscenes/sd_nuscenes_v1.0-mini_scene-1100.pkl": ("nuscenes", "scene-1100", "A", 196, 19, 11, 3, 0, 496, 0, 1.1),
    "waymo/sd_training.tfrecord-00000-of-01000_2a1e44d405a6833f.pkl": (
        "waymo",
        "2a1e44d405a6833f",
        "A",
        91,
        184,
        25,
        2,
        0,
        182,
        8,
        84.2,
    ),
    "waymo/sd_training.tfrecord-00000-of-01000_c403d5992cab9e0.pkl": (
        "waymo",
        "c403d5992cab9e0",
        "A",
        91,
        134,
        3,
        1,
        0,
        231,
        8,
        87.8,
    ),
    "waymo/sd_waymo_250011f460de6135.pkl": ("waymo", "250011f460de6135", "C", 198, 32, 1, 0, 0, 61, 0, 102.2),
    "waymo/sd_waymo_4d320edc9cb801a3.pkl": ("waymo", "4d320edc9cb801a3", "B", 199, 172, 1, 1, 0, 79, 12, 256.9),
    "waymo/sd_waymo_6f85f27e0243fc10.pkl": ("waymo", "6f85f27e0243fc10", "B", 197, 69, 5, 1, 0, 326, 19, 133.7),
    "waymo/sd_waymo_dd0c8c27fdd6ef59.pkl": ("waymo", "dd0c8c27fdd6ef59", "C", 198, 168, 12, 0, 0, 124, 18, 215.8),
    "waymo/sd_waymo_v1.2_eb4b91b10ca94ff2.pkl": ("waymo", "eb4b91b10ca94ff2", "A", 199, 45, 0, 0, 0, 107, 14, 59.4),
}


@pytest.fixture(scope="module")
def real_import(real_data_dir: Path) -> ImportResult:
    return import_scenarionet(real_data_dir)


@pytest.mark.realdata
@pytest.mark.parametrize("rel", sorted(FORMAT_TABLE))
def test_real_file_matches_format_table(real_data_dir: Path, rel: str) -> None:
    path = real_data_dir / rel
    if not path.is_file():
        pytest.skip(f"{rel} not in {real_data_dir}")
    source, sid, layout, frames, veh, ped, cyc, other, lanes, lights, sdc_path = FORMAT_TABLE[rel]
    s = read_scenarionet_file(path)
    counts = [
        int((s.agents.type == t).sum())
        for t in (AgentType.VEHICLE, AgentType.PEDESTRIAN, AgentType.CYCLIST, AgentType.OTHER)
    ]
    assert (s.source, s.id, s.metadata["layout"], s.num_frames) == (source, sid, layout, frames)
    assert counts == [veh, ped, cyc, other]
    assert (len(s.map.lanes), len(s.traffic_lights)) == (lanes, lights)
    sdc = s.sdc_index
    assert sdc_path_length(s.agents.position[sdc], s.agents.valid[sdc]) == pytest.approx(sdc_path, abs=0.1)


@pytest.mark.realdata
def test_real_import_has_no_refusals_and_keeps_invariants(real_files: list[Path], real_import: ImportResult) -> None:
    assert real_import.refused == []
    assert len(real_import.scenarios) == len(real_files)
    for s in real_import.scenarios:
        a = s.agents
        assert s.current_index == 10 and s.metadata["dropped_lane_refs"] == "0"
        np.testing.assert_allclose(a.position[s.sdc_index, s.current_index], [0.0, 0.0], atol=1e-3)
        assert a.size[s.sdc_index, 0] > a.size[s.sdc_index, 1]  # nuScenes ego box swapped back
        assert np.all(np.abs(a.heading) <= np.pi + 1e-5)
        assert np.all(a.position[~a.valid] == 0.0) and np.all(a.velocity[~a.valid] == 0.0)
        assert np.all(s.traffic_lights.lane_index >= 0)
        assert s.route_length() == pytest.approx(
            sdc_path_length(a.position[s.sdc_index], a.valid[s.sdc_index]), abs=0.1
        )
        if s.source == "nuscenes":
            assert 0 < len(s.map.lane_outlines) <= len(s.map.lanes)
            assert set(s.map.lane_outlines.ids) <= set(s.map.lanes.ids)


@pytest.mark.realdata
def test_real_windows(real_data_dir: Path) -> None:
    result = import_scenarionet(real_data_dir, window=True)
    assert result.refused == []
    ids = {s.id for s in result.scenarios}
    assert "scene-0553_w0" not in ids and "scene-0553_w1" not in ids  # the ego never moves
    assert {"2a1e44d405a6833f_w0", "dd0c8c27fdd6ef59_w1"} <= ids
    assert all(s.num_frames == 91 and s.current_index == 10 for s in result.scenarios)
    assert result.windows_skipped == len(result.skipped) >= 2
