"""The self-expanding scenario library Φ̃_t = Φ ∪ Φ_adv(t) (paper §4.4): the interface and an in-memory version.

`ScenarioLibrary` is what the curriculum, the generator and the learner share (DESIGN.md "Interfaces",
"Redis layout"):

- base scenarios Φ per split (immutable once added);
- adversarial variants per base, at most N_max (paper Table 1: 5); adding one beyond the capacity evicts
  the oldest in the same atomic step (`add_variant` returns what it evicted);
- versioned sampling weights: `publish_weights` writes a complete new version and then makes it current,
  so a reader (`weights()`) only ever sees a whole version;
- per-scenario episode outcomes, the rollout context the capability predictor reads (L = 20 states of the
  previous policy's rollout), and the ego prior of each base (its last 5 ego trajectories, CAT's deque).

`MemoryLibrary` implements it in process memory for unit tests and single-process runs; the Redis
implementation (`redis_library.RedisLibrary`) passes the same shared test suite (tests/unit/curriculum). Nothing here
imports a service library, and this module never samples or trains.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from alignadv.errors import AlignADVError
from alignadv.scenario.types import AdversarialVariant, Scenario

N_MAX = 5
"""N_max, adversarial variants kept per base scenario (paper Table 1)."""
EGO_PRIOR_LENGTH = 5
"""Ego trajectories kept per base for the CAT score's ego prior (CAT's deque of the last 5)."""


class LibraryError(AlignADVError):
    """A library request names an unknown scenario or breaks the library's rules."""

    exit_code = 12


@dataclass(frozen=True)
class Outcome:
    """One episode's result in one library scenario (paper §5: crash, route completion, success, cost)."""

    crash: bool
    route_completion: float
    success: bool
    cost: float = 0.0
    env_steps: int = 0
    """Training step t at which the episode ended (for history-based sampling and staleness)."""


@dataclass(frozen=True, eq=False)
class WeightVersion:
    """A complete set of sampling weights: version number, scenario id -> weight (>= 0), who made it."""

    version: int
    weights: Mapping[str, float]
    source: str = ""
    env_steps: int = 0


class ScenarioLibrary(Protocol):
    """Φ̃_t shared by curriculum, generator and learner (module docstring)."""

    capacity: int

    def add_base(self, scenario: Scenario, split: str) -> None: ...
    def bases(self, split: str) -> tuple[str, ...]: ...
    def scenario(self, scenario_id: str) -> Scenario | AdversarialVariant: ...
    def add_variant(self, variant: AdversarialVariant) -> tuple[str, ...]: ...
    def variants(self, base_id: str) -> tuple[str, ...]: ...
    def ids(self, split: str) -> tuple[str, ...]: ...
    def publish_weights(self, weights: Mapping[str, float], source: str = "", env_steps: int = 0) -> int: ...
    def weights(self) -> WeightVersion | None: ...
    def record_outcome(self, scenario_id: str, outcome: Outcome) -> None: ...
    def outcomes(self, scenario_id: str) -> tuple[Outcome, ...]: ...
    def set_context(self, scenario_id: str, context: Mapping[str, NDArray[Any]]) -> None: ...
    def context(self, scenario_id: str) -> Mapping[str, NDArray[Any]] | None: ...
    def push_ego_trajectory(self, base_id: str, trajectory: NDArray[np.float32]) -> None: ...
    def ego_prior(self, base_id: str) -> tuple[NDArray[np.float32], ...]: ...
    def size(self) -> int: ...
    def count(self, name: str, by: int = 1) -> int: ...
    def counters(self) -> dict[str, int]: ...
    def set_env_steps(self, steps: int) -> None: ...
    def env_steps(self) -> int: ...


