"""The capability predictor as a registered `Predictor` ("capability"): p̂ = C_ω(f_θ, a_ctx, q_ctx, u_ctx).

Loaded once: the trained model (`train.CapabilityCheckpoint`; default `$ALIGNADV_CAPABILITY_MODEL`, else the
published `results/predictor/table3/capability.pt`), the probe states and the two expert bundles. Per policy
version (the server caches the `PolicyBundle` by folder and weights-file time): the fingerprint on the probes.
Per request: every id's context — its own, or for a variant never played its base's (same map and opening,
the learner writes both) — stacked into one batch, the features (`features.context_features`: one actor and
three twin-critic passes over all states) and one model pass. An id with no context at all (nor its base)
gets `prior` (0.5, the history baseline's rule for an unplayed scenario); how many did is in `last_counts`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from alignadv.predictor.base import Need, PredictorError, PredictorInputs, register
from alignadv.predictor.features import context_features
from alignadv.predictor.fingerprint import fingerprint
from alignadv.predictor.probes import ProbeSet

MODEL = Path("results/predictor/table3/capability.pt")
MODEL_ENV = "ALIGNADV_CAPABILITY_MODEL"
"""Environment variable naming another model file for the default (the predictor server's way to pick one)."""
PROBES = Path("results/predictor/probes/probes.npz")
EXPERTS = (Path("results/experts/e1/bundle"), Path("results/experts/e2/bundle"))


def newest_policy(path: str | Path) -> Path:
    """A bundle folder itself, or the newest `step_N` bundle of a run's `policies/` (or of the folder itself)."""
    p = Path(path)
    if (p / "bundle.json").is_file():
        return p
    for folder in (p / "policies", p / "learner" / "policies", p):
        steps = sorted(folder.glob("step_*")) if folder.is_dir() else []
        if steps:
            return steps[-1]
    raise PredictorError(f"no policy bundle at {p} (a bundle folder, or a run folder with policies/step_N)")


def newest_step(path: str | Path) -> int | None:
    """The env-step count of the newest `step_N` policy under a run folder (None: none yet, or a plain bundle)."""
    try:
        found = newest_policy(path)
    except PredictorError:
        return None
    return int(found.name.split("_")[1]) if found.name.startswith("step_") else None


@register
class CapabilityPredictor:
    """p̂ from the trained capability model (module docstring)."""

    name: ClassVar[str] = "capability"
    needs: ClassVar[frozenset[Need]] = frozenset({"policy", "context"})

    def __init__(self, model: str | Path | None = None, probes: str | Path = PROBES,
                 experts: tuple[str | Path, ...] = EXPERTS, prior: float = 0.5) -> None:  # fmt: skip
        from alignadv.predictor.train import CapabilityCheckpoint
        from alignadv.rl.bundle import PolicyBundle
        from alignadv.settings import resolve_path

        self.ckpt = CapabilityCheckpoint.load(resolve_path(Path(model or os.environ.get(MODEL_ENV) or MODEL)))
        self.probes = ProbeSet.load(resolve_path(Path(probes)))
        if 2 * self.probes.m != self.ckpt.model.cfg.fingerprint_dim:
            raise PredictorError(f"the model takes fingerprints of {self.ckpt.model.cfg.fingerprint_dim} values, the "
                                 f"probe set gives {2 * self.probes.m}")  # fmt: skip
        self.experts = [PolicyBundle.load(resolve_path(Path(e))) for e in experts]
        self.prior = prior
        self._fingerprints: dict[str, np.ndarray] = {}
        self.last_counts: dict[str, float] = {}

    def fingerprint_of(self, policy: Any) -> np.ndarray:
        key = f"{getattr(policy, 'source', '')}#{id(policy)}"  # a reloaded bundle (new weights, same folder) is new
        if key not in self._fingerprints:
            self._fingerprints = {key: fingerprint(policy, self.probes)}  # one policy version at a time
        return self._fingerprints[key]

    def predict(self, inputs: PredictorInputs) -> dict[str, float]:
        if inputs.policy is None:
            raise PredictorError("predictor 'capability' needs a policy (a policy bundle folder)")
        t0 = time.perf_counter()
        have = [sid for sid in inputs.ids if inputs.contexts.get(sid) is not None]
        out = {sid: self.prior for sid in inputs.ids}
        t1 = t2 = t0
        if have:
            ctx = [inputs.contexts[sid] for sid in have]
            states = np.stack([np.asarray(c["states"], np.float32) for c in ctx])  # type: ignore[index]
            mask = np.stack([np.asarray(c["mask"], np.bool_) for c in ctx])  # type: ignore[index]
            if states.shape[1] != self.ckpt.model.cfg.context_length:
                raise PredictorError(f"contexts have {states.shape[1]} states, the model takes "
                                     f"{self.ckpt.model.cfg.context_length}")  # fmt: skip
            feats = context_features(inputs.policy, self.experts, states, mask)
            f = self.fingerprint_of(inputs.policy)
            t1 = time.perf_counter()
            p = self.ckpt.predict(f, feats.actions, feats.q, feats.u, feats.mask)
            t2 = time.perf_counter()
            out.update(zip(have, map(float, p), strict=True))
        self.last_counts = {"scored": len(have), "prior": len(inputs.ids) - len(have),
                            "features_s": t1 - t0, "model_s": t2 - t1}  # fmt: skip
        return out
