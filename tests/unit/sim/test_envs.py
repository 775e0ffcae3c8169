"""gymnasium adapters: env checker, registration, native vector env, autoreset, seeding, samplers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

from alignadv.envs_registration import ENV_ID, register_envs
from alignadv.errors import EnvUsageError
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
    env.reset(seed=0, options={"scenario_id": ["s0", "s2"]})
    _run_until_end(env)
    assert env.state is not None and env.state.done[0] and not env.state.done[1]
    with pytest.raises(EpisodeEndedError, match=r"sub-environment\(s\) 0 ended"):  # no silent frozen steps
        env.step(np.zeros((2, 2), np.float32))
    env.reset(options={"reset_mask": np.array([True, False]), "scenario_id": ["s1"]})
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


# --- misuse (issue 11, case 8): errors that say what was expected ------------------------------


def test_stepping_a_finished_episode_raises_instead_of_looping_forever(scenarios: ScenarioSet) -> None:
    env = AlignADVScenarioEnv(scenarios=scenarios, observation=None)
    env.reset(seed=0, options={"scenario_id": "s0"})
    ended = False
    for _ in range(100):
        *_, terminated, truncated, _ = env.step(np.array([0.0, 0.5], np.float32))
        ended = terminated or truncated
        if ended:
            break
    assert ended
    with pytest.raises(EpisodeEndedError, match=r"episode has ended \((terminated|truncated)\); call reset\(\)"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(gym.error.ResetNeeded):  # gymnasium's own type, so generic wrappers understand it
        env.step(np.zeros(2, np.float32))
    env.reset()
    env.step(np.zeros(2, np.float32))


@pytest.mark.parametrize(
    ("action", "message"),
    [
        (np.zeros(3, np.float32), r"shape \(2,\).*got shape \(3,\)"),
        (np.zeros((1, 2), np.float32), r"got shape \(1, 2\)"),
        ("left", "got a str"),
        ({"steer": 0.0}, "got a dict"),
        (None, "got a NoneType"),
        (np.array(["a", "b"]), "dtype <U1"),
        ([0.0, [1.0]], "not an array"),
        (np.array([np.nan, 0.0]), "must be finite"),
    ],
    ids=["too-long", "batched", "str", "dict", "none", "strings", "ragged", "nan"],
)
def test_wrong_actions_say_what_was_expected(scenarios: ScenarioSet, action: object, message: str) -> None:
    env = AlignADVScenarioEnv(scenarios=scenarios, observation=None)
    env.reset(seed=0)
    with pytest.raises(EnvUsageError, match=message) as info:
        env.step(action)  # type: ignore[arg-type]
    assert "[steering, throttle_brake]" in str(info.value)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ([1, 2], "options must be None or a dict with keys scenario_id, got a list"),
        ({"scenario_ids": ["s0"]}, r"unknown reset option\(s\) scenario_ids \(known: scenario_id; the scenario"),
        ({"scenario_id": "nope"}, "'nope' is not one of this env's 3 scenario ids"),
        ({"scenario_id": 3}, "a int is not one of"),
    ],
)
def test_bad_reset_options_say_what_was_expected(scenarios: ScenarioSet, options: object, message: str) -> None:
    env = AlignADVScenarioEnv(scenarios=scenarios, observation=None)
    with pytest.raises(EnvUsageError, match=message):
        env.reset(options=options)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"reset_mask": np.array([True, False])}, r"bool array of shape \(3,\), got an array of shape \(2,\)"),
        ({"reset_mask": np.array([1, 0, 1])}, "dtype int64"),
        ({"reset_mask": "all"}, "got a str"),
        ({"reset_mask": np.array([True, False, True]), "scenario_id": ["s0"]}, r"1 id\(s\) for 2 resetting"),
        ({"scenario_id": "s0s1s2"}, "'s0s1s2' is not one of this env's scenario ids"),
        ({"scenario_id": 7}, "must be a scenario id or a list of 3 id"),
        ({"scenario_id": ["s0", "s1", "zz"]}, "'zz' is not one of this env's scenario ids"),
        ({"scenario_ids": ["s0", "s1", "s2"]}, "the scenario option is 'scenario_id' in both envs"),
        ({"reset_masks": None}, "unknown reset option"),
    ],
)
def test_vector_reset_options_are_checked(scenarios: ScenarioSet, options: dict[str, object], message: str) -> None:
    env = AlignADVVectorEnv(3, scenarios=scenarios, observation=None)
    env.reset(seed=0)
    with pytest.raises(EnvUsageError, match=message):
        env.reset(options=options)


@pytest.mark.parametrize("shape", [(6,), (3, 3), (2, 2), (3,)])
def test_vector_actions_must_be_b_by_2(scenarios: ScenarioSet, shape: tuple[int, ...]) -> None:
    env = AlignADVVectorEnv(3, scenarios=scenarios, observation=None)
    env.reset(seed=0)
    with pytest.raises(EnvUsageError, match=rf"shape \(3, 2\).*got shape \({shape[0]},"):
        env.step(np.zeros(shape, np.float32))
    env.step(np.zeros((3, 2), np.float32))  # the right shape still works
