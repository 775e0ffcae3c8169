"""ScenarioNet export: MetaDrive 0.4.3's format rules, and import -> export -> import round trips.

`check_metadrive_rules` restates `ScenarioDescription.sanity_check(check_self_type=True,
valid_check=True)` of MetaDrive 0.4.3 (plus the keys its ScenarioEnv managers read), so the test
runs without MetaDrive installed.
"""

from __future__ import annotations

import dataclasses
import os
import pickle
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from alignadv.errors import DatasetError
from alignadv.scenario.scenarionet import import_scenarionet, read_scenarionet_file
from alignadv.scenario.scenarionet_export import export_scenarionet, file_name, scenario_to_scenarionet
from alignadv.scenario.scenarionet_log import parse_source_log
from alignadv.scenario.types import (
    AgentType,
    LaneType,
    LightState,
    Polylines,
    Scenario,
    TrafficLights,
    scenario_arrays_equal,
)
from alignadv.scenario.unpickle import restricted_load
from tests.unit.scenario.builders import AgentSpec, make_scenario

OBJECT_TYPES = {"VEHICLE", "PEDESTRIAN", "CYCLIST", "OTHER", "TRAFFIC_CONE", "TRAFFIC_BARRIER", "TRAFFIC_OBJECT"}
LANE_TYPES = {"LANE_SURFACE_STREET", "LANE_SURFACE_UNSTRUCTURE", "LANE_UNKNOWN", "LANE_FREEWAY", "LANE_BIKE_LANE"}
FEATURE_TYPES = LANE_TYPES | {
    "UNKNOWN_LINE",
    *(
        f"ROAD_LINE_{k}"
        for k in (
            "BROKEN_SINGLE_WHITE",
            "SOLID_SINGLE_WHITE",
            "SOLID_DOUBLE_WHITE",
            "BROKEN_SINGLE_YELLOW",
            "BROKEN_DOUBLE_YELLOW",
            "SOLID_SINGLE_YELLOW",
            "SOLID_DOUBLE_YELLOW",
            "PASSING_DOUBLE_YELLOW",
        )
    ),
    "UNKNOWN",
    "ROAD_EDGE_BOUNDARY",
    "ROAD_EDGE_MEDIAN",
    "CROSSWALK",
    "SPEED_BUMP",
    "DRIVEWAY",
    "STOP_SIGN",
}
NATIVE = (int, float, str, np.ndarray, dict, list, tuple, type(None), set)


def _check_types(obj: Any, where: str = "") -> None:
    if isinstance(obj, dict):
        for k, v in obj.items():
            assert isinstance(k, str), f"{where}: key {k!r} is not a str"
            _check_types(v, f"{where}.{k}")
    if isinstance(obj, list):
        for i, v in enumerate(obj):
            _check_types(v, f"{where}[{i}]")
    assert isinstance(obj, NATIVE), f"{where}: type {type(obj).__name__} not allowed by MetaDrive"


def _check_state_dict(obj: dict[str, Any], oid: str, length: int, valid_check: bool) -> None:
    assert {"type", "state", "metadata"} <= obj.keys()
    assert obj["type"] in OBJECT_TYPES | {"TRAFFIC_LIGHT"}
    for key, arr in obj["state"].items():
        assert len(arr) == length, f"{oid}.{key}"
        if not isinstance(arr, np.ndarray):
            continue
        assert arr.ndim in (1, 2) and (arr.ndim == 1 or arr.shape[1] != 0)
        if valid_check and "valid" in obj["state"]:
            valid = obj["state"]["valid"]
            assert valid.sum() >= 1, f"{oid}: never valid"
            values = arr[..., :2] if key == "position" else arr
            assert abs(np.sum(values[~valid.astype(bool)])) < 1e-2, f"{oid}.{key}: non-zero at invalid frames"
    assert obj["metadata"]["object_id"] == oid and "type" in obj["metadata"]


