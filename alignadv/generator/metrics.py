"""Forecasting metrics: minADE_K, minFDE_K and miss rate over K predicted futures (Argoverse / WOMD style).

For B samples, predictions [B, K, T, 2] ordered by confidence (the first K are used), the logged future
[B, T, 2] and its validity [B, T]: ADE = mean L2 over valid steps, FDE = L2 at the last valid step; the min
is over the K modes; a miss is minFDE > `miss_threshold` (2 m, the Argoverse convention). Pure NumPy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

MISS_THRESHOLD_M = 2.0


def errors(
    pred: NDArray[np.floating], future: NDArray[np.floating], valid: NDArray[np.bool_]
) -> tuple[NDArray, NDArray]:
    """(ADE [B, K], FDE [B, K]) in metres."""
    d = np.linalg.norm(np.asarray(pred, np.float64) - np.asarray(future, np.float64)[:, None], axis=-1)
    w = valid[:, None].astype(np.float64)
    ade = (d * w).sum(-1) / np.maximum(w.sum(-1), 1.0)
    last = np.maximum(valid.shape[1] - 1 - np.argmax(valid[:, ::-1], axis=1), 0)
    fde = d[np.arange(len(d)), :, last]
    return ade, fde


def summary(
    pred: NDArray[np.floating], future: NDArray[np.floating], valid: NDArray[np.bool_], k: int,
    miss_threshold: float = MISS_THRESHOLD_M,
) -> dict[str, float]:  # fmt: skip
    """{"minADE", "minFDE", "miss_rate", "n"} at K = k."""
    ade, fde = errors(pred[:, :k], future, valid)
    min_fde = fde.min(axis=1)
    return {"minADE": float(ade.min(axis=1).mean()), "minFDE": float(min_fde.mean()),
            "miss_rate": float((min_fde > miss_threshold).mean()), "n": len(ade)}  # fmt: skip
