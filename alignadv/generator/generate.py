"""Adversarial scenario generation, batched over scenarios (paper §4.2; CAT's pipeline with a solvability gate).

For every base scenario: the adversary is its candidate background vehicle (`scenario.stats.adversary_candidate`,
CAT's choice from `objects_of_interest`); the forecaster proposes K futures for it (`forecast`, NMS-diverse,
probabilities P_j); each future becomes a variant; the privileged experts give every variant a verdict
(`expert.evaluate`, batched over all B × K pairs); the CAT score against the ego prior picks one
(`selection.select`). Modes:

- "replay": no perturbation (the base scenario is played as logged);
- "vanilla": the pretrained generator, every candidate allowed (the paper's Vanilla Adv / CAT baseline);
- "solvable": only candidates the experts solve are allowed (with the fine-tuned generator: Solvable Adv).

The ego prior of a base defaults to its logged SDC path (CAT starts with the log); pass the policy's last
rollouts (`priors`) to attack a policy. Each `Generated` carries the candidates, their verdicts, the scores,
the choice and per-stage seconds. No I/O.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import GenerationError
from alignadv.expert.evaluate import ExpertVerdicts, evaluate
from alignadv.generator.config import FeatureConfig
from alignadv.generator.features import adversary_of, concat, extract
from alignadv.generator.forecast import forecast
from alignadv.generator.model import Forecaster
from alignadv.generator.selection import Choice, collision_probabilities, poses, select, variant_from_future
from alignadv.scenario.types import AdversarialVariant, Scenario

Mode = Literal["replay", "vanilla", "solvable"]
Evaluator = Callable[[Sequence[Scenario], Sequence[Sequence[AdversarialVariant]]], ExpertVerdicts]
"""Who judges the candidates: `expert.evaluate` in process (default), or e.g. the evaluator pool's client."""
MODES: tuple[Mode, ...] = ("replay", "vanilla", "solvable")
EGO_HALF = (4.515 / 2, 1.852 / 2)
"""Half (length, width) of the ego box the score checks against (MetaDrive's DefaultVehicle)."""


@dataclass
class Generated:
    """One base scenario's generation (module docstring)."""

    base_id: str
    mode: Mode
    adversary: int | None = None
    candidates: list[AdversarialVariant] = field(default_factory=list)
    probs: NDArray[np.float32] | None = None
    verdicts: ExpertVerdicts | None = None
    choice: Choice | None = None
    variant: AdversarialVariant | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def kept_base(self) -> bool:
        """No variant: replay mode, or no allowed candidate (counted by the caller)."""
        return self.variant is None


def logged_prior(s: Scenario, frames: int) -> NDArray[np.float64]:
    """float64[1, F, 3]: the SDC's logged poses over the F frames after `current_index` (NaN where not logged)."""
    c, a = s.current_index, s.agents
    stop = min(c + 1 + frames, a.valid.shape[1])
    out = np.full((1, frames, 3), np.nan)
    i = s.sdc_index
    ok = a.valid[i, c + 1 : stop]
    out[0, : stop - c - 1, :2] = np.where(ok[:, None], a.position[i, c + 1 : stop], np.nan)
    out[0, : stop - c - 1, 2] = np.where(ok, a.heading[i, c + 1 : stop], np.nan)
    return out


def generate(
    scenarios: Sequence[Scenario],
    model: Forecaster,
    mode: Mode = "solvable",
    *,
    k: int | None = None,
    priors: Mapping[str, NDArray[np.floating]] | None = None,
    id_prefix: str = "adv",
    generator_version: str = "",
    evaluator: Evaluator = evaluate,
) -> list[Generated]:
    """One `Generated` per scenario (module docstring); raises GenerationError for a scenario without adversary.

    `evaluator(scenarios, candidates)` gives the verdicts [B, K] in solvable mode (the in-process experts by
    default; the generator server passes the evaluator pool's client)."""
    if mode not in MODES:
        raise GenerationError(f"unknown mode '{mode}' (modes: {', '.join(MODES)})")
    k = k or model.cfg.k
    if not 1 <= k <= model.cfg.raw_modes:
        raise GenerationError(f"K = {k} is out of range (1 ... {model.cfg.raw_modes} raw modes of this model)")
    out = [Generated(s.id, mode) for s in scenarios]
    if mode == "replay" or not scenarios:
        return out
    cfg: FeatureConfig = model.fcfg
    t0 = time.perf_counter()
    agents = []
    for s in scenarios:
        a = adversary_of(s, cfg)
        if a is None:
            raise GenerationError(f"{s.id}: no adversary candidate with a full 1 s history")
        agents.append(a)
    f = concat([extract(s, np.array([a]), cfg) for s, a in zip(scenarios, agents, strict=True)])
    t1 = time.perf_counter()
    fc = forecast(model, f, k)
    world = f.to_world(fc.trajectories)  # [B, K, F, 2]
    t2 = time.perf_counter()
    cands: list[list[AdversarialVariant]] = []
    for i, (s, a) in enumerate(zip(scenarios, agents, strict=True)):
        cands.append([variant_from_future(s, a, world[i, j], f"{s.id}.{id_prefix}{j:02d}",
                                          generator_version=generator_version) for j in range(k)])  # fmt: skip
    t3 = time.perf_counter()
    verdicts = evaluator(scenarios, cands) if mode == "solvable" else None
    t4 = time.perf_counter()
    for i, (s, a) in enumerate(zip(scenarios, agents, strict=True)):
        prior = np.asarray(priors[s.id], np.float64) if priors and s.id in priors else logged_prior(s, cfg.future)
        half = (float(s.agents.size[a, 0]) / 2, float(s.agents.size[a, 1]) / 2)
        adv = np.stack([poses(v.position, float(s.agents.heading[a, s.current_index])) for v in cands[i]])
        p_col, near = collision_probabilities(adv, prior, half, EGO_HALF)
        allowed = verdicts.solvable[i] if verdicts is not None else np.ones(k, bool)
        choice = select(fc.probs[i], p_col, near, allowed)
        g = out[i]
        g.adversary, g.candidates, g.probs, g.choice = a, cands[i], fc.probs[i], choice
        if verdicts is not None:
            g.verdicts = ExpertVerdicts(*(getattr(verdicts, n)[i] for n in ExpertVerdicts.__dataclass_fields__))
        if choice.index >= 0:
            g.variant = dataclasses.replace(cands[i][choice.index], score=float(choice.scores[choice.index]))
    t5 = time.perf_counter()
    per = 1.0 / len(scenarios)
    for g in out:
        g.seconds = {"features": (t1 - t0) * per, "forecast": (t2 - t1) * per, "variants": (t3 - t2) * per,
                     "verdicts": (t4 - t3) * per, "select": (t5 - t4) * per}  # fmt: skip
    return out