def check_metadrive_rules(sd: dict[str, Any]) -> None:
    """MetaDrive 0.4.3 `ScenarioDescription.sanity_check` rules and the keys its managers read."""
    assert type(sd) is dict
    assert {"tracks", "version", "id", "dynamic_map_states", "map_features", "length", "metadata"} <= sd.keys()
    _check_types(sd)
    length = sd["length"]
    for oid, track in sd["tracks"].items():
        _check_state_dict(track, oid, length, valid_check=True)
        state = track["state"]
        assert state["position"].shape == (length, 3) and state["position"].dtype == np.float32
        assert state["velocity"].shape == (length, 2) and state["valid"].dtype == bool
        for key in ("heading", "length", "width", "height"):
            assert state[key].shape == (length,) and state[key].dtype == np.float32
    for lid, light in sd["dynamic_map_states"].items():
        _check_state_dict(light, lid, length, valid_check=False)
        assert light["type"] == "TRAFFIC_LIGHT" and light["stop_point"].shape == (3,)
        assert isinstance(light["lane"], int | str)
        assert all(x is None or x.startswith("LANE_STATE_") for x in light["state"]["object_state"])
    for fid, feature in sd["map_features"].items():
        assert feature["type"] in FEATURE_TYPES, f"{fid}: {feature['type']}"
        if feature["type"] in LANE_TYPES:
            assert isinstance(feature["polyline"], np.ndarray) and feature["polyline"].shape[1] == 3
            assert all(isinstance(x, int | str) for x in feature["entry_lanes"] + feature["exit_lanes"])
            assert all(isinstance(n, dict) and "feature_id" in n for n in feature["left_neighbor"])
        if "polygon" in feature and "polyline" in feature:
            gap = np.mean(feature["polyline"], axis=0)[:2] - np.mean(feature["polygon"], axis=0)[:2]
            assert np.hypot(*gap) < 100
        if feature["type"] in {"CROSSWALK", "SPEED_BUMP", "DRIVEWAY"}:
            assert feature["polygon"].ndim == 2
    meta = sd["metadata"]
    assert {"metadrive_processed", "coordinate", "ts", "sdc_id", "dataset"} <= meta.keys()
    assert meta["ts"].shape == (length,)
    assert meta["sdc_id"] in sd["tracks"]
    assert list(sd["tracks"]).index(meta["sdc_id"]) == meta["sdc_track_index"]


def _round_trip(s: Scenario, tmp_path: Path) -> Scenario:
    path = tmp_path / file_name(s.id)
    path.write_bytes(pickle.dumps(scenario_to_scenarionet(s), protocol=4))
    return parse_source_and_cut(path)


def parse_source_and_cut(path: Path) -> Scenario:
    """Read back through the restricted unpickler (restricted_load + the importer)."""
    raw = restricted_load(path)
    assert raw["metadata"]["dataset"]
    parse_source_log(raw, str(path))  # the raw dict normalises on its own
    return read_scenarionet_file(path)


# --------------------------------------------------------------------------------------------
# synthetic


def test_synthetic_scenario_exports_by_the_rules_and_round_trips(tmp_path: Path) -> None:
    s = make_scenario(
        [
            AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0)),
            AgentSpec(AgentType.CYCLIST, (5.0, 3.5), (4.0, 0.0), valid=(3, 60)),
        ],
        scenario_id="synthetic-1",
        objects_of_interest=(1,),
        metadata={"road_family": "straight"},
    )
    sd = scenario_to_scenarionet(s)
    check_metadrive_rules(sd)
    assert sd["metadata"]["alignadv_metadata"] == {"road_family": "straight"}
    back = _round_trip(s, tmp_path)
    assert scenario_arrays_equal(s, back, atol=1e-6) == []


