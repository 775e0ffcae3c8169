"""Curriculum samplers over the scenario library (paper §4.4, §5 baselines): which scenario an episode plays.

A `CurriculumSampler` reads a `ScenarioLibrary` split Φ̃_t = Φ ∪ Φ_adv(t) and draws scenario ids by a
sampling rule; the four of the paper's comparison, in `SAMPLERS` (one class each, STYLE habit 3):

- "uniform" (Random): every scenario of the split with equal probability;
- "static": by a predefined complexity / risk score of the scenario, fixed for its lifetime
  (`static_score`: 1 + vehicles within 20 m of the SDC's logged path + 10 m / max(closest SDC-agent
  distance in the log, 2 m); an adversarial variant scores as its base plus 1);
- "history": by the failure rate of its recent outcomes in the library (1 − mean success over the last
  `window` episodes; unplayed scenarios get the prior 0.5);
- "capability": by W = 1 − p̂, the capability predictor's success probabilities, published by the coordinator
  as a weight version (`ScenarioLibrary.publish_weights`); the sampler reads the newest complete version and
  falls back to uniform for ids it does not cover.

Each sampler is also the simulator's reset hook (`sim.sampler.ScenarioSampler`: `bind`, `sample`), so an env
resets straight into curriculum draws; weights are renormalised over the ids the env can play. Sampling never
changes the library. This module never imports a service library.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.curriculum.library import ScenarioLibrary
from alignadv.scenario.types import AdversarialVariant, Scenario
from alignadv.sim.sampler import SamplerError, ScenarioSampler

WEIGHT_FLOOR = 1e-3
"""Every scenario keeps at least this share of the largest weight (no scenario is ever starved completely)."""


class CurriculumSampler(ScenarioSampler):
    """A library-backed sampler: `weights(ids)` >= 0 per id, drawn proportionally (module docstring)."""

    name = "base"

    def __init__(self, library: ScenarioLibrary, split: str) -> None:
        super().__init__()
        self.library, self.split = library, split

    def weights(self, ids: Sequence[str]) -> NDArray[np.float64]:  # pragma: no cover - every rule overrides
        raise NotImplementedError

    def probabilities(self, ids: Sequence[str] | None = None) -> NDArray[np.float64]:
        """P(φ̃) over `ids` (default: the bound ids, else the library split), floor-mixed and normalised."""
        ids = tuple(ids) if ids is not None else (self.ids or self.library.ids(self.split))
        if not ids:
            raise SamplerError(f"split '{self.split}' of the library has no scenarios")
        w = np.asarray(self.weights(ids), np.float64)
        if w.shape != (len(ids),) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise SamplerError(f"sampler '{self.name}' produced invalid weights (need finite, >= 0, one per id)")
        top = w.max() if len(w) else 0.0
        w = np.maximum(w, WEIGHT_FLOOR * top) if top > 0 else np.ones(len(ids))
        return w / w.sum()

    def sample(self, n: int, rng: np.random.Generator, env_index: NDArray[np.int64] | None = None) -> list[str]:
        ids = self.ids or self.library.ids(self.split)
        p = self.probabilities(ids)
        return [ids[i] for i in rng.choice(len(ids), size=n, p=p)]


class UniformLibrarySampler(CurriculumSampler):
    """Random: every scenario of the split equally likely."""

    name = "uniform"

    def weights(self, ids: Sequence[str]) -> NDArray[np.float64]:
        return np.ones(len(ids))


def static_score(item: Scenario | AdversarialVariant, base: Scenario | None = None) -> float:
    """A fixed complexity / risk score (module docstring): busier and closer-to-conflict logs score higher."""
    from alignadv.scenario.stats import interaction_stats

    s = item if isinstance(item, Scenario) else base
    if s is None:
        raise SamplerError(f"{item.id}: a variant's static score needs its base scenario")
    stats = interaction_stats(s)
    closest = float(stats.min_sdc_agent_distance_m) if np.isfinite(stats.min_sdc_agent_distance_m) else 50.0
    score = 1.0 + float(stats.vehicles_near_path) + 10.0 / max(closest, 2.0)
    return score + (1.0 if isinstance(item, AdversarialVariant) else 0.0)


class StaticSampler(CurriculumSampler):
    """Static: by `static_score`, computed once per scenario id and cached."""

    name = "static"

    def __init__(self, library: ScenarioLibrary, split: str) -> None:
        super().__init__(library, split)
        self._scores: dict[str, float] = {}

    def weights(self, ids: Sequence[str]) -> NDArray[np.float64]:
        out = np.empty(len(ids))
        for i, sid in enumerate(ids):
            if sid not in self._scores:
                item = self.library.scenario(sid)
                base = None
                if isinstance(item, AdversarialVariant):
                    base_item = self.library.scenario(item.base_id)
                    base = base_item if isinstance(base_item, Scenario) else None
                self._scores[sid] = static_score(item, base)
            out[i] = self._scores[sid]
        return out


class HistorySampler(CurriculumSampler):
    """History: by 1 − (success rate of the last `window` outcomes); 0.5 before a scenario was played."""

    name = "history"

    def __init__(self, library: ScenarioLibrary, split: str, window: int = 10, prior: float = 0.5) -> None:
        super().__init__(library, split)
        if window < 1 or not 0.0 <= prior <= 1.0:
            raise SamplerError("history sampler: window >= 1 and prior in [0, 1]")
        self.window, self.prior = window, prior

    def weights(self, ids: Sequence[str]) -> NDArray[np.float64]:
        out = np.empty(len(ids))
        for i, sid in enumerate(ids):
            recent = self.library.outcomes(sid)[-self.window :]
            out[i] = 1.0 - (np.mean([o.success for o in recent]) if recent else 1.0 - self.prior)
        return out


class CapabilitySampler(CurriculumSampler):
    """Capability-aligned (the paper's): W = 1 − p̂ from the library's newest weight version (already 1 − p̂,
    published by the coordinator every N_eval steps); ids the version does not cover weigh its mean."""

    name = "capability"

    def weights(self, ids: Sequence[str]) -> NDArray[np.float64]:
        version = self.library.weights()
        if version is None or not version.weights:
            return np.ones(len(ids))
        known = version.weights
        fill = float(np.mean(list(known.values())))
        return np.array([float(known.get(sid, fill)) for sid in ids])


SAMPLERS: dict[str, Callable[..., CurriculumSampler]] = {
    cls.name: cls for cls in (UniformLibrarySampler, StaticSampler, HistorySampler, CapabilitySampler)
}
"""The paper's four sampling strategies by name (`make_curriculum_sampler`)."""


def capability_weights(p_hat: Mapping[str, float]) -> dict[str, float]:
    """W(φ̃) = 1 − p̂ (paper eq. for the capability-aligned distribution), clipped to [0, 1]."""
    return {sid: float(np.clip(1.0 - p, 0.0, 1.0)) for sid, p in p_hat.items()}


def make_curriculum_sampler(name: str, library: ScenarioLibrary, split: str, **kwargs: Any) -> CurriculumSampler:
    """A sampler by its registered name; unknown names are a one-line SamplerError listing the known ones."""
    try:
        cls = SAMPLERS[name]
    except KeyError:
        raise SamplerError(f"unknown curriculum sampler '{name}' (known: {', '.join(SAMPLERS)})") from None
    return cls(library, split, **kwargs)


def normalised_capability_weights(p_hat: Mapping[str, float]) -> dict[str, float]:
    """W = 1 − p̂ normalised to sum 1 (what the coordinator publishes); all-solved libraries weigh uniformly."""
    w = capability_weights(p_hat)
    total = sum(w.values())
    if total <= 0:
        return {sid: 1.0 / len(w) for sid in w} if w else {}
    return {sid: x / total for sid, x in w.items()}


def weight_stats(weights: Mapping[str, float]) -> dict[str, float]:
    """Entropy of the sampling distribution (nats, and normalised by log n: 1 = uniform), its size and extremes."""
    w = np.array([float(x) for x in weights.values()], np.float64)
    n = len(w)
    if n == 0 or w.sum() <= 0:
        return {"n": float(n), "entropy": 0.0, "entropy_norm": 0.0, "max": 0.0, "min": 0.0}
    p = w / w.sum()
    nz = p[p > 0]
    h = float(-(nz * np.log(nz)).sum())
    return {"n": float(n), "entropy": h, "entropy_norm": h / np.log(n) if n > 1 else 1.0, "max": float(p.max()),
            "min": float(p.min())}  # fmt: skip