@dataclass
class MemoryLibrary:
    """`ScenarioLibrary` in process memory (one lock; every method is atomic)."""

    capacity: int = N_MAX
    max_outcomes: int = 100
    _bases: dict[str, list[str]] = field(default_factory=dict)
    _split_of: dict[str, str] = field(default_factory=dict)
    _items: dict[str, Scenario | AdversarialVariant] = field(default_factory=dict)
    _variants: dict[str, list[str]] = field(default_factory=dict)
    _sequence: int = 0
    _weights: WeightVersion | None = None
    _outcomes: dict[str, deque[Outcome]] = field(default_factory=dict)
    _contexts: dict[str, dict[str, NDArray[Any]]] = field(default_factory=dict)
    _priors: dict[str, deque[NDArray[np.float32]]] = field(default_factory=dict)
    _counters: dict[str, int] = field(default_factory=dict)
    _env_steps: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def __post_init__(self) -> None:
        if self.capacity < 1:
            raise LibraryError(f"capacity must be >= 1, got {self.capacity}")

    def add_base(self, scenario: Scenario, split: str) -> None:
        with self._lock:
            known = self._items.get(scenario.id)
            if known is not None and (not isinstance(known, Scenario) or self._split_of.get(scenario.id) != split):
                raise LibraryError(f"{scenario.id}: already in the library as another scenario or split")
            if known is None:
                self._items[scenario.id] = scenario
                self._split_of[scenario.id] = split
                self._bases.setdefault(split, []).append(scenario.id)
                self._variants[scenario.id] = []

    def bases(self, split: str) -> tuple[str, ...]:
        with self._lock:
            return tuple(self._bases.get(split, ()))

    def scenario(self, scenario_id: str) -> Scenario | AdversarialVariant:
        with self._lock:
            try:
                return self._items[scenario_id]
            except KeyError:
                raise LibraryError(f"{scenario_id}: no such scenario in the library") from None

    def add_variant(self, variant: AdversarialVariant) -> tuple[str, ...]:
        """Insert `variant` (its sequence number assigned here) and evict the oldest beyond the capacity."""
        with self._lock:
            if variant.base_id not in self._variants:
                raise LibraryError(f"{variant.id}: its base {variant.base_id} is not in the library")
            if variant.id in self._items:
                raise LibraryError(f"{variant.id}: a scenario with this id is already in the library")
            self._sequence += 1
            self._items[variant.id] = replace(variant, sequence=self._sequence)
            kept = self._variants[variant.base_id]
            kept.append(variant.id)
            evicted = tuple(kept[: max(0, len(kept) - self.capacity)])
            del kept[: len(evicted)]
            for vid in evicted:
                del self._items[vid]
                self._outcomes.pop(vid, None)
                self._contexts.pop(vid, None)
            return evicted

    def variants(self, base_id: str) -> tuple[str, ...]:
        with self._lock:
            if base_id not in self._variants:
                raise LibraryError(f"{base_id}: no such base scenario")
            return tuple(self._variants[base_id])

    def ids(self, split: str) -> tuple[str, ...]:
        """Φ ∪ Φ_adv of a split: every base, each followed by its current variants (oldest first)."""
        with self._lock:
            return tuple(x for b in self._bases.get(split, ()) for x in (b, *self._variants[b]))

    def publish_weights(self, weights: Mapping[str, float], source: str = "", env_steps: int = 0) -> int:
        clean: dict[str, float] = {}
        for sid, w in weights.items():
            w = float(w)
            if not np.isfinite(w) or w < 0:
                raise LibraryError(f"{sid}: weight {w} is not finite and >= 0")
            clean[sid] = w
        with self._lock:
            unknown = sorted(set(clean) - set(self._items))
            if unknown:
                raise LibraryError(f"weights for scenarios not in the library: {', '.join(unknown[:5])}")
            version = (self._weights.version if self._weights else 0) + 1
            self._weights = WeightVersion(version, dict(clean), source, env_steps)
            return version

    def weights(self) -> WeightVersion | None:
        with self._lock:
            return self._weights

    def record_outcome(self, scenario_id: str, outcome: Outcome) -> None:
        with self._lock:
            if scenario_id not in self._items:
                raise LibraryError(f"{scenario_id}: no such scenario in the library")
            self._outcomes.setdefault(scenario_id, deque(maxlen=self.max_outcomes)).append(outcome)

    def outcomes(self, scenario_id: str) -> tuple[Outcome, ...]:
        with self._lock:
            return tuple(self._outcomes.get(scenario_id, ()))

    def set_context(self, scenario_id: str, context: Mapping[str, NDArray[Any]]) -> None:
        with self._lock:
            if scenario_id not in self._items:
                raise LibraryError(f"{scenario_id}: no such scenario in the library")
            self._contexts[scenario_id] = {k: np.array(v) for k, v in context.items()}

    def context(self, scenario_id: str) -> Mapping[str, NDArray[Any]] | None:
        with self._lock:
            return self._contexts.get(scenario_id)

    def push_ego_trajectory(self, base_id: str, trajectory: NDArray[np.float32]) -> None:
        traj = np.asarray(trajectory, np.float32)
        if traj.ndim != 2 or traj.shape[1] < 2:
            raise LibraryError(f"{base_id}: an ego trajectory is float32[T, >= 2], got shape {traj.shape}")
        with self._lock:
            if base_id not in self._variants:
                raise LibraryError(f"{base_id}: no such base scenario")
            self._priors.setdefault(base_id, deque(maxlen=EGO_PRIOR_LENGTH)).append(traj.copy())

    def ego_prior(self, base_id: str) -> tuple[NDArray[np.float32], ...]:
        with self._lock:
            return tuple(self._priors.get(base_id, ()))

    def size(self) -> int:
        """Number of live scenarios (bases and variants) over all splits."""
        with self._lock:
            return len(self._items)

    def count(self, name: str, by: int = 1) -> int:
        """Add `by` to the named counter (episodes, generation misses, ...); returns the new value."""
        with self._lock:
            self._counters[name] = self._counters.get(name, 0) + int(by)
            return self._counters[name]

    def counters(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counters)

    def set_env_steps(self, steps: int) -> None:
        """Publish the learner's env-step counter (the coordinator schedules re-weighting by it)."""
        with self._lock:
            self._env_steps = int(steps)

    def env_steps(self) -> int:
        with self._lock:
            return self._env_steps


def library_from(scenarios: Sequence[Scenario], split: str, capacity: int = N_MAX) -> MemoryLibrary:
    """A MemoryLibrary holding `scenarios` as the bases of one split."""
    lib = MemoryLibrary(capacity=capacity)
    for s in scenarios:
        lib.add_base(s, split)
    return lib
