"""Batched solvability verdicts: the experts' closed-loop rollouts on every (scenario, candidate) pair.

`evaluate(scenarios, candidates)` rolls the experts out on φ'_k = φ ∪ {τ_adv^(k)} for every
scenario i and candidate k (None = the unperturbed log) and returns `Verdicts`, arrays [B, K]:
I_col (collision: any crash), I_rc (clipped route completion), min TTC (s) and I_solvable =
(no collision) ∧ (RC ≥ η_rc) (paper §4.2). The ensemble (beyond the paper) is a list of
`Expert`s (default: the rule expert, then the search expert) and counts a pair solvable when ANY
expert solves it; a later expert therefore only runs on pairs no earlier one solved, and
`disagreements` counts the pairs where a later expert's I_solvable differs from the first's (there
it solved what the first did not; where it did not run its verdicts are copies of the first
expert's, flagged by `search_ran` = "a later expert ran on this pair").
Rows are processed in chunks; within a chunk every step is one batched simulator step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from alignadv.expert.config import ExpertConfig, verdict_sim
from alignadv.expert.context import ExpertContext
from alignadv.expert.rows import candidate_batch
from alignadv.expert.rule import RuleExpert
from alignadv.scenario.types import AdversarialVariant, Scenario, Verdict
from alignadv.sim import decoupled
from alignadv.sim.batch import RowCache, ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import reset
from alignadv.sim.metrics import episode_metrics
from alignadv.sim.state import SimState

Candidates = Sequence[Sequence[AdversarialVariant | None]]
F32 = np.float32


@dataclass(frozen=True, eq=False)
class ExpertVerdicts:
    """One expert's verdicts [B, K]: collision bool, route_completion float32, min_ttc float32 s, solvable bool."""

    collision: NDArray[np.bool_]
    route_completion: NDArray[np.float32]
    min_ttc: NDArray[np.float32]
    solvable: NDArray[np.bool_]

    def verdict(self, i: int, k: int) -> Verdict:
        """The `Verdict` of scenario i, candidate k."""
        return Verdict(
            collision=bool(self.collision[i, k]),
            route_completion=float(self.route_completion[i, k]),
            min_ttc=float(self.min_ttc[i, k]),
            solvable=bool(self.solvable[i, k]),
        )


@dataclass(frozen=True, eq=False)
class Verdicts(ExpertVerdicts):
    """Ensemble verdicts [B, K] (solvable if any expert solves; the other fields from the solving expert,
    else from the rule expert) plus each expert's own, and the count of pairs where they disagree."""

    by_expert: dict[str, ExpertVerdicts] = field(default_factory=dict)
    search_ran: NDArray[np.bool_] | None = None
    disagreements: int = 0


def _verdicts(final: SimState, eta_rc: float) -> ExpertVerdicts:
    m = episode_metrics(final)
    return ExpertVerdicts(
        collision=m.crash.copy(),
        route_completion=m.route_completion.astype(F32),
        min_ttc=m.min_ttc.astype(F32),
        solvable=~m.crash & (m.route_completion >= F32(eta_rc)),
    )


def run_rule_expert(
    batch: ScenarioBatch,
    context: ExpertContext,
    config: ExpertConfig | None = None,
    sim_config: SimConfig | None = None,
    record_trace: bool = False,
    max_steps: int | None = None,
) -> SimState:
    """Closed-loop rollout of π_expert on every batch row until done or crashed (`config.verdict_sim`) or
    `max_steps`; the final SimState.

    The expert reads only the ego's own state, so the ego-first `sim.decoupled.rollout` runs it (the same
    final state as `sim.core.rollout`, tested)."""
    sim_config = verdict_sim(sim_config or SimConfig())
    expert = RuleExpert(batch, context, config, sim_config)
    state = reset(batch, sim_config, record_trace=record_trace)
    return decoupled.rollout(batch, expert, sim_config, state=state, max_steps=max_steps)


Runner = Callable[[ScenarioBatch, ExpertContext, ExpertConfig, SimConfig], SimState]


def _run_pairs(
    scenarios: Sequence[Scenario],
    candidates: Candidates,
    runner: Runner,
    config: ExpertConfig,
    sim_config: SimConfig,
    chunk: int,
    cache: RowCache,
) -> ExpertVerdicts:
    """One expert's verdicts, flat in (scenario, candidate) order, about `chunk` pairs per simulator batch.

    Scenarios are grouped by agent count before chunking, so a chunk pads its agents to a similar N
    (the per-step cost is proportional to the padded N); results are put back in the input order.
    """
    order = sorted(range(len(scenarios)), key=lambda i: scenarios[i].num_agents)
    offsets = np.concatenate([[0], np.cumsum([len(c) for c in candidates])])
    parts: list[ExpertVerdicts] = []
    where: list[NDArray[np.int64]] = []
    lo = 0
    while lo < len(order):
        hi, rows = lo, 0
        while hi < len(order) and (hi == lo or rows + len(candidates[order[hi]]) <= chunk):
            rows, hi = rows + len(candidates[order[hi]]), hi + 1
        sub_s, sub_c = [scenarios[i] for i in order[lo:hi]], [candidates[i] for i in order[lo:hi]]
        batch = candidate_batch(sub_s, sub_c, cache=cache)
        groups = np.repeat(np.arange(hi - lo), [len(c) for c in sub_c])
        ctx = ExpertContext.build(batch, sub_s, config, groups)
        parts.append(_verdicts(runner(batch, ctx, config, sim_config), config.eta_rc))
        where.extend(np.arange(offsets[i], offsets[i + 1]) for i in order[lo:hi])
        lo = hi
    position = np.concatenate(where)
    names = ExpertVerdicts.__dataclass_fields__
    out = {f: np.concatenate([getattr(p, f) for p in parts]) for f in names}
    for f in names:
        out[f][position] = out[f].copy()
    return ExpertVerdicts(**out)


