"""Probe states (K-Means centroids ∪ minimum-TTC states, de-duplicated) and behavioural fingerprints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from alignadv.predictor.base import PredictorError
from alignadv.predictor.fingerprint import cosine_distances, fingerprint
from alignadv.predictor.probes import CRIT, REP, ProbeSet, select_probes


def _d_state(n: int = 2000, d: int = 12, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(0, 1, size=(8, d))
    x = (centres[rng.integers(0, 8, n)] + rng.normal(0, 0.02, size=(n, d))).astype(np.float32)
    ttc = np.where(rng.random(n) < 0.3, rng.uniform(0.2, 8.0, n), np.inf)
    return x, ttc


def test_probes_are_centroids_then_the_most_critical_states() -> None:
    x, ttc = _d_state()
    x[1] = x[0]  # two identical critical states: only one may be chosen
    ttc[0], ttc[1] = 0.11, 0.12
    ttc[2] = 0.0  # in contact already: never a probe
    p = select_probes(x, ttc, m=60, n_rep=40, min_ttc=0.1)
    assert p.m == 60 and (p.kind == REP).sum() == 40 and (p.kind == CRIT).sum() == 20
    crit = p.ttc[p.kind == CRIT]
    assert np.all(np.diff(crit) >= 0) and crit[0] == pytest.approx(0.11)
    assert 0.12 not in np.round(crit, 4) and 0.0 not in crit  # the duplicate and the contact state were skipped
    finite = np.sort(ttc[np.isfinite(ttc) & (ttc > 0.1)])
    assert crit[-1] <= finite[21]  # the lowest TTCs, up to the one duplicate
    assert p.meta["n_crit"] == 20 and np.all(np.isnan(p.ttc[p.kind == REP]))


def test_a_probe_set_round_trips_and_refuses_tampering(tmp_path: Path) -> None:
    p = select_probes(*_d_state(), m=30, n_rep=20, meta={"observation": "cat"})
    q = ProbeSet.load(p.save(tmp_path / "probes.npz"))
    np.testing.assert_array_equal(q.states, p.states)
    assert q.meta["observation"] == "cat" and q.digest == p.digest
    with np.load(tmp_path / "probes.npz") as z:
        np.savez(tmp_path / "bad.npz", states=z["states"] + 1, kind=z["kind"], ttc=z["ttc"], meta=z["meta"])
    with pytest.raises(PredictorError, match="digest"):
        ProbeSet.load(tmp_path / "bad.npz")
    with pytest.raises(PredictorError, match="not a probe-state file"):
        ProbeSet.load(tmp_path / "missing.npz")


class _Linear:
    def __init__(self, w: np.ndarray) -> None:
        self.w = w

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.tanh(obs @ self.w).astype(np.float32)


def test_fingerprints_and_their_cosine_distances() -> None:
    p = select_probes(*_d_state(), m=30, n_rep=20)
    rng = np.random.default_rng(1)
    a, b = _Linear(rng.normal(size=(12, 2))), _Linear(rng.normal(size=(12, 2)))
    fa, fb = fingerprint(a, p), fingerprint(b, p)
    assert fa.shape == (60,) and np.array_equal(fa, fingerprint(a, p))
    np.testing.assert_allclose(fa.reshape(30, 2), a.act(p.states))
    d = cosine_distances(np.stack([fa, fb, fa, np.zeros_like(fa)]))
    assert d[0, 2] == pytest.approx(0.0, abs=1e-9) and d[0, 1] > 0 and np.all(np.diag(d) == 0) and d[0, 3] == 1.0
    with pytest.raises(PredictorError, match="actions"):
        fingerprint(_Linear(rng.normal(size=(12, 3))), p)
