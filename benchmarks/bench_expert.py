"""Expert verdict throughput (issue 5): one scenario × K = 32 candidates, and the whole training split.

Measured in one run on this machine (shared, 2 cores; nothing is asserted about time):
(0) the one-time compile of the expert kernel (numba, cached on disk afterwards; the benchmark
clears nothing, so with a cache on disk it is the cache load);
(1) full rule-expert verdicts (batch build, context, closed-loop rollout through
`sim.decoupled.rollout`, metrics) for K = 32 perturbed candidates of one synthesised scenario,
episodes capped at 80 steps (target <= 50 ms), and the same rollout stepped world-and-ego together
by `sim.core.rollout` (the peer for the decoupling); (2) the same for all 382 × 32 pairs of the
training split (synthesize(480, seed=0)[:382]; target <= 20 s), with the kernel on one thread and
on numba's threads, and the ensemble on top (the search expert runs only on pairs the rule expert
fails); (3) the peer: a one-at-a-time Python loop of `evaluate([s], [[v]])` over a subset of the
same pairs, scaled to the whole split (stated in the result), giving the batched / loop ratio.
Expert-steps/s counts simulated ego steps (one expert decision each). Candidates are
`perturbed_candidates` (time-shifted, offset, speed-scaled copies of the adversary candidate's logged
future); building them is timed separately.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numba
import numpy as np

from alignadv.expert import rule
from alignadv.expert.candidates import perturbed_candidates
from alignadv.expert.config import ExpertConfig
from alignadv.expert.context import ExpertContext
from alignadv.expert.evaluate import evaluate, run_rule_expert, warm_up
from alignadv.expert.rows import candidate_batch
from alignadv.expert.rule import RuleExpert
from alignadv.scenario.synth.generate import synthesize
from alignadv.sim.config import SimConfig
from alignadv.sim.core import reset, rollout

K = 32


def _capped_rollout(s: Any, cands: list, sim: SimConfig, stepwise: bool) -> Any:
    """Batch build + context + 80-step rule-expert rollout of K candidates: ego-first (decoupled), or
    ego and world stepped together (`core.rollout`, the peer)."""
    batch = candidate_batch([s], [cands])
    ctx = ExpertContext.build(batch, [s], ExpertConfig(), np.zeros(K, np.intp))
    if not stepwise:
        return run_rule_expert(batch, ctx, sim_config=sim, max_steps=80)
    expert = RuleExpert(batch, ctx, sim_config=sim)
    return rollout(batch, expert, sim, state=reset(batch, sim), max_steps=80)[0]


def _timed(fn: Any, repeats: int) -> tuple[list[float], Any]:
    """(seconds of each of `repeats` calls of fn(), the last result)."""
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return times, out


def _one_scenario(scenarios: list, repeats: int) -> dict[str, Any]:
    """K candidates × 80 steps of the first scenario with an adversary candidate: full verdict time."""
    s = next(x for x in scenarios if perturbed_candidates(x, 1)[0] is not None)
    cands = perturbed_candidates(s, K)
    # every episode runs its full 80 steps
    sim = replace(SimConfig(), success_done=False, truncate_at_log_end=True)
    times, final = _timed(lambda: _capped_rollout(s, cands, sim, stepwise=False), repeats)
    steps = int(final.steps.sum())
    default_s = _timed(lambda: evaluate([s], [cands], ensemble=False), 1)[0][0]
    ens_times, ens = _timed(lambda: evaluate([s], [cands]), repeats)
    stepwise = _timed(lambda: _capped_rollout(s, cands, sim, stepwise=True), repeats)[0]
    best = min(times)
    return {
        "scenario": s.id,
        "k": K,
        "steps_per_candidate": steps // K,
        "verdicts_80_steps_ms": round(best * 1e3, 1),
        "verdicts_80_steps_ms_median": round(float(np.median(times)) * 1e3, 1),
        "evaluate_rule_ms": round(default_s * 1e3, 1),
        "evaluate_ensemble_ms": round(min(ens_times) * 1e3, 1),
        "ensemble_search_pairs": int(ens.search_ran.sum()) if ens.search_ran is not None else 0,
        "stepwise_core_rollout_ms": round(min(stepwise) * 1e3, 1),
        "decoupled_over_stepwise_speedup": round(min(stepwise) / best, 2),
        "target_ms": 50,
        "expert_steps_per_s": round(steps / best),
    }


def _split(scenarios: list, loop_n: int) -> dict[str, Any]:
    """All pairs of `scenarios` × K: batched rule verdicts, the ensemble, and the one-at-a-time loop peer."""
    t0 = time.perf_counter()
    cands = [perturbed_candidates(s, K) for s in scenarios]
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rule.PARALLEL_MIN_ROWS, default_min = 1 << 30, rule.PARALLEL_MIN_ROWS  # one thread
    serial = evaluate(scenarios, cands, ensemble=False)
    serial_s = time.perf_counter() - t0
    rule.PARALLEL_MIN_ROWS = default_min
    t0 = time.perf_counter()
    verdicts = evaluate(scenarios, cands, ensemble=False)
    rule_s = time.perf_counter() - t0
    assert np.array_equal(serial.solvable, verdicts.solvable)
    t0 = time.perf_counter()
    ens = evaluate(scenarios, cands)
    ens_s = time.perf_counter() - t0
    pairs = [(i, k) for i in range(len(scenarios)) for k in range(K)]
    pick = np.random.default_rng(0).choice(len(pairs), size=min(loop_n, len(pairs)), replace=False)
    t0 = time.perf_counter()
    same = True
    for j in pick:
        i, k = pairs[int(j)]
        one = evaluate([scenarios[i]], [[cands[i][k]]], ensemble=False)
        same &= one.verdict(0, 0) == verdicts.verdict(i, k)
    loop_s = (time.perf_counter() - t0) * len(pairs) / len(pick)
    r = verdicts.by_expert["rule"]
    return {
        "scenarios": len(scenarios),
        "pairs": len(pairs),
        "candidate_build_s": round(build_s, 2),
        "rule_verdicts_s": round(rule_s, 2),
        "rule_verdicts_one_thread_s": round(serial_s, 2),
        "kernel_threads": numba.get_num_threads(),
        "target_s": 20,
        "ensemble_verdicts_s": round(ens_s, 2),
        "rule_solvable": round(float(r.solvable.mean()), 4),
        "ensemble_solvable": round(float(ens.solvable.mean()), 4),
        "disagreements": ens.disagreements,
        "loop_pairs_measured": len(pick),
        "loop_s_scaled_to_all_pairs": round(loop_s, 1),
        "loop_identical_verdicts": bool(same),
        "batched_over_loop_speedup": round(loop_s / rule_s, 1),
    }


def run(quick: bool = False) -> dict[str, Any]:
    compile_s = warm_up()
    scenarios = synthesize(48 if quick else 480, seed=0)
    train = scenarios[: 40 if quick else 382]
    one, split = _one_scenario(scenarios, 3 if quick else 7), _split(train, 16 if quick else 128)
    headline = (
        f"K=32 x 80 steps {one['verdicts_80_steps_ms']} ms (target 50; stepwise world "
        f"{one['stepwise_core_rollout_ms']} ms); {split['pairs']} pairs "
        f"{split['rule_verdicts_s']} s rule / {split['ensemble_verdicts_s']} s ensemble (target 20); "
        f"{split['batched_over_loop_speedup']}x one-at-a-time loop; {one['expert_steps_per_s']} expert-steps/s"
    )
    return {
        "headline": headline,
        "kernel_first_call_s": round(compile_s, 2),
        "one_scenario": one,
        "train_split": split,
        "note": "loop time measured on loop_pairs_measured random pairs and scaled linearly to all pairs",
    }
