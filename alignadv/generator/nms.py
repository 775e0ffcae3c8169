"""CAT's non-maximum suppression of candidate goals: K diverse futures out of the decoder's raw modes.

Greedy by mode probability: a mode is kept unless its end point lies within r of an already kept one's, with
r = radius · s(v), s rising linearly from `low_scale` at `low_speed` to 1 at `high_speed` (CAT: 7.2 m, 0.5 →
1.0 over 1.4 → 11 m/s; a slow car's futures are closer together). When fewer than K survive, the most probable
suppressed modes fill the set (CAT pads with random dense goals; ours are the decoder's next best), so every
sample yields exactly K candidates. Pure NumPy.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.generator.config import NMSConfig


def radius(speed: NDArray[np.floating], cfg: NMSConfig) -> NDArray[np.float64]:
    """m, the suppression radius at each speed [B] m/s."""
    u = np.clip((np.asarray(speed, np.float64) - cfg.low_speed) / (cfg.high_speed - cfg.low_speed), 0.0, 1.0)
    return cfg.radius * (cfg.low_scale + (1.0 - cfg.low_scale) * u)


def select(
    goals: NDArray[np.floating], probs: NDArray[np.floating], speed: NDArray[np.floating], k: int, cfg: NMSConfig
) -> NDArray[np.int64]:
    """int64[B, k] mode indices: greedy NMS on the end points `goals` [B, M, 2] by `probs` [B, M] (docstring)."""
    b, m = probs.shape
    if k > m:
        raise ValueError(f"K = {k} candidates need at least K raw modes, the model has {m}")
    r2 = radius(speed, cfg) ** 2
    out = np.zeros((b, k), np.int64)
    for i in range(b):
        order = np.argsort(-probs[i], kind="stable")
        kept: list[int] = []
        rest: list[int] = []
        for j in order:
            if len(kept) < k and all(np.sum((goals[i, j] - goals[i, q]) ** 2) > r2[i] for q in kept):
                kept.append(int(j))
            else:
                rest.append(int(j))
        out[i] = (kept + rest)[:k]
    return out
