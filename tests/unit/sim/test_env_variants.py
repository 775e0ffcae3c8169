"""Adversarial variants in the vector env: a row rewritten in place plays exactly like a batch built from the
applied variant; busy rows are not rewritten under a running episode; samplers that want rollouts get them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields

import numpy as np
import pytest
from numpy.typing import NDArray

from alignadv.scenario.types import AdversarialVariant, Scenario, apply_variant
from alignadv.sim.config import SimConfig
from alignadv.sim.env_pool import ScenarioPool, resolve_observation
from alignadv.sim.envs import AlignADVVectorEnv
from alignadv.sim.sampler import EpisodeRecord, ScenarioSampler
from tests.unit.scenario.builders import make_scenario

AGENT_FIELDS = ("agent_xy", "agent_heading", "agent_vel", "agent_valid", "agent_valid_count")


def braking_lead(base: Scenario, vid: str = "braking") -> AdversarialVariant:
    """The lead car a1 (25 m ahead at 9 m/s) brakes to a stop from frame 11 on: the ego (10 m/s) runs into it."""
    a = base.agents
    i = a.ids.index("a1")
    f = base.num_frames - 11
    x0 = float(a.position[i, 10, 0])
    speed = np.maximum(9.0 - 4.0 * 0.1 * np.arange(1, f + 1), 0.0)
    x = x0 + np.cumsum(speed * 0.1)
    pos = np.stack([x, np.full(f, a.position[i, 10, 1])], 1).astype(np.float32)
    vel = np.stack([speed, np.zeros(f)], 1).astype(np.float32)
    return AdversarialVariant(id=vid, base_id=base.id, adversary_id="a1", start_index=11, position=pos,
                              heading=np.zeros(f, np.float32), velocity=vel)  # fmt: skip


@pytest.fixture()
def scenarios() -> list[Scenario]:
    return [make_scenario(scenario_id="s0"), make_scenario(scenario_id="s1", sdc_speed=8.0)]


def _pool(scenarios: Sequence[Scenario]) -> ScenarioPool:
    return ScenarioPool(scenarios, SimConfig(), resolve_observation("cat"))


def test_show_rewrites_exactly_the_agent_logs_and_back(scenarios: list[Scenario]) -> None:
    v = braking_lead(scenarios[0])
    pool, want = _pool(scenarios), _pool([apply_variant(scenarios[0], v), scenarios[1]])
    before = {k: np.array(getattr(pool.batch, k)) for k in AGENT_FIELDS}
    pool.show(0, v)
    assert pool.showing(0) is v and pool.showing(1) is None
    for k in AGENT_FIELDS:
        np.testing.assert_array_equal(getattr(pool.batch, k), getattr(want.batch, k), err_msg=k)
    assert pool.observer is not None and want.observer is not None
    for f in fields(pool.observer.shapes):
        np.testing.assert_array_equal(getattr(pool.observer.shapes, f.name), getattr(want.observer.shapes, f.name))
    pool.show(0, None)
    for k in AGENT_FIELDS:
        np.testing.assert_array_equal(getattr(pool.batch, k), before[k], err_msg=k)
    with pytest.raises(Exception, match="is not row 1's base"):
        pool.show(1, v)


class _Script(ScenarioSampler):
    """Hands out the given ids in order; knows one variant; records what it is told."""

    wants_rollouts = True

    def __init__(self, order: Sequence[str], variant: AdversarialVariant) -> None:
        super().__init__()
        self.order, self.variant = list(order), variant
        self.records: list[EpisodeRecord] = []
        self.substituted: list[tuple[str, str]] = []

    def sample(self, n: int, rng: np.random.Generator, env_index: NDArray[np.int64] | None = None) -> list[str]:
        out, self.order = self.order[:n], self.order[n:]
        return out

    def variant_of(self, scenario_id: str) -> AdversarialVariant | None:
        return self.variant if scenario_id == self.variant.id else None

    def episodes_ended(self, episodes: Sequence[EpisodeRecord]) -> None:
        self.records += episodes

    def played(self, wanted: str, actual: str) -> None:
        self.substituted.append((wanted, actual))


def _drive(env: AlignADVVectorEnv, steps: int) -> list[dict[str, object]]:
    """Straight at a fixed throttle; the episode_metrics of each finished episode in order."""
    env.reset(seed=0)
    ended: list[dict[str, object]] = []
    for _ in range(steps):
        _, _, term, trunc, info = env.step(np.tile(np.array([[0.0, 0.4]], np.float32), (env.num_envs, 1)))
        for j in np.flatnonzero(term | trunc):
            ended.append({k: np.asarray(v)[j].item() for k, v in info["episode_metrics"].items()} | {
                "id": info["scenario_id"][j]})  # fmt: skip
    return ended


def test_a_variant_plays_like_the_applied_scenario(scenarios: list[Scenario]) -> None:
    v = braking_lead(scenarios[0])
    sampler = _Script(["braking", "s0", "s0"], v)
    env = AlignADVVectorEnv(1, scenarios=scenarios, sampler=sampler, observation="cat")
    ref = AlignADVVectorEnv(1, scenarios=[apply_variant(scenarios[0], v)], observation="cat")
    got, want = _drive(env, 200), _drive(ref, 95)
    assert got[0]["id"] == "braking" and got[0]["crash"] and want[0]["crash"]
    assert {k: got[0][k] for k in want[0] if k != "id"} == {k: want[0][k] for k in want[0] if k != "id"}
    base = AlignADVVectorEnv(1, scenarios=[scenarios[0]], observation="cat")
    logged = _drive(base, 95)
    assert got[1]["id"] == "s0" and {k: got[1][k] for k in logged[0] if k != "id"} == {
        k: logged[0][k] for k in logged[0] if k != "id"}  # fmt: skip  # the row shows the base again
    rec = sampler.records[0]
    n = int(got[0]["length"])  # type: ignore[call-overload]
    assert rec.scenario_id == "braking" and rec.base_id == "s0" and rec.metrics["crash"]
    assert rec.obs.shape == (n + 1, env.single_observation_space.shape[0]) and rec.ego_xy.shape == (n + 1, 2)
    assert rec.ttc.shape == (n + 1,) and np.isfinite(rec.ttc[1:]).any()


def test_a_busy_row_is_never_rewritten_under_a_running_episode(scenarios: list[Scenario]) -> None:
    v = braking_lead(scenarios[0])
    sampler = _Script(["s0", "braking"], v)  # two sub-envs reset together: s0 first, then its variant
    env = AlignADVVectorEnv(2, scenarios=scenarios, sampler=sampler, observation="cat")
    _, info = env.reset(seed=0)
    assert list(info["scenario_id"]) == ["s0", "s0"] and sampler.substituted == [("braking", "s0")]
    assert env.pool.showing(0) is None