def _rule_runner(batch: ScenarioBatch, ctx: ExpertContext, config: ExpertConfig, sim: SimConfig) -> SimState:
    return run_rule_expert(batch, ctx, config, sim)


class Expert(Protocol):
    """A privileged driver that proves pairs solvable (DESIGN.md "Interfaces"): a name, a rollout of every row of
    a candidate batch to its final SimState, and how many pairs it takes per simulator batch relative to the
    first expert's chunk (search experts roll out many plans per pair)."""

    @property
    def name(self) -> str: ...
    @property
    def chunk_divisor(self) -> int: ...
    def rollout(self, batch: ScenarioBatch, ctx: ExpertContext, config: ExpertConfig, sim: SimConfig) -> SimState: ...


@dataclass(frozen=True)
class RunnerExpert:
    """An `Expert` from a rollout function (`Runner`)."""

    name: str
    runner: Runner
    chunk_divisor: int = 1

    def rollout(self, batch: ScenarioBatch, ctx: ExpertContext, config: ExpertConfig, sim: SimConfig) -> SimState:
        return self.runner(batch, ctx, config, sim)


RULE = RunnerExpert("rule", _rule_runner)
"""The paper's π_expert (`rule.RuleExpert`)."""


def search_expert() -> Expert:
    """The plan-library search expert (`search.search_runner`, beyond the paper), 8x fewer pairs per batch."""
    from alignadv.expert.search import search_runner

    return RunnerExpert("search", search_runner, chunk_divisor=8)


def default_experts(ensemble: bool = True) -> tuple[Expert, ...]:
    """The rule expert, then (with `ensemble`) the search expert."""
    return (RULE, search_expert()) if ensemble else (RULE,)


def evaluate(
    scenarios: Sequence[Scenario],
    candidates: Candidates,
    config: ExpertConfig | None = None,
    *,
    sim_config: SimConfig | None = None,
    ensemble: bool = True,
    experts: Sequence[Expert] | None = None,
    chunk: int = 1024,
    cache: RowCache | None = None,
) -> Verdicts:
    """Verdicts [B, K] for B scenarios with K candidates each (every candidates[i] has the same length K).

    `experts` (default `default_experts(ensemble)`) is the ensemble, in order: the first runs on every pair,
    each later one only on the pairs no earlier expert solved; a pair is solvable when any expert solves it,
    and its other fields come from the first expert that solved it (else from the first expert).
    """
    config, sim_config = config or ExpertConfig(), sim_config or SimConfig()
    experts = tuple(experts) if experts is not None else default_experts(ensemble)
    if not experts:
        raise ValueError("evaluate needs at least one expert")
    b = len(scenarios)
    k = len(candidates[0]) if b else 0
    if any(len(c) != k for c in candidates):
        raise ValueError("every scenario needs the same number K of candidates")
    cache = cache if cache is not None else RowCache()
    names = ExpertVerdicts.__dataclass_fields__
    first = experts[0]
    base = _run_pairs(scenarios, candidates, first.rollout, config, sim_config, chunk, cache)
    own: dict[str, ExpertVerdicts] = {first.name: base}
    best = ExpertVerdicts(*(np.array(getattr(base, f)) for f in names))
    ran = np.zeros(b * k, dtype=bool)
    for expert in experts[1:]:
        idx = np.flatnonzero(~best.solvable)
        mine = ExpertVerdicts(*(np.array(getattr(base, f)) for f in names))  # copies where it did not run
        if len(idx):
            sub_s = [scenarios[int(i) // k] for i in idx]
            sub_c = [[candidates[int(i) // k][int(i) % k]] for i in idx]
            sub = _run_pairs(sub_s, sub_c, expert.rollout, config, sim_config, max(1, chunk // expert.chunk_divisor),
                             cache)  # fmt: skip
            for f in names:
                getattr(mine, f)[idx] = getattr(sub, f)
            solved = idx[sub.solvable]
            for f in names:
                getattr(best, f)[solved] = getattr(mine, f)[solved]
            ran[idx] = True
        own[expert.name] = mine
    shaped = {n: ExpertVerdicts(*(getattr(e, f).reshape(b, k) for f in names)) for n, e in own.items()}
    disagree = int(sum(np.sum(base.solvable != e.solvable) for n, e in own.items() if n != first.name))
    return Verdicts(
        **{f: getattr(best, f).reshape(b, k) for f in names},
        by_expert=shaped,
        search_ran=ran.reshape(b, k),
        disagreements=disagree,
    )


def warm_up() -> float:
    """Compile (or load from numba's on-disk cache) every kernel a verdict needs; seconds taken.

    Services call this at start so the first request does not pay the one-time compile (a few
    seconds); `python -m alignadv.expert.evaluate` runs it (the Docker image does, at build time).
    """
    import time

    from alignadv.scenario.synth.generate import synthesize

    t0 = time.perf_counter()
    s = synthesize(1, seed=0)
    evaluate(s, [[None]])
    batch = candidate_batch(s * 2, [[None]] * 2)
    ctx = ExpertContext.build(batch, s * 2, ExpertConfig(), np.zeros(2, np.intp))
    RuleExpert(batch, ctx, parallel=True)(reset(batch))  # the threaded variant
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"expert kernels ready in {warm_up():.1f} s")
