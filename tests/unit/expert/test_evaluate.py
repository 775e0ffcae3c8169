"""evaluate(): shapes, batched == one-at-a-time, the fast candidate rows == apply_variant, the ensemble rule."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from alignadv.expert.candidates import perturbed_candidates
from alignadv.expert.evaluate import ExpertVerdicts, evaluate
from alignadv.expert.rows import candidate_batch, candidate_rows
from alignadv.scenario.synth.generate import synthesize
from alignadv.scenario.types import Scenario
from alignadv.sim.batch import ScenarioBatch
from tests.unit.expert import conflicts


@pytest.fixture(scope="module")
def pairs() -> tuple[list[Scenario], list[list]]:
    """The four variant conflicts plus three synthesised scenarios with 3 perturbed candidates each (K = 3)."""
    cases = [conflicts.cut_in(), conflicts.side_swipe(), conflicts.rear_approach(), conflicts.crossing()]
    scenarios = [s for s, _ in cases]
    candidates: list[list] = [[v, None, v] for _, v in cases]
    for s in synthesize(3, seed=1):
        scenarios.append(s)
        candidates.append(perturbed_candidates(s, k=3, seed=0))
    return scenarios, candidates


def _same(a: ExpertVerdicts, b: ExpertVerdicts) -> None:
    for f in fields(ExpertVerdicts):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


def test_batched_equals_one_at_a_time(pairs: tuple[list[Scenario], list[list]]) -> None:
    scenarios, candidates = pairs
    batched = evaluate(scenarios, candidates)
    assert batched.solvable.shape == (len(scenarios), 3)
    for i, s in enumerate(scenarios):
        for k, v in enumerate(candidates[i]):
            single = evaluate([s], [[v]])
            assert single.verdict(0, 0) == batched.verdict(i, k), (s.id, k)
            for name in ("rule", "search"):
                assert single.by_expert[name].verdict(0, 0) == batched.by_expert[name].verdict(i, k)


def test_chunking_does_not_change_verdicts(pairs: tuple[list[Scenario], list[list]]) -> None:
    scenarios, candidates = pairs
    _same(evaluate(scenarios, candidates, chunk=5), evaluate(scenarios, candidates, chunk=1024))


def test_candidate_rows_equal_apply_variant(pairs: tuple[list[Scenario], list[list]]) -> None:
    scenarios, candidates = pairs
    fast = ScenarioBatch.from_rows(candidate_rows(scenarios, candidates))
    scattered = candidate_batch(scenarios, candidates)
    flat_s = [s for s, c in zip(scenarios, candidates, strict=True) for _ in c]
    flat_v = [v for c in candidates for v in c]
    slow = ScenarioBatch.from_scenarios(flat_s, flat_v)
    for name in ("agent_xy", "agent_heading", "agent_vel", "agent_valid", "agent_index", "ego_position", "boundary"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)
        np.testing.assert_array_equal(getattr(scattered, name), getattr(slow, name), err_msg=name)
    assert scattered.ids == slow.ids
    np.testing.assert_array_equal(scattered.agent_valid_count, slow.agent_valid_count)


def test_ensemble_is_any_expert(pairs: tuple[list[Scenario], list[list]]) -> None:
    scenarios, candidates = pairs
    v = evaluate(scenarios, candidates)
    rule, search = v.by_expert["rule"].solvable, v.by_expert["search"].solvable
    np.testing.assert_array_equal(v.solvable, rule | search)
    assert v.disagreements == int(np.sum(rule != search))
    assert v.search_ran is not None and not v.search_ran[rule].any()
    np.testing.assert_array_equal(v.solvable, ~v.collision & (v.route_completion >= 0.85))


def test_unperturbed_candidate_zero_is_the_log() -> None:
    s = synthesize(1, seed=2)[0]
    cands = perturbed_candidates(s, k=4, seed=0)
    assert len(cands) == 4
    if cands[0] is not None:
        idx = s.agents.ids.index(cands[0].adversary_id)
        ok = s.agents.valid[idx, s.current_index + 1 :]
        np.testing.assert_allclose(cands[0].position[ok], s.agents.position[idx, s.current_index + 1 :][ok], atol=1e-4)


def test_search_expert_solves_a_pair_the_rule_expert_fails() -> None:
    """The unperturbed log of scenario 9 of synthesize(40, seed=0) (candidate 0 of seed 3; synth-3: the SDC stands
    at the stop line of an intersection and goes straight): the rule expert pulls away into crossing traffic and
    collides, a plan of the search expert gets through, so the ensemble verdict is solvable."""
    s = synthesize(40, seed=0, workers=2)[9]
    cand = perturbed_candidates(s, 8, seed=3)[0]
    v = evaluate([s], [[cand]])
    rule, search = v.by_expert["rule"], v.by_expert["search"]
    assert rule.collision[0, 0] and not rule.solvable[0, 0]
    assert search.solvable[0, 0] and not search.collision[0, 0] and search.route_completion[0, 0] >= 0.85
    assert v.solvable[0, 0] and v.route_completion[0, 0] == search.route_completion[0, 0] and v.disagreements == 1


def test_the_ensemble_is_a_list_of_experts(pairs: tuple[list[Scenario], list[list]]) -> None:
    """A third expert plugs in without touching `evaluate`: it runs only where the others failed."""
    from alignadv.expert.evaluate import RULE, RunnerExpert, search_expert
    from alignadv.sim.core import reset
    from alignadv.sim.state import SimState

    seen: list[int] = []

    def stand_still(batch, ctx, config, sim) -> SimState:  # type: ignore[no-untyped-def]
        seen.append(batch.size)
        return reset(batch, sim).replace(done=np.ones(batch.size, bool))  # never moves: RC ~ 0, no crash

    scenarios, candidates = pairs
    three = evaluate(scenarios, candidates, experts=[RULE, search_expert(), RunnerExpert("still", stand_still)])
    two = evaluate(scenarios, candidates)
    np.testing.assert_array_equal(three.solvable, two.solvable)  # standing still solves nothing new
    assert set(three.by_expert) == {"rule", "search", "still"}
    assert sum(seen) == int((~two.solvable).sum())  # it ran exactly on the pairs both others failed
    only_rule = evaluate(scenarios, candidates, experts=[RULE])
    np.testing.assert_array_equal(only_rule.solvable, two.by_expert["rule"].solvable)
