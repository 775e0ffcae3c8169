"""gymnasium adapters: env checker, registration, native vector env, autoreset, seeding, samplers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from alignadv.envs_registration import ENV_ID, register_envs
from alignadv.scenario.types import AgentType
from alignadv.sim.env_checks import EpisodeEndedError
from alignadv.sim.env_pool import ScenarioSet
from alignadv.sim.envs import AlignADVScenarioEnv, AlignADVVectorEnv
from alignadv.sim.sampler import FixedSampler, SamplerError, UniformSampler, WeightedSampler, make_sampler
from tests.unit.scenario.builders import AgentSpec, make_scenario


@pytest.fixture(scope="module")
def scenarios() -> ScenarioSet:
    lead = [AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0))]
    return ScenarioSet(
        [make_scenario(lead, scenario_id=f"s{i}", num_frames=n, current_index=5, traffic_light=False)
         for i, n in enumerate((12, 16, 20))]
    )  # fmt: skip


def test_single_env_passes_the_gymnasium_checker(scenarios: ScenarioSet) -> None:
    env = AlignADVScenarioEnv(scenarios=scenarios)
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (161,)


def test_registered_entry_points(scenarios: ScenarioSet) -> None:
    register_envs()
    register_envs()  # idempotent
    single = gym.make(ENV_ID, scenarios=scenarios)
    assert isinstance(single.unwrapped, AlignADVScenarioEnv)
    vec = gym.make_vec(ENV_ID, num_envs=5, vectorization_mode="vector_entry_point", scenarios=scenarios)
    assert isinstance(vec, AlignADVVectorEnv) and vec.num_envs == 5
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (5, 161) and vec.state is not None and vec.state.batch_size == 5
    assert vec.pool.batch.size == len(scenarios)  # one simulator over the pool, not one per sub-env


def _run_until_end(env: AlignADVVectorEnv, steps: int = 40) -> tuple[int, list]:
    history = []
    for k in range(steps):
        out = env.step(np.tile([0.0, 0.3], (env.num_envs, 1)).astype(np.float32))
        history.append(out)
        if out[2].any() or out[3].any():
            return k, history
    raise AssertionError("no episode ended")


def test_next_step_autoreset(scenarios: ScenarioSet) -> None:
    env = AlignADVVectorEnv(3, scenarios=scenarios, sampler=FixedSampler(["s0", "s1", "s2"]))
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    env.reset(seed=1)
    k, hist = _run_until_end(env)
    _, _, term, trunc, info = hist[-1]
    ended = term | trunc
    assert ended[0] and info["_episode_metrics"][0]
    assert info["episode_metrics"]["length"][0] == k + 1
    _, rew2, term2, trunc2, info2 = env.step(np.zeros((3, 2), np.float32))
    assert rew2[0] == 0.0 and not term2[0] and not trunc2[0] and info2["_scenario_id"][0]
    assert env.state is not None and env.state.steps[0] == 0  # env 0 is at the start of a new episode
    assert info2["scenario_id"][0] == "s0"  # FixedSampler cycles: next reset after s0, s1, s2 is s0
    assert not info2["_reward_terms"][0] and info2["_reward_terms"][1:].all()


def test_same_step_autoreset(scenarios: ScenarioSet) -> None:
    env = AlignADVVectorEnv(2, scenarios=scenarios, autoreset_mode="SameStep", sampler=FixedSampler(["s0", "s1"]))
    env.reset(seed=0)
    _, hist = _run_until_end(env)
    obs, _, _, _, info = hist[-1]
    assert info["_final_obs"][0] and info["final_obs"].shape == (2, 161)
    assert env.state is not None and env.state.steps[0] == 0 and not np.array_equal(obs[0], info["final_obs"][0])


def test_disabled_autoreset_and_reset_mask(scenarios: ScenarioSet) -> None:
    env = AlignADVVectorEnv(2, scenarios=scenarios, autoreset_mode=AutoresetMode.DISABLED)
    env.reset(seed=0, options={"scenario_ids": ["s0", "s2"]})
    _run_until_end(env)
    assert env.state is not None and env.state.done[0] and not env.state.done[1]
    with pytest.raises(EpisodeEndedError, match=r"sub-environment\(s\) 0 ended"):  # no silent frozen steps
        env.step(np.zeros((2, 2), np.float32))
    env.reset(options={"reset_mask": np.array([True, False]), "scenario_ids": ["s1"]})
    assert not env.state.done[0] and env.pool.ids[int(env.state.row[0])] == "s1" and env.state.steps[1] > 0
    env.step(np.zeros((2, 2), np.float32))  # stepping works again once the ended one is reset


def test_seeding_is_reproducible(scenarios: ScenarioSet) -> None:
    def rollout(seed: int) -> tuple[list, np.ndarray]:
        env = AlignADVVectorEnv(4, scenarios=scenarios)
        obs, info = env.reset(seed=seed)
        acts = np.random.default_rng(0).uniform(-1, 1, (25, 4, 2)).astype(np.float32)
        for a in acts:
            obs, *_ = env.step(a)
        return list(info["scenario_id"]), obs

    ids_a, obs_a = rollout(7)
    ids_b, obs_b = rollout(7)
    assert ids_a == ids_b and np.array_equal(obs_a, obs_b)


def test_info_carries_reward_terms_cost_and_metrics(scenarios: ScenarioSet) -> None:
    env = AlignADVScenarioEnv(scenarios=scenarios)
    env.reset(seed=0, options={"scenario_id": "s1"})
    total, info = 0.0, {}
    for _ in range(30):
        _, r, term, trunc, info = env.step(np.array([0.0, 0.5], np.float32))
        total += r
        assert set(info["reward_terms"]) >= {"driving", "total"} and info["reward_terms"]["total"] == pytest.approx(r)
        assert "cost" in info
        if term or trunc:
            break
    assert info["episode_metrics"]["reward"] == pytest.approx(total, abs=1e-4)
    assert info["scenario_id"] == "s1"


def test_samplers(scenarios: ScenarioSet) -> None:
    rng = np.random.default_rng(0)
    ids = [s.id for s in scenarios]
    w = WeightedSampler({"s1": 1.0})
    w.bind(ids)
    assert set(w.sample(20, rng)) == {"s1"}
    w.set_weights({"s0": 1.0, "s2": 3.0})
    draws = w.sample(4000, rng)
    assert draws.count("s1") == 0 and 0.7 < draws.count("s2") / len(draws) < 0.8
    u = make_sampler("uniform")
    u.bind(ids)
    assert set(u.sample(200, rng)) == set(ids) and isinstance(u, UniformSampler)
    with pytest.raises(SamplerError):
        WeightedSampler({"nope": 1.0}).bind(ids)
    with pytest.raises(SamplerError):
        make_sampler("nope")
    env = AlignADVVectorEnv(2, scenarios=scenarios)
    env.set_sampler(FixedSampler(["s2"]))
    _, info = env.reset(seed=0)
    assert list(info["scenario_id"]) == ["s2", "s2"]


def test_default_scenario_set_without_arguments() -> None:
    register_envs()
    env = gym.make(ENV_ID)
    obs, info = env.reset(seed=0)
    assert obs.shape == (161,) and info["scenario_id"].startswith("syn-")
    assert len(env.unwrapped.scenario_ids) == 16  # type: ignore[attr-defined]
