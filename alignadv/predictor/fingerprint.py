"""Behavioural fingerprints f_θ ∈ R^{2M} (paper §4.3.1) and the distances the paper's figures show.

f_θ = ⊕_m π_θ(s_probe^(m)): the policy's deterministic actions on the M probe states, concatenated. `policy` is
anything with `act(obs float32[N, D]) -> float32[N, 2]` (e.g. `alignadv.rl.bundle.PolicyBundle`), so this
module needs no RL library.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from alignadv.predictor.base import PredictorError
from alignadv.predictor.probes import ProbeSet


class Acting(Protocol):
    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]: ...


def fingerprint(policy: Acting, probes: ProbeSet) -> NDArray[np.float32]:
    """float32[2M]: the policy's actions on the probe states, probe by probe (steering, throttle)."""
    actions = np.asarray(policy.act(probes.states), np.float32)
    if actions.shape != (probes.m, 2):
        raise PredictorError(f"a policy must give float32[M, 2] actions on the probes, got {actions.shape}")
    return actions.reshape(-1)


def cosine_distances(fingerprints: NDArray[np.floating]) -> NDArray[np.float64]:
    """d_ij = 1 − f_i·f_j / (|f_i| |f_j|) for fingerprints [P, 2M] (a zero fingerprint is at distance 1)."""
    f = np.asarray(fingerprints, np.float64)
    norm = np.linalg.norm(f, axis=1, keepdims=True)
    unit = np.divide(f, norm, out=np.zeros_like(f), where=norm > 0)
    d = 1.0 - unit @ unit.T
    np.fill_diagonal(d, 0.0)
    return np.clip(d, 0.0, 2.0)
