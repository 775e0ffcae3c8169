"""Choosing an env's scenarios: a ScenarioNet folder is imported once into a content-hash cache, a
folder that is neither is one line saying how to import it; one reset option name in both envs;
the vector env renders through gymnasium's API."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import alignadv.envs_registration  # noqa: F401
from alignadv.errors import DatasetError, EnvUsageError
from alignadv.scenario.dataset import read_manifest
from alignadv.sim.env_pool import SCENARIONET_CACHE, ScenarioSet, dataset_folder
from alignadv.sim.envs import AlignADVScenarioEnv, AlignADVVectorEnv
from tests.unit.scenario.builders import make_scenario
from tests.unit.scenario.hostile import sd_dict, write_pickle


@pytest.fixture
def pickles(tmp_path: Path) -> Path:
    folder = tmp_path / "scenarionet"
    folder.mkdir()
    for i in range(3):
        write_pickle(folder / f"sd_test_{i}.pkl", sd_dict(f"sn-{i}", sdc_speed=6.0 + i))
    return folder


def test_a_scenarionet_folder_is_imported_once_into_the_cache(pickles: Path, tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    first = dataset_folder(pickles, cache_root=cache)
    assert first.parent == cache / SCENARIONET_CACHE and len(first.name) == 16
    manifest = read_manifest(first)
    assert sorted(manifest.ids) == ["sn-0", "sn-1", "sn-2"] and manifest.report["cached_by"] == "env"
    stamp = (first / "manifest.json").stat().st_mtime_ns
    assert dataset_folder(pickles, cache_root=cache) == first  # the second use reads the cache
    assert (first / "manifest.json").stat().st_mtime_ns == stamp
    env = AlignADVScenarioEnv(dataset_dir=pickles, observation=None)  # the env takes the folder directly
    assert sorted(env.scenario_ids) == ["sn-0", "sn-1", "sn-2"]
    write_pickle(pickles / "sd_test_3.pkl", sd_dict("sn-3"))  # new content: a new cache entry
    assert dataset_folder(pickles, cache_root=cache) != first
    assert dataset_folder(first, cache_root=cache) == first  # a dataset is used as it is


def test_a_folder_that_is_no_dataset_says_how_to_import(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError) as info:
        AlignADVScenarioEnv(dataset_dir=tmp_path / "empty")
    text = str(info.value)
    assert "neither an AlignADV dataset" in text and "alignadv data import --scenarionet" in text and "\n" not in text
    with pytest.raises(DatasetError, match="no such dataset folder"):
        dataset_folder(tmp_path / "missing", cache_root=tmp_path / "c")


@pytest.fixture(scope="module")
def scenarios() -> ScenarioSet:
    return ScenarioSet([make_scenario(scenario_id=f"s{i}", sdc_speed=5.0 + i, num_frames=30) for i in range(3)])


def test_scenario_id_is_the_one_option_name_of_both_envs(scenarios: ScenarioSet) -> None:
    single = AlignADVScenarioEnv(scenarios=scenarios, observation=None)
    assert single.reset(options={"scenario_id": "s2"})[1]["scenario_id"] == "s2"
    vec = AlignADVVectorEnv(3, scenarios=scenarios, observation=None)
    assert list(vec.reset(options={"scenario_id": "s1"})[1]["scenario_id"]) == ["s1", "s1", "s1"]
    assert list(vec.reset(options={"scenario_id": ["s2", "s0", "s1"]})[1]["scenario_id"]) == ["s2", "s0", "s1"]
    for env in (single, vec):
        with pytest.raises(EnvUsageError, match=r"unknown reset option.*'scenario_id' in both envs"):
            env.reset(options={"scenario_ids": ["s0"]})  # the old plural is refused, not silently ignored


def test_the_vector_env_renders_one_frame_per_sub_environment(scenarios: ScenarioSet) -> None:
    env = gym.make_vec(
        "AlignADV-Scenario-v0", num_envs=2, vectorization_mode="vector_entry_point", render_mode="rgb_array",
        scenarios=scenarios, observation=None,
    )  # fmt: skip
    assert "rgb_array" in env.metadata["render_modes"]
    env.reset(seed=0, options={"scenario_id": ["s0", "s2"]})
    env.step(np.tile(np.array([0.0, 0.5], np.float32), (2, 1)))
    frames = env.render()
    assert isinstance(frames, tuple) and len(frames) == 2
    assert all(f.dtype == np.uint8 and f.shape == (540, 540, 3) for f in frames)
    assert not np.array_equal(frames[0], frames[1])
    assert AlignADVVectorEnv(1, scenarios=scenarios, observation=None).render() is None  # no render_mode


def test_the_vector_env_keeps_recent_episode_stats(scenarios: ScenarioSet) -> None:
    env = AlignADVVectorEnv(2, scenarios=scenarios, observation=None)
    env.reset(seed=0)
    assert env.episode_stats() == {}
    for _ in range(40):  # 30-frame logs: every sub-environment finishes at least once
        env.step(np.tile(np.array([0.0, 0.4], np.float32), (2, 1)))
    stats = env.episode_stats()
    assert stats["episodes"] >= 2 and 0.0 <= stats["crash_rate"] <= 1.0 and 0.0 < stats["rc"] <= 1.0
