"""Rollout contexts (paper §4.3.2): the L states of a policy's rollout in a scenario that the predictor reads.

From one finished episode (`sim.sampler.EpisodeRecord`): L = 20 frames, the union of the first frames (how the
episode starts), the minimum-TTC frames (where it was most dangerous) and frames spread uniformly over the
episode, default 3 / 5 / 12; duplicates are replaced by the next unused uniform frame so there are exactly L
distinct frames when the episode has that many (fewer otherwise; the arrays then repeat the last frame and
`mask` says which are real). The context stores the observations at those frames (the predictor computes the
current policy's actions and the critics' Q-values from them when it scores), their frame indices and TTCs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.sampler import EpisodeRecord

CONTEXT_LENGTH = 20
CONTEXT_SPLIT = (3, 5, 12)
"""Initial / minimum-TTC / uniformly spread frames of a context (sum = L)."""


def context_frames(ttc: NDArray[np.floating], length: int = CONTEXT_LENGTH,
                   split: tuple[int, int, int] = CONTEXT_SPLIT) -> NDArray[np.int64]:  # fmt: skip
    """Sorted distinct frame indices (module docstring) of an episode with per-frame TTC `ttc` [T]."""
    t = len(ttc)
    if t == 0:
        raise ValueError("an empty rollout has no context")
    if sum(split) != length:
        raise ValueError(f"context split {split} does not sum to L = {length}")
    first, low, spread = split
    chosen: list[int] = list(range(min(first, t)))
    finite = np.where(np.isfinite(ttc), ttc, np.inf)
    for i in np.argsort(finite, kind="stable"):
        if len(chosen) >= first + low:
            break
        if np.isfinite(finite[i]) and int(i) not in chosen:
            chosen.append(int(i))
    evenly = np.linspace(0, t - 1, num=spread).round().astype(int)
    denser = np.linspace(0, t - 1, num=4 * spread).round().astype(int)  # stand-ins for frames taken already
    for i in (*evenly, *denser):
        if len(chosen) >= length:
            break
        if int(i) not in chosen:
            chosen.append(int(i))
    for i in range(t):  # short or TTC-less episodes: fill from the remaining frames
        if len(chosen) >= min(length, t):
            break
        if i not in chosen:
            chosen.append(i)
    return np.array(sorted(chosen[:length]), dtype=np.int64)


def episode_context(record: EpisodeRecord, length: int = CONTEXT_LENGTH,
                    split: tuple[int, int, int] = CONTEXT_SPLIT) -> dict[str, NDArray[Any]]:  # fmt: skip
    """The context arrays of one episode: states float32[L, D], frames int32[L], ttc float32[L], mask bool[L]."""
    frames = context_frames(record.ttc, length, split)
    n = len(frames)
    idx = np.concatenate([frames, np.full(length - n, frames[-1])]).astype(np.int64)
    mask = np.arange(length) < n
    return {
        "states": record.obs[idx].astype(np.float32),
        "frames": idx.astype(np.int32),
        "ttc": record.ttc[idx].astype(np.float32),
        "mask": mask,
    }
