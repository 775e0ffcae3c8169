"""A small random-weight policy bundle for tests (no Ray, no training)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from alignadv.rl.bundle import export_bundle
from alignadv.rl.networks import DeterministicActor, QNetwork


def make_bundle(path: Path, obs_dim: int = 112, env_spec: dict[str, Any] | None = None, env_steps: int = 1234) -> Path:
    """A bundle of `obs_dim` observations whose meta records `env_spec` (default: cat preset, synth_n 24)."""
    torch.manual_seed(0)
    nets = {
        "actor": DeterministicActor(obs_dim, 2, [16]),
        "qf": QNetwork(obs_dim, 2, [16]),
        "qf_twin": QNetwork(obs_dim, 2, [16]),
    }
    state = {f"{n}.{k}": v for n, net in nets.items() for k, v in net.state_dict().items()}
    spec = (
        env_spec if env_spec is not None else {"observation": "cat", "split": "train", "synth_n": 24, "synth_seed": 0}
    )
    return export_bundle(
        path,
        module_state=state,
        observation_space=gym.spaces.Box(0.0, 1.0, (obs_dim,), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (2,), np.float32),
        actor_hiddens=[16],
        critic_hiddens=[16],
        meta={"env_spec": spec, "env_steps": env_steps},
    )
