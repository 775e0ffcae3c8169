"""CAT's selection of the adversarial future (paper §4.2 eq. for τ*_adv), and the variant it becomes.

For one base scenario with K candidate futures τ_adv^j (probabilities P_j from the forecaster, renormalised
over the K) and an ego prior of trajectories τ_ego^i (the last 5 ego rollouts of the current policy in this
base, uniform weights P_i; initially copies of the logged SDC path):

    score_j = Σ_i P_j · P_i · P(Coll | τ_ego^i, τ_adv^j),   P(Coll) = 0.99^k,

k the first colliding sample (the two oriented boxes, every `check_every` frames = 0.5 s), 0 when they never
overlap. The chosen candidate is the argmax among the `allowed` ones (the solvable ones in the solvable mode,
every one in the vanilla mode); if no allowed candidate collides with any prior, the one passing nearest to
the prior (minimum centre distance over the sampled frames); if none is allowed, nothing is chosen (the base
scenario is kept and the caller counts it).

`variant_from_future` builds the AdversarialVariant: the adversary's logged history with the chosen future
from `current_index + 1`, heading from a moving average of the path direction (held while standing),
velocity = Δposition / 0.1 s. Pure NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.geometry import sat_overlap
from alignadv.scenario.types import DT, AdversarialVariant, Scenario, wrap_angle

CHECK_EVERY = 5
"""Frames between collision checks (CAT: every 5th future frame, 0.5 s)."""
COLLISION_DECAY = 0.99
"""P(Coll) = COLLISION_DECAY ** k for a first collision at sample k (CAT)."""
HEADING_WINDOW = 5
"""Frames of the moving average that gives the new path's heading."""


@dataclass(frozen=True)
class Choice:
    """The selection of one scenario: chosen index (or -1), the K scores, collision probabilities [K, I],
    the nearest approach [K] m, and why ("collision" / "nearest" / "none allowed")."""

    index: int
    scores: NDArray[np.float64]
    p_collision: NDArray[np.float64]
    nearest: NDArray[np.float64]
    reason: str


def _boxes(traj: NDArray[np.floating], half: tuple[float, float]) -> tuple[NDArray, ...]:
    """(x, y, cos, sin, half length, half width) of poses [..., 3] (x, y, heading)."""
    x, y, h = traj[..., 0], traj[..., 1], traj[..., 2]
    return x, y, np.cos(h), np.sin(h), np.full_like(x, half[0]), np.full_like(x, half[1])


def collision_probabilities(
    adv: NDArray[np.floating], ego: NDArray[np.floating], adv_half: tuple[float, float],
    ego_half: tuple[float, float], check_every: int = CHECK_EVERY,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """(P(Coll) [K, I], nearest approach [K, I] m) of adversary poses [K, F, 3] against ego poses [I, F, 3]
    (same frames; NaN ego poses are frames the prior does not cover and never collide)."""
    adv = np.asarray(adv, np.float64)[:, None, check_every - 1 :: check_every]  # [K, 1, S, 3]
    ego = np.asarray(ego, np.float64)[None, :, check_every - 1 :: check_every]  # [1, I, S, 3]
    s = min(adv.shape[2], ego.shape[2])
    adv, ego = np.broadcast_arrays(adv[:, :, :s], ego[:, :, :s])
    ax, ay, ac, asn, ahl, ahw = _boxes(adv, adv_half)
    ex, ey, ec, esn, ehl, ehw = _boxes(ego, ego_half)
    known = np.isfinite(ex)
    dx, dy = np.where(known, ax - ex, 1e6), np.where(known, ay - ey, 1e6)
    hit = sat_overlap(dx, dy, np.where(known, ec, 1.0), np.where(known, esn, 0.0), ehl, ehw, ac, asn, ahl, ahw)
    hit &= known
    first = np.where(hit.any(-1), np.argmax(hit, axis=-1), -1)
    p = np.where(first >= 0, COLLISION_DECAY ** np.maximum(first, 0), 0.0)
    nearest = np.where(known, np.hypot(dx, dy), np.inf).min(axis=-1)
    return p, nearest


def select(
    probs: NDArray[np.floating], p_collision: NDArray[np.floating], nearest: NDArray[np.floating],
    allowed: NDArray[np.bool_],
) -> Choice:  # fmt: skip
    """The chosen candidate (module docstring): probs [K], p_collision / nearest [K, I], allowed [K]."""
    p_col = np.asarray(p_collision, np.float64)
    prior = np.full(p_col.shape[1], 1.0 / max(p_col.shape[1], 1))
    scores = np.asarray(probs, np.float64) * (p_col @ prior)
    near = np.asarray(nearest, np.float64).min(axis=1)
    if not allowed.any():
        return Choice(-1, scores, p_col, near, "none allowed")
    masked = np.where(allowed, scores, -np.inf)
    if masked.max() > 0:
        return Choice(int(np.argmax(masked)), scores, p_col, near, "collision")
    return Choice(int(np.argmin(np.where(allowed, near, np.inf))), scores, p_col, near, "nearest")


def poses(xy: NDArray[np.floating], start_heading: float, window: int = HEADING_WINDOW) -> NDArray[np.float64]:
    """float64[F, 3] (x, y, heading) of a path [F, 2]: heading from the moving average of its direction."""
    xy = np.asarray(xy, np.float64)
    d = np.diff(np.concatenate([xy[:1], xy]), axis=0)
    kernel = np.ones(window) / window
    dx = np.convolve(np.pad(d[:, 0], (window // 2, window - 1 - window // 2), mode="edge"), kernel, "valid")
    dy = np.convolve(np.pad(d[:, 1], (window // 2, window - 1 - window // 2), mode="edge"), kernel, "valid")
    h = np.empty(len(xy))
    last = start_heading
    for t in range(len(xy)):  # hold the heading where the path stands still
        if np.hypot(dx[t], dy[t]) > 1e-3:
            last = float(np.arctan2(dy[t], dx[t]))
        h[t] = last
    return np.concatenate([xy, h[:, None]], axis=1)


def variant_from_future(
    s: Scenario, agent: int, future: NDArray[np.floating], variant_id: str, *, score: float = 0.0,
    generator_version: str = "",
) -> AdversarialVariant:  # fmt: skip
    """The AdversarialVariant of `s` whose agent `agent` drives `future` [F, 2] (scenario frame) from c + 1."""
    c = s.current_index
    prev = np.asarray(s.agents.position[agent, c], np.float64)
    xy = np.asarray(future, np.float64)
    pose = poses(np.concatenate([prev[None], xy]), float(s.agents.heading[agent, c]))[1:]
    vel = np.diff(np.concatenate([prev[None], xy]), axis=0) / DT
    return AdversarialVariant(
        id=variant_id, base_id=s.id, adversary_id=s.agents.ids[agent], start_index=c + 1,
        position=xy.astype(np.float32), heading=wrap_angle(pose[:, 2]).astype(np.float32),
        velocity=vel.astype(np.float32), score=float(score), generator_version=generator_version,
    )  # fmt: skip
