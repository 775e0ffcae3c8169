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
