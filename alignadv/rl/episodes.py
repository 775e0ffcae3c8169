"""Flatten RLlib episode chunks (what EnvRunners return) into (s, a, r, s', d) rows for the replay buffer.

Each `SingleAgentEpisode` chunk of n env steps carries n + 1 observations (its first one is the
last one of the previous chunk of the same episode), n actions and n rewards; only its last step
can be a termination. A time-limit truncation keeps d = 0 (TD3 bootstraps through it) and its
s' is the true final observation (RLlib episodes keep it; the reset observation starts a new
episode). Duck-typed on the episode API, so this file imports neither Ray nor torch.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np


def normalise_actions(actions: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Map env-unit actions in [low, high] to the module's [-1, 1] (inverse of RLlib's unsquash)."""
    low, high = np.asarray(low, np.float32), np.asarray(high, np.float32)
    return np.clip(2.0 * (actions - low) / (high - low) - 1.0, -1.0, 1.0).astype(np.float32)


def episodes_to_transitions(
    episodes: Iterable[Any], *, env_unit_bounds: tuple[np.ndarray, np.ndarray] | None = None
) -> dict[str, np.ndarray]:
    """Rows obs/next_obs float32[n, D], actions float32[n, A], rewards float32[n], terminated bool[n].

    `env_unit_bounds=(low, high)` says the chunks' actions are in env units (the EnvRunner's random
    warm-up actions come from the env's action space) and maps them to [-1, 1]; policy actions are
    already normalised (the module's outputs, before RLlib unsquashes them for the env).
    """
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("obs", "actions", "rewards", "next_obs", "terminated")}
    for episode in episodes:
        n = len(episode)
        if n == 0:
            continue
        obs = np.asarray(episode.get_observations(), np.float32).reshape(n + 1, -1)
        terminated = np.zeros(n, bool)
        terminated[-1] = bool(episode.is_terminated)
        parts["obs"].append(obs[:-1])
        parts["next_obs"].append(obs[1:])
        parts["actions"].append(np.asarray(episode.get_actions(), np.float32).reshape(n, -1))
        parts["rewards"].append(np.asarray(episode.get_rewards(), np.float32).reshape(n))
        parts["terminated"].append(terminated)
    if not parts["rewards"]:
        return {}
    out = {k: np.concatenate(v) for k, v in parts.items()}
    if env_unit_bounds is not None:
        out["actions"] = normalise_actions(out["actions"], *env_unit_bounds)
    return out
