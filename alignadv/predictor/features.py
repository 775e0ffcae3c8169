"""The capability predictor's per-scenario features (paper §4.3.2) from a rollout context and the policies.

For a context of L states s_ctx (from the previous policy's rollout, `alignadv.curriculum.context`):
a_ctx = π_θ(s_ctx) ∈ R^{L×2}; q_t = [Q_θ,1, Q_θ,2, Q_E1,1, Q_E1,2, Q_E2,1, Q_E2,2](s_t, a_t) ∈ R^6 (the current
policy's twin critics and the two expert policies', all at the current policy's action); u_ctx ∈ R^24 the mean,
max, min and standard deviation of each of the six Q components over the (real, unmasked) context states.
Policies are anything with `act(obs) -> [N, 2]` and `q(obs, actions) -> (q1 [N], q2 [N])` (e.g.
`alignadv.rl.bundle.PolicyBundle`). Batched over scenarios: one call per policy for all contexts at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from alignadv.predictor.base import PredictorError

Q_COMPONENTS = ("self_1", "self_2", "e1_1", "e1_2", "e2_1", "e2_2")
STATS = ("mean", "max", "min", "std")


class Critic(Protocol):
    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]: ...
    def q(self, obs: NDArray[np.float32], actions: NDArray[np.float32]) -> tuple[NDArray[np.float32], ...]: ...


@dataclass(frozen=True, eq=False)
class ContextFeatures:
    """Per scenario: actions float32[S, L, 2], q float32[S, L, 6], u float32[S, 24], mask bool[S, L]."""

    actions: NDArray[np.float32]
    q: NDArray[np.float32]
    u: NDArray[np.float32]
    mask: NDArray[np.bool_]


def q_statistics(q: NDArray[np.floating], mask: NDArray[np.bool_]) -> NDArray[np.float32]:
    """u_ctx float32[S, 24]: mean, max, min, std of each Q component over the masked-in states (stat-major)."""
    q = np.asarray(q, np.float64)
    m = np.asarray(mask, bool)[..., None]
    if not m.any(axis=1).all():
        raise PredictorError("every context needs at least one real state")
    n = m.sum(axis=1)
    mean = np.where(m, q, 0.0).sum(axis=1) / n
    hi = np.where(m, q, -np.inf).max(axis=1)
    lo = np.where(m, q, np.inf).min(axis=1)
    std = np.sqrt(np.where(m, (q - mean[:, None]) ** 2, 0.0).sum(axis=1) / n)
    return np.concatenate([mean, hi, lo, std], axis=1).astype(np.float32)


def context_features(policy: Critic, experts: Sequence[Critic], states: NDArray[np.floating],
                     mask: NDArray[np.bool_] | None = None) -> ContextFeatures:  # fmt: skip
    """The features of S contexts `states` float32[S, L, D] (module docstring); `experts` = (π_E1, π_E2)."""
    x = np.asarray(states, np.float32)
    if x.ndim != 3:
        raise PredictorError(f"contexts are float32[S, L, D], got shape {x.shape}")
    if len(experts) != 2:
        raise PredictorError(f"the Q features need two expert policies, got {len(experts)}")
    s, length, d = x.shape
    flat = x.reshape(s * length, d)
    a = np.asarray(policy.act(flat), np.float32)
    cols = []
    for critic in (policy, *experts):
        q1, q2 = critic.q(flat, a)
        cols += [np.asarray(q1, np.float32).reshape(-1), np.asarray(q2, np.float32).reshape(-1)]
    q = np.stack(cols, axis=1).reshape(s, length, 6)
    m = np.ones((s, length), bool) if mask is None else np.asarray(mask, bool)
    return ContextFeatures(a.reshape(s, length, 2), q, q_statistics(q, m), m)