def test_lane_ids_numeric_and_not_and_outlines(tmp_path: Path) -> None:
    s = make_scenario(scenario_id="ids")
    lanes = dataclasses.replace(s.map.lanes, ids=("12", "13", "007"))
    outline = np.array([[-60.0, 1.75], [260.0, 1.75], [260.0, 5.25], [-60.0, 5.25]])
    outlines = Polylines.from_list([outline], ["13"], [LaneType.SURFACE_STREET], "map.lane_outlines")
    m = dataclasses.replace(s.map, lanes=lanes, lane_outlines=outlines, lane_successors=np.array([[0, 1], [2, 1]]))
    s2 = s.replace(map=m)
    sd = scenario_to_scenarionet(s2)
    check_metadrive_rules(sd)
    assert sd["map_features"]["12"]["exit_lanes"] == [13]  # numeric ids are referenced as int
    assert sd["map_features"]["007"]["exit_lanes"] == [13] and sd["map_features"]["13"]["entry_lanes"] == [12, "007"]
    assert sd["map_features"]["13"]["polygon"].shape == (4, 2)
    assert sd["dynamic_map_states"]["tl0"]["lane"] == 12
    back = _round_trip(s2, tmp_path)
    assert scenario_arrays_equal(s2, back, atol=1e-6) == []


def test_light_without_lane_and_every_state_round_trip(tmp_path: Path) -> None:
    s = make_scenario(scenario_id="lights")
    frames = s.num_frames
    states = np.tile(np.arange(frames) % len(LightState), (2, 1))
    lights = TrafficLights(("tl0", "tl-far"), np.array([1, -1]), np.array([[58.0, 3.5], [200.0, 0.0]]), states)
    s2 = s.replace(traffic_lights=lights)
    sd = scenario_to_scenarionet(s2)
    assert sd["dynamic_map_states"]["tl-far"]["lane"] == -1
    assert set(sd["dynamic_map_states"]["tl0"]["state"]["object_state"]) == {f"LANE_STATE_{x.name}" for x in LightState}
    back = _round_trip(s2, tmp_path)
    assert scenario_arrays_equal(s2, back, atol=1e-6) == []


def test_global_coordinates_and_zero_at_invalid_frames(tmp_path: Path) -> None:
    s = make_scenario([AgentSpec(AgentType.PEDESTRIAN, (30.0, -6.0), (0.0, 1.0), valid=(20, 50))], scenario_id="glob")
    s = s.replace(origin=np.array([4321.5, -1234.25]))
    sd = scenario_to_scenarionet(s)
    ped = sd["tracks"]["a1"]["state"]
    assert ped["valid"].sum() == 31
    np.testing.assert_allclose(ped["position"][20, :2], s.agents.position[1, 20] + s.origin, atol=1e-3)
    assert np.all(ped["position"][~ped["valid"]] == 0) and np.all(ped["length"][~ped["valid"]] == 0)
    assert np.all(ped["position"][:, 2] == 0)
    lane = sd["map_features"]["lane0"]["polyline"]
    np.testing.assert_allclose(lane[0, :2], s.map.lanes[0][0] + s.origin, atol=1e-3)
    assert sd["map_features"]["lane0"]["width"].shape == (len(lane), 2)


def test_export_writes_files_summary_and_mapping(tmp_path: Path) -> None:
    scenarios = [make_scenario(scenario_id=f"s{k}", sdc_speed=5.0 + k) for k in range(3)]
    out = tmp_path / "exported"
    written = export_scenarionet(scenarios, out)
    assert [p.name for p in written] == ["sd_s0.pkl", "sd_s1.pkl", "sd_s2.pkl"]
    summary = restricted_load(out / "dataset_summary.pkl")
    mapping = restricted_load(out / "dataset_mapping.pkl")
    assert list(summary) == [p.name for p in written] and set(mapping.values()) == {""}
    assert summary["sd_s1.pkl"]["sdc_id"] == "sdc" and isinstance(summary["sd_s1.pkl"]["ts"], list)
    back = import_scenarionet(out)
    assert back.refused == []
    for a, b in zip(scenarios, back.scenarios, strict=True):
        assert scenario_arrays_equal(a, b, atol=1e-6) == []
    with pytest.raises(DatasetError, match="not empty"):
        export_scenarionet(scenarios, out)
    export_scenarionet(scenarios[:1], out, overwrite=True)
    with pytest.raises(DatasetError, match="duplicate"):
        export_scenarionet([scenarios[0], scenarios[0]], tmp_path / "dup")


