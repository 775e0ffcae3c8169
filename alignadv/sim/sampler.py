"""Scenario samplers: which scenario each sub-environment resets into (interface + registry).

The environments ask their `ScenarioSampler` for scenario ids whenever sub-environments reset;
the sampler sees the ids the environment can play (`bind`) and the environment's random generator,
so a seeded reset is reproducible. A sampler can be swapped at run time (`env.set_sampler(...)`,
e.g. by a curriculum), and `WeightedSampler.set_weights` re-weights in place (the paper's W over
the scenario library). A new sampling rule is one new class registered in `SAMPLERS` (STYLE
habit 3). Samplers never touch simulator state.

This module is the environments' reset hook (they sit in the simulator layer and cannot import the
curriculum); the curriculum's own samplers over the scenario library — the paper's uniform, static,
history and capability-aligned rules — live in `alignadv/curriculum/samplers.py` and implement this
`ScenarioSampler`, so any of them can be handed to an env.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import AlignADVError
from alignadv.scenario.types import AdversarialVariant


class SamplerError(AlignADVError):
    """A sampler was configured with ids or weights that do not fit the environment's scenarios."""

    exit_code = 2


@dataclass(frozen=True, eq=False)
class EpisodeRecord:
    """One finished episode, as the vector env hands it to `ScenarioSampler.episodes_ended`.

    scenario_id: what was played (a pool scenario, or an adversarial variant's id); base_id its base;
    metrics: `metrics.EpisodeMetrics` of the episode as plain values (crash, route_completion, success, ...);
    ego_xy float32[T, 2] m and ego_heading float32[T] rad: the ego's poses from the reset on;
    ttc float32[T] s: per-step time-to-collision (inf: none); obs float32[T, D]: the observations the policy
    saw (the first is the reset observation). Only recorded for samplers with `wants_rollouts`."""

    scenario_id: str
    base_id: str
    metrics: Mapping[str, Any]
    ego_xy: NDArray[np.float32]
    ego_heading: NDArray[np.float32]
    ttc: NDArray[np.float32]
    obs: NDArray[np.float32]


class ScenarioSampler(ABC):
    """Chooses scenario ids for resetting sub-environments.

    A sampler may also hand out ids of adversarial variants of pool scenarios (a curriculum that perturbs
    scenarios): `variant_of(id)` then returns the variant, and the vector env plays it on its base's row. A
    sampler with `wants_rollouts` gets every finished episode (`episodes_ended`), e.g. to write outcomes back.
    """

    wants_rollouts: ClassVar[bool] = False

    def __init__(self) -> None:
        self._ids: tuple[str, ...] = ()

    def bind(self, ids: Sequence[str]) -> None:
        """Called by the environment with the ids it can play (its scenario pool), before sampling."""
        if not ids:
            raise SamplerError("a sampler needs at least one scenario id")
        self._ids = tuple(ids)
        self._check()

    def _check(self) -> None:  # noqa: B027  (optional hook, not abstract)
        """Validate the sampler's own ids/weights against the bound pool (override)."""

    @property
    def ids(self) -> tuple[str, ...]:
        return self._ids

    @abstractmethod
    def sample(self, n: int, rng: np.random.Generator, env_index: NDArray[np.int64] | None = None) -> list[str]:
        """n scenario ids for the sub-environments `env_index` (int64[n], None: 0..n-1) that reset now."""

    def variant_of(self, scenario_id: str) -> AdversarialVariant | None:
        """The adversarial variant an id returned by `sample` stands for (None: a scenario of the pool)."""
        return None

    def episodes_ended(self, episodes: Sequence[EpisodeRecord]) -> None:  # noqa: B027  (optional hook)
        """Finished episodes (only called when `wants_rollouts`); must not block the step loop for long."""

    def played(self, wanted: str, actual: str) -> None:  # noqa: B027  (optional hook)
        """The env played `actual` instead of `wanted` (its row was busy with another variant of the base)."""

    def close(self) -> None:  # noqa: B027  (optional hook)
        """Release what the sampler holds (threads, connections); the env calls it from `close()`."""


class UniformSampler(ScenarioSampler):
    """Every scenario of the pool with equal probability (independent draws)."""

    def sample(self, n: int, rng: np.random.Generator, env_index: NDArray[np.int64] | None = None) -> list[str]:
        return [self._ids[i] for i in rng.integers(0, len(self._ids), size=n)]


class WeightedSampler(ScenarioSampler):
    """Draws ids with probability proportional to `weights` (id -> weight >= 0; unlisted ids weigh 0)."""

    def __init__(self, weights: Mapping[str, float]) -> None:
        super().__init__()
        self._weights = dict(weights)
        self._p: NDArray[np.float64] | None = None

    def set_weights(self, weights: Mapping[str, float]) -> None:
        """Replace the weights (takes effect at the next reset)."""
        self._weights = dict(weights)
        if self._ids:
            self._check()

    def _check(self) -> None:
        unknown = sorted(set(self._weights) - set(self._ids))
        if unknown:
            raise SamplerError(f"weights for unknown scenario ids: {', '.join(unknown[:5])}")
        w = np.array([float(self._weights.get(i, 0.0)) for i in self._ids])
        if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise SamplerError("weights must be finite, >= 0 and not all zero")
        self._p = w / w.sum()

    def sample(self, n: int, rng: np.random.Generator, env_index: NDArray[np.int64] | None = None) -> list[str]:
        if self._p is None:
            raise SamplerError("WeightedSampler used before bind()")
        return [self._ids[i] for i in rng.choice(len(self._ids), size=n, p=self._p)]


class FixedSampler(ScenarioSampler):
    """The given ids in order, cycling: reset k (over all sub-environments) plays ids[k % len(ids)]."""

    def __init__(self, ids: Sequence[str]) -> None:
        super().__init__()
        if not ids:
            raise SamplerError("FixedSampler needs at least one id")
        self._order = tuple(ids)
        self._next = 0

    def _check(self) -> None:
        unknown = sorted(set(self._order) - set(self._ids))
        if unknown:
            raise SamplerError(f"unknown scenario ids: {', '.join(unknown[:5])}")

    def restart(self) -> None:
        """Start again from ids[0] (the environments call this on a seeded reset)."""
        self._next = 0

    def sample(self, n: int, rng: np.random.Generator, env_index: NDArray[np.int64] | None = None) -> list[str]:
        out = [self._order[(self._next + k) % len(self._order)] for k in range(n)]
        self._next = (self._next + n) % len(self._order)
        return out


SAMPLERS: dict[str, type[ScenarioSampler]] = {
    "uniform": UniformSampler,
    "weighted": WeightedSampler,
    "fixed": FixedSampler,
}
"""Sampler classes by name (`make_sampler`)."""


def make_sampler(spec: ScenarioSampler | str | None, **kwargs: Any) -> ScenarioSampler:
    """A sampler from an instance, a registered name (+ constructor kwargs) or None (uniform)."""
    if isinstance(spec, ScenarioSampler):
        return spec
    name = spec or "uniform"
    try:
        cls = SAMPLERS[name]
    except KeyError:
        raise SamplerError(f"unknown sampler '{name}' (known: {', '.join(SAMPLERS)})") from None
    return cls(**kwargs)
