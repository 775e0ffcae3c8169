"""Stand-in adversarial candidates: perturbed copies of the adversary candidate's logged future.

Until the generator issue lands, benchmarks and tests need K candidate trajectories per scenario;
these are the logged future of `alignadv.scenario.stats.adversary_candidate` time-shifted (the
agent runs ahead of / behind its log), laterally offset (perpendicular to its heading) and
speed-scaled (the path is traversed faster / slower), deterministic for a (scenario, K, seed).
Candidate 0 is always the unperturbed log. This module only builds AdversarialVariants.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.stats import adversary_candidate
from alignadv.scenario.types import AdversarialVariant, Scenario, wrap_angle

F32 = np.float32


def perturbed_candidates(s: Scenario, k: int = 32, seed: int = 0) -> list[AdversarialVariant | None]:
    """K variants of `s` (None everywhere when it has no adversary candidate)."""
    idx = adversary_candidate(s)
    if idx is None:
        return [None] * k
    a, start = s.agents, s.current_index + 1
    valid = a.valid[idx, start:]
    frames = int(np.flatnonzero(valid)[-1]) + 1 if valid.any() else 0
    if frames < 2:
        return [None] * k
    pos = a.position[idx, start : start + frames].astype(np.float64)
    ok = valid[:frames]
    t = np.arange(frames, dtype=np.float64)
    good = np.flatnonzero(ok)
    pos = np.stack([np.interp(t, good, pos[good, 0]), np.interp(t, good, pos[good, 1])], axis=1)
    rng = np.random.default_rng([seed, k, int.from_bytes(s.id.encode()[:8].ljust(8, b"\0"), "little")])
    out: list[AdversarialVariant | None] = []
    for j in range(k):
        shift, offset, scale = (
            (0.0, 0.0, 1.0) if j == 0 else (rng.uniform(-15, 15), rng.uniform(-3, 3), rng.uniform(0.6, 1.5))
        )
        out.append(_variant(s, idx, start, pos, shift, offset, scale, j))
    return out


def _variant(
    s: Scenario, idx: int, start: int, pos: np.ndarray, shift: float, offset: float, scale: float, j: int
) -> AdversarialVariant:
    """One perturbed trajectory: frames resampled at (f · scale + shift), then offset sideways by `offset` m."""
    n = len(pos)
    src = np.clip(np.arange(n) * scale + shift, 0, n - 1)
    xy = np.stack([np.interp(src, np.arange(n), pos[:, 0]), np.interp(src, np.arange(n), pos[:, 1])], axis=1)
    prev = np.concatenate([[s.agents.position[idx, start - 1]], xy[:-1]])
    d = xy - prev
    moving = np.hypot(d[:, 0], d[:, 1]) > 1e-3
    yaw = np.where(moving, np.arctan2(d[:, 1], d[:, 0]), np.nan)
    yaw[0] = yaw[0] if moving[0] else float(s.agents.heading[idx, start - 1])
    for f in range(1, n):  # hold the heading while standing (build time, K x F small)
        if not moving[f]:
            yaw[f] = yaw[f - 1]
    xy = xy + offset * np.stack([-np.sin(yaw), np.cos(yaw)], axis=1)
    vel = np.gradient(xy, axis=0) / 0.1
    return AdversarialVariant(
        id=f"{s.id}.cand{j:02d}",
        base_id=s.id,
        adversary_id=s.agents.ids[idx],
        start_index=start,
        position=xy.astype(F32),
        heading=wrap_angle(yaw).astype(F32),
        velocity=vel.astype(F32),
        score=0.0,
    )