def test_a_malicious_file_beside_an_export_is_refused_and_the_rest_import(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"

    class Evil:
        def __reduce__(self) -> tuple[object, tuple[str]]:
            return (os.system, (f"touch {marker}",))

    out = tmp_path / "mixed"
    export_scenarionet([make_scenario(scenario_id="m0"), make_scenario(scenario_id="m1")], out)
    for name in ("dataset_summary.pkl", "dataset_mapping.pkl", "alignadv_export.json"):
        (out / name).unlink()  # import as a plain folder of pickles
    (out / "sd_evil.pkl").write_bytes(pickle.dumps({"metadata": Evil()}, protocol=4))
    (out / "sd_corrupt.pkl").write_bytes((out / "sd_m0.pkl").read_bytes()[:-100])
    result = import_scenarionet(out)
    assert sorted(s.id for s in result.scenarios) == ["m0", "m1"]
    assert sorted(Path(f).name for f, _ in result.refused) == ["sd_corrupt.pkl", "sd_evil.pkl"]
    assert not marker.exists()


# --------------------------------------------------------------------------------------------
# the real files


@pytest.mark.realdata
def test_every_real_file_round_trips_within_1e6(real_files: list[Path], tmp_path: Path) -> None:
    failures = {}
    for path in real_files:
        s = read_scenarionet_file(path)
        sd = scenario_to_scenarionet(s)
        check_metadrive_rules(sd)
        back = _round_trip(s, tmp_path)
        diffs = scenario_arrays_equal(s, back, atol=1e-6)
        if diffs:
            failures[path.name] = diffs
    assert failures == {}


@pytest.mark.realdata
def test_real_windows_round_trip(real_data_dir: Path, tmp_path: Path) -> None:
    windows = import_scenarionet(real_data_dir / "waymo", window=True).scenarios
    assert windows
    export_scenarionet(windows, tmp_path / "windows")
    back = import_scenarionet(tmp_path / "windows")
    assert back.refused == [] and [s.id for s in back.scenarios] == [s.id for s in windows]
    for a, b in zip(windows, back.scenarios, strict=True):
        assert scenario_arrays_equal(a, b, atol=1e-6) == []
        check_metadrive_rules(restricted_load(tmp_path / "windows" / file_name(a.id)))


@pytest.mark.realdata
def test_real_export_keeps_source_dtypes_and_lights(real_files: list[Path]) -> None:
    waymo_a = next(p for p in real_files if "2a1e44d4" in p.name)
    raw = restricted_load(waymo_a)
    sd = scenario_to_scenarionet(read_scenarionet_file(waymo_a))
    assert list(sd["tracks"]) == list(raw["tracks"])
    assert sd["metadata"]["sdc_track_index"] == raw["metadata"]["sdc_track_index"]
    assert list(sd["dynamic_map_states"]) == list(raw["dynamic_map_states"])
    for lid, light in raw["dynamic_map_states"].items():
        ours = sd["dynamic_map_states"][lid]
        assert ours["lane"] == light["lane"]
        np.testing.assert_allclose(ours["stop_point"][:2], light["stop_point"][:2], atol=1e-3)
        got = [x if x != "LANE_STATE_UNKNOWN" else None for x in ours["state"]["object_state"]]
        assert got == [x if x != "LANE_STATE_UNKNOWN" else None for x in light["state"]["object_state"]]
    sdc = raw["metadata"]["sdc_id"]
    np.testing.assert_allclose(
        sd["tracks"][sdc]["state"]["position"][:, :2], raw["tracks"][sdc]["state"]["position"][:, :2]
    )


@pytest.mark.realdata
def test_static_object_kinds_survive_export(real_data_dir: Path) -> None:
    """MetaDrive spawns static objects only as TRAFFIC_CONE / TRAFFIC_BARRIER: the kind must survive."""
    path = next(real_data_dir.rglob("*scene-0061.pkl"))
    source = restricted_load(path)
    want = sorted(str(t["type"]) for t in source["tracks"].values() if t["type"].startswith("TRAFFIC_"))
    exported = scenario_to_scenarionet(read_scenarionet_file(path))
    got = sorted(str(t["type"]) for t in exported["tracks"].values() if t["type"].startswith("TRAFFIC_"))
    assert got == want and {"TRAFFIC_CONE", "TRAFFIC_BARRIER"} <= set(got)
