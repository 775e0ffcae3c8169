"""TD3's RLModule (RLlib new API stack): deterministic tanh actor, twin critics, target networks.

Implements RLlib's `TargetNetworkAPI` (target actor + target twin critics, synced by the learner),
`QNetAPI` (batched Q-values) and `InferenceOnlyAPI` (EnvRunners hold only the actor). The
networks are the plain torch modules of `alignadv.rl.networks`, so `bundle.py` can rebuild them
without Ray. The model config carries the noise scales (set by `TD3Config`):

- `_forward_inference`: a = μ_φ(s) (deterministic evaluation policy);
- `_forward_exploration`: a = clip(μ_φ(s) + N(0, σ²), −1, 1), σ = `exploration_noise`;
- `_forward_train`: Q_θ1(s, a), Q_θ2(s, a) of the replayed actions and both target critics at
  the smoothed target action at s' (no gradient); the learner forms y and the losses.

Actions are normalised to [-1, 1]^A; RLlib's module-to-env connector unsquashes them to the env's
bounds. This module never samples random warm-up actions (the EnvRunner does, see `td3.py`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.algorithms.sac.sac_learner import QF_PREDS, QF_TARGET_NEXT, QF_TWIN_PREDS
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.utils import make_target_network
from ray.rllib.core.rl_module.apis import InferenceOnlyAPI, QNetAPI, TargetNetworkAPI
from ray.rllib.core.rl_module.torch.torch_rl_module import TorchRLModule

from alignadv.rl.networks import DeterministicActor, QNetwork, exploration_actions, smoothed_target_actions

QF_TWIN_TARGET_NEXT = "q_twin_target_next"
"""fwd_out key of Q_θ2'(s', ã) (RLlib's SAC keys name the others)."""

DEFAULT_MODEL_CONFIG: dict[str, Any] = {
    "actor_hiddens": [256, 256],
    "critic_hiddens": [256, 256],
    "exploration_noise": 0.1,
    "target_noise": 0.2,
    "target_noise_clip": 0.5,
}
"""Keys this module reads from `model_config`; `TD3Config` fills them from `TD3Hyperparams`."""


def flat_dim(space: gym.Space) -> int:
    """Size of a flat Box space (the only observation/action spaces TD3 supports here)."""
    if not isinstance(space, gym.spaces.Box):
        raise TypeError(f"TD3 needs Box observation and action spaces, got {space}")
    return int(np.prod(space.shape))


class TD3TorchRLModule(TorchRLModule, InferenceOnlyAPI, TargetNetworkAPI, QNetAPI):
    """Actor μ_φ, twin critics Q_θ1 (`qf`), Q_θ2 (`qf_twin`) and their targets (learner only)."""

    framework: str = "torch"

    def setup(self) -> None:
        cfg = {**DEFAULT_MODEL_CONFIG, **(self.model_config or {})}
        self.obs_dim = flat_dim(self.observation_space)
        self.act_dim = flat_dim(self.action_space)
        self.exploration_noise = float(cfg["exploration_noise"])
        self.target_noise = float(cfg["target_noise"])
        self.target_noise_clip = float(cfg["target_noise_clip"])
        self.actor = DeterministicActor(self.obs_dim, self.act_dim, cfg["actor_hiddens"])
        if not self.inference_only:
            self.qf = QNetwork(self.obs_dim, self.act_dim, cfg["critic_hiddens"])
            self.qf_twin = QNetwork(self.obs_dim, self.act_dim, cfg["critic_hiddens"])

    # --- TargetNetworkAPI -------------------------------------------------------------------
    def make_target_networks(self) -> None:
        self.target_actor = make_target_network(self.actor)
        self.target_qf = make_target_network(self.qf)
        self.target_qf_twin = make_target_network(self.qf_twin)

    def get_target_network_pairs(self) -> list[tuple[torch.nn.Module, torch.nn.Module]]:
        return [(self.actor, self.target_actor), (self.qf, self.target_qf), (self.qf_twin, self.target_qf_twin)]

    @torch.no_grad()
    def forward_target(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        """Q_θ1'(s', ã) and Q_θ2'(s', ã), float32[B] each, at the smoothed target action ã."""
        next_obs = self.flat_obs(batch[Columns.NEXT_OBS])
        next_action = smoothed_target_actions(self.target_actor(next_obs), self.target_noise, self.target_noise_clip)
        return {
            QF_TARGET_NEXT: self.target_qf(next_obs, next_action),
            QF_TWIN_TARGET_NEXT: self.target_qf_twin(next_obs, next_action),
        }

    # --- InferenceOnlyAPI -------------------------------------------------------------------
    def get_non_inference_attributes(self) -> list[str]:
        return ["qf", "qf_twin", "target_actor", "target_qf", "target_qf_twin"]

    # --- QNetAPI ----------------------------------------------------------------------------
    def compute_q_values(self, batch: dict[str, Any]) -> dict[str, torch.Tensor]:
        """Twin Q-values of (obs, actions): {QF_PREDS: Q_θ1 [B], QF_TWIN_PREDS: Q_θ2 [B]}."""
        obs, action = self.flat_obs(batch[Columns.OBS]), batch[Columns.ACTIONS]
        return {QF_PREDS: self.qf(obs, action), QF_TWIN_PREDS: self.qf_twin(obs, action)}

    # --- forward passes ---------------------------------------------------------------------
    @torch.no_grad()
    def _forward_inference(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        return {Columns.ACTIONS: self.actor(self.flat_obs(batch[Columns.OBS]))}

    @torch.no_grad()
    def _forward_exploration(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        mean_action = self.actor(self.flat_obs(batch[Columns.OBS]))
        return {Columns.ACTIONS: exploration_actions(mean_action, self.exploration_noise)}

    def _forward_train(self, batch: dict[str, Any], **kwargs: Any) -> dict[str, Any]:
        return self.compute_q_values(batch) | self.forward_target(batch)

    def flat_obs(self, obs: torch.Tensor) -> torch.Tensor:
        """obs [B, ...] -> float32[B, D]."""
        return obs.reshape(obs.shape[0], self.obs_dim).float()
