"""Probe states S_probe (paper §4.3.1): the standard inputs a policy's behavioural fingerprint is taken on.

From a state data set D_state (observations of several policies' rollouts on naturalistic scenarios, with each
state's time-to-collision): S_rep, the K-Means centroids of D_state (typical driving), and S_crit, the states of
smallest TTC above `min_ttc` (the safety-critical boundary; a TTC of 0 is a state already in contact), united
and de-duplicated. Our split for M = 149 (the
paper's M): `n_rep` = 100 centroids, then the lowest-TTC states in increasing TTC, each skipped when it lies
within `min_distance` of a state already chosen, until M states are chosen (49 critical ones when none is
skipped among the centroids). A `ProbeSet` is a versioned artefact (`save` / `load`: one .npz with its
metadata, written atomically) so that fingerprints of different runs are comparable.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.predictor.base import PredictorError

PROBE_COUNT = 149
"""M, probe states (paper Table 1)."""
REPRESENTATIVE = 100
"""|S_rep|, K-Means centroids among the M probes (the rest: minimum-TTC states)."""
REP, CRIT = 0, 1
"""`ProbeSet.kind` values."""


@dataclass(frozen=True, eq=False)
class ProbeSet:
    """M probe states: states float32[M, D], kind int8[M] (REP / CRIT), ttc float32[M] (NaN for centroids)."""

    states: NDArray[np.float32]
    kind: NDArray[np.int8]
    ttc: NDArray[np.float32]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def m(self) -> int:
        return len(self.states)

    @property
    def digest(self) -> str:
        """Content hash of the states (fingerprints are comparable only over the same probe set)."""
        return hashlib.sha256(np.ascontiguousarray(self.states, np.float32).tobytes()).hexdigest()

    def save(self, path: str | Path) -> Path:
        """Write `path` (.npz) atomically: the arrays and the metadata (with the digest)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        meta = {**self.meta, "digest": self.digest, "m": self.m}
        np.savez(tmp, states=self.states, kind=self.kind, ttc=self.ttc, meta=np.array(json.dumps(meta, sort_keys=True)))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> ProbeSet:
        """Read a saved probe set; PredictorError when the file is not one or its digest does not match."""
        try:
            with np.load(Path(path), allow_pickle=False) as z:
                out = cls(z["states"], z["kind"], z["ttc"], json.loads(str(z["meta"])))
        except (OSError, KeyError, ValueError) as exc:
            raise PredictorError(f"{path}: not a probe-state file ({exc})") from None
        if out.meta.get("digest") != out.digest:
            raise PredictorError(f"{path}: probe states do not match their recorded digest")
        return out


def select_probes(states: NDArray[np.floating], ttc: NDArray[np.floating], m: int = PROBE_COUNT,
                  n_rep: int = REPRESENTATIVE, seed: int = 0, min_distance: float = 1e-3, min_ttc: float = 0.1,
                  meta: dict[str, Any] | None = None) -> ProbeSet:  # fmt: skip
    """S_rep ∪ S_crit (module docstring) from D_state = `states` [N, D] with per-state `ttc` [N] (inf: none).

    Critical candidates have min_ttc < TTC < inf: a TTC of (about) 0 is a state already in contact, past the
    boundary the probes should sample."""
    from sklearn.cluster import KMeans

    x = np.asarray(states, np.float32)
    t = np.asarray(ttc, np.float64)
    if x.ndim != 2 or len(t) != len(x):
        raise PredictorError(f"probe selection needs states [N, D] and ttc [N], got {x.shape} and {t.shape}")
    if not 0 < n_rep <= m or len(x) < n_rep:
        raise PredictorError(f"cannot take {n_rep} centroids for {m} probes from {len(x)} states")
    centroids = KMeans(n_clusters=n_rep, n_init=4, random_state=seed).fit(x).cluster_centers_.astype(np.float32)
    chosen, kinds, ttcs = list(centroids), [REP] * n_rep, [np.nan] * n_rep
    candidate = np.isfinite(t) & (t > min_ttc)
    for i in np.argsort(np.where(candidate, t, np.inf), kind="stable"):
        if len(chosen) >= m or not candidate[i]:
            break
        if np.min(np.linalg.norm(np.asarray(chosen) - x[i], axis=1)) < min_distance:
            continue  # a duplicate of a chosen state
        chosen.append(x[i])
        kinds.append(CRIT)
        ttcs.append(float(t[i]))
    info = {"n_states": len(x), "n_rep": n_rep, "n_crit": len(chosen) - n_rep, "seed": seed, "min_ttc": min_ttc,
            **(meta or {})}  # fmt: skip
    return ProbeSet(np.stack(chosen).astype(np.float32), np.array(kinds, np.int8), np.array(ttcs, np.float32), info)
