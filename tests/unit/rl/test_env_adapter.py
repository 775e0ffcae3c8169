"""The RLlib env adapter: scenario sources and splits, the batched vector env, the sampler hook, the RLlib config."""

from __future__ import annotations

import numpy as np

from alignadv.rl.env_adapter import EnvSpec, configure_env, make_env
from alignadv.scenario.synth.default_set import synth_split, synth_split_ids
from alignadv.scenario.synth.splits import split_sizes
from alignadv.sim.envs import AlignADVVectorEnv
from alignadv.sim.sampler import FixedSampler, UniformSampler

SMALL = EnvSpec(split="test", synth_n=24, synth_seed=0)


def test_synth_split_matches_the_data_synth_split() -> None:
    ids = synth_split_ids(24, 0)
    assert (len(ids["train"]), len(ids["test"])) == split_sizes(24)
    assert not set(ids["train"]) & set(ids["test"])
    assert [s.id for s in synth_split(24, 0, "test")] == ids["test"]  # only the split is synthesised, in order


def test_env_config_round_trip() -> None:
    cfg = SMALL.to_env_config(num_envs=3, sampler="uniform")
    assert cfg["num_envs"] == 3 and cfg["sampler"] == "uniform"
    assert EnvSpec.from_env_config(cfg) == SMALL
    assert SMALL.with_split("train").split == "train"


def test_make_env_is_the_batched_vector_env_with_the_cat_observation() -> None:
    env = make_env(SMALL.to_env_config(num_envs=3))
    assert isinstance(env, AlignADVVectorEnv) and env.num_envs == 3
    assert env.single_observation_space.shape == (112,) and env.single_action_space.shape == (2,)
    assert isinstance(env.sampler, UniformSampler)
    assert set(env.scenario_ids) == set(synth_split_ids(24, 0)["test"])
    obs, _ = env.reset(seed=0)
    obs, reward, *_ = env.step(np.zeros((3, 2), np.float32))
    assert obs.shape == (3, 112) and reward.shape == (3,)


def test_sampler_hook_builds_a_sampler_per_worker() -> None:
    ids = synth_split_ids(24, 0)["test"]
    seen: list[int] = []

    def hook(worker_index: int) -> FixedSampler:
        seen.append(worker_index)
        return FixedSampler([ids[2], ids[4]])

    env = make_env(SMALL.to_env_config(num_envs=2, sampler=hook))
    _, info = env.reset(seed=0)
    assert seen == [0] and list(info["scenario_id"]) == [ids[2], ids[4]]


def test_configure_env_uses_the_vector_entry_point() -> None:
    from alignadv.rl.env_adapter import RLLIB_ENV_ID
    from alignadv.rl.td3 import TD3Config

    cfg = configure_env(TD3Config(), SMALL, num_envs=4)
    assert cfg.env == RLLIB_ENV_ID and cfg.env_config["num_envs"] == 4
    assert cfg.num_env_runners == 0 and cfg.num_envs_per_env_runner == 4
    assert str(cfg.gym_env_vectorize_mode).lower().endswith("vector_entry_point")


def test_set_sampler_swaps_the_sampler_on_every_runner() -> None:
    from types import SimpleNamespace

    from alignadv.rl.env_adapter import set_sampler

    env = make_env(SMALL.to_env_config(num_envs=2))
    runner = SimpleNamespace(env=SimpleNamespace(unwrapped=env), worker_index=0)
    group = SimpleNamespace(foreach_env_runner=lambda fn, local_env_runner: [fn(runner)])
    first = env.scenario_ids[0]
    set_sampler(SimpleNamespace(env_runner_group=group), lambda worker: FixedSampler([first]))
    _, info = env.reset(seed=1)
    assert list(info["scenario_id"]) == [first, first]
