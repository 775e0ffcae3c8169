"""K candidate futures of the forecaster: the mode means after CAT's NMS, with their probabilities.

`forecast(model, features, k)` runs G_ψ in batches without gradients, keeps k modes per sample by `nms.select`
(most probable first) and returns their trajectories (metres, agent frame), the mode probabilities
renormalised over the kept k (P(τ_adv^j | φ_his) of the CAT score) and the raw mixture for `log_prob`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from numpy.typing import NDArray

from alignadv.generator.config import NMSConfig
from alignadv.generator.features import Features
from alignadv.generator.model import Forecaster, as_tensors
from alignadv.generator.nms import select


@dataclass(frozen=True, eq=False)
class Forecast:
    """trajectories float32[B, K, F, 2] m (agent frame), probs float32[B, K] (sum 1 per sample), modes int64[B, K]
    (which raw mode each is)."""

    trajectories: NDArray[np.float32]
    probs: NDArray[np.float32]
    modes: NDArray[np.int64]


@torch.no_grad()
def forecast(model: Forecaster, f: Features, k: int | None = None, nms: NMSConfig | None = None,
             batch: int = 256) -> Forecast:  # fmt: skip
    """The k best NMS-diverse futures of every sample of `f` (module docstring)."""
    k = k or model.cfg.k
    nms = nms or NMSConfig()
    model.eval()
    trajs, probs, modes = [], [], []
    for lo in range(0, f.size, batch):
        part = f.take(np.arange(lo, min(lo + batch, f.size)))
        mu, _, logits = model(as_tensors(part))
        p = torch.softmax(logits, dim=-1).numpy()
        m = mu.numpy()
        keep = select(m[:, :, -1], p, part.speed, k, nms)
        rows = np.arange(len(keep))[:, None]
        pk = p[rows, keep]
        trajs.append(m[rows, keep].astype(np.float32))
        probs.append((pk / np.maximum(pk.sum(1, keepdims=True), 1e-12)).astype(np.float32))
        modes.append(keep)
    return Forecast(np.concatenate(trajs), np.concatenate(probs), np.concatenate(modes))
