"""sim.decoupled.rollout (ego first, world after) == sim.core.rollout, field for field, for ego-only policies."""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np
import pytest

from alignadv.expert.candidates import perturbed_candidates
from alignadv.expert.config import ExpertConfig, verdict_sim
from alignadv.expert.context import ExpertContext
from alignadv.expert.rows import candidate_batch
from alignadv.expert.rule import RuleExpert
from alignadv.expert.search import PlanFollower, plan_library
from alignadv.scenario.synth.generate import synthesize
from alignadv.sim import decoupled
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import reset, rollout
from alignadv.sim.state import SimState


@pytest.fixture(scope="module")
def setup() -> tuple[ScenarioBatch, ExpertContext]:
    scenarios = synthesize(10, seed=8)  # synth-3: 4 of these 60 pairs end in a rule-expert crash (seed 6: none now)
    cands = [perturbed_candidates(s, 6, seed=1) for s in scenarios]
    batch = candidate_batch(scenarios, cands)
    return batch, ExpertContext.build(batch, scenarios, ExpertConfig(), np.repeat(np.arange(10), 6))


def _assert_same(a: SimState, b: SimState) -> None:
    for f in fields(SimState):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, f.name


class _Random:
    """Pseudo-random actions, a function of each row's own (row, steps, speed) only: an ego-only policy."""

    def __call__(self, state: SimState) -> np.ndarray:
        env = np.arange(len(state.row))
        noise = np.stack([np.sin(env * 12.9898 + state.steps * 78.233), np.sin(env * 4.1414 + state.steps * 3.7)], 1)
        a = (np.modf(noise * 43758.5453)[0]).astype(np.float32)  # in (-1, 1)
        a[:, 1] = np.where(state.speed > 12.0, -0.5, a[:, 1] + 0.6)
        return a


@pytest.mark.parametrize("chunk", [1, 5, 16, 200])
def test_rule_expert_same_final_state(setup: tuple[ScenarioBatch, ExpertContext], chunk: int) -> None:
    batch, ctx = setup
    sim = verdict_sim(SimConfig())
    want, _ = rollout(batch, RuleExpert(batch, ctx, sim_config=sim), sim, state=reset(batch, sim, record_trace=True))
    got = decoupled.rollout(
        batch, RuleExpert(batch, ctx, sim_config=sim), sim, state=reset(batch, sim, record_trace=True), chunk=chunk
    )
    _assert_same(want, got)
    assert want.crash.any() and want.done.all()  # the candidates include real conflicts


def test_random_policy_and_config_variants(setup: tuple[ScenarioBatch, ExpertContext]) -> None:
    batch, _ = setup
    rows = np.tile(np.arange(batch.size), 2)  # every row twice: non-identity rows
    variants = (
        replace(SimConfig(), contact_response=False),
        replace(SimConfig(), dynamics="kinematic", contact_response=False),
        replace(SimConfig(), crash_vehicle_done=True, success_done=False, out_of_road_done=False),
    )
    for sim in variants:
        want, _ = rollout(batch, _Random(), sim, state=reset(batch, sim, rows=rows), max_steps=57)
        got = decoupled.rollout(batch, _Random(), sim, state=reset(batch, sim, rows=rows), max_steps=57, chunk=8)
        _assert_same(want, got)


def test_search_plans_same_final_state(setup: tuple[ScenarioBatch, ExpertContext]) -> None:
    batch, ctx = setup
    config, sim = ExpertConfig(), verdict_sim(SimConfig())
    p = len(plan_library(config)[0])
    rows = np.repeat(np.arange(batch.size), p)
    plan = np.tile(np.arange(p), batch.size)
    want, _ = rollout(batch, PlanFollower(batch, ctx, plan, config, sim), sim, state=reset(batch, sim, rows=rows))
    got = decoupled.rollout(batch, PlanFollower(batch, ctx, plan, config, sim), sim, state=reset(batch, sim, rows=rows))
    _assert_same(want, got)


def test_policies_see_only_ego_fields(setup: tuple[ScenarioBatch, ExpertContext]) -> None:
    """The contract is checked: a policy that reads the world's verdicts mid-chunk fails with a clear error."""
    batch, _ = setup
    sim = verdict_sim(SimConfig())

    def peeking(state: SimState) -> np.ndarray:
        _ = state.present  # the agents' presence is stale inside a chunk
        return np.zeros((len(state.row), 2), np.float32)

    with pytest.raises(AttributeError, match=r"may read only the ego's own state.*'present'"):
        decoupled.rollout(batch, peeking, sim, max_steps=3)


def test_contact_response_needs_crash_termination(setup: tuple[ScenarioBatch, ExpertContext]) -> None:
    """With the contact response on, what the ego does after a crash depends on the world: refused, not wrong."""
    batch, _ = setup
    with pytest.raises(ValueError, match="crash_vehicle_done=True"):
        decoupled.rollout(batch, _Random(), SimConfig(), max_steps=3)
