"""TD3's networks and update math as plain torch (no Ray): the actor, the twin critics, the targets.

Shared by the RLlib module (`td3_module.py`), its learner (`td3_learner.py`) and the Ray-free
policy bundle (`bundle.py`), so an exported bundle rebuilds exactly the networks that were trained.
Actions are in the normalised space [-1, 1]^A throughout.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import torch
from torch import nn


def mlp(in_dim: int, hiddens: Sequence[int], out_dim: int) -> nn.Sequential:
    """ReLU MLP `in_dim -> hiddens... -> out_dim` with PyTorch's default Linear init (as CleanRL)."""
    layers: list[nn.Module] = []
    last = in_dim
    for width in hiddens:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers.append(nn.Linear(last, out_dim))
    return nn.Sequential(*layers)


class DeterministicActor(nn.Module):
    """μ_φ(s) = tanh(MLP(s)): obs float32[B, D] -> action float32[B, A] in [-1, 1]."""

    def __init__(self, obs_dim: int, act_dim: int, hiddens: Sequence[int]) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hiddens, act_dim)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.net(obs))


class QNetwork(nn.Module):
    """Q_θ(s, a) = MLP(concat(s, a)): obs [B, D], action [B, A] -> Q float32[B] (return units)."""

    def __init__(self, obs_dim: int, act_dim: int, hiddens: Sequence[int]) -> None:
        super().__init__()
        self.net = mlp(obs_dim + act_dim, hiddens, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)


def exploration_actions(mean_action: torch.Tensor, sigma: float) -> torch.Tensor:
    """a = clip(μ(s) + ε, −1, 1), ε ~ N(0, σ²): the behaviour policy while collecting data."""
    noise = torch.randn_like(mean_action) * sigma
    return (mean_action + noise).clamp(-1.0, 1.0)


def smoothed_target_actions(target_action: torch.Tensor, sigma: float, clip: float) -> torch.Tensor:
    """Target-policy smoothing: ã = clip(μ_φ'(s') + clip(ε, −c, c), −1, 1), ε ~ N(0, σ²). [B, A]."""
    noise = (torch.randn_like(target_action) * sigma).clamp(-clip, clip)
    return (target_action + noise).clamp(-1.0, 1.0)


def clipped_double_q_target(
    reward: torch.Tensor,
    terminated: torch.Tensor,
    q1_next: torch.Tensor,
    q2_next: torch.Tensor,
    gamma: float,
) -> torch.Tensor:
    """y = r + γ (1 − d) min(Q_θ1'(s', ã), Q_θ2'(s', ã)); all float32[B]. Truncation is not d."""
    return reward + gamma * (1.0 - terminated.float()) * torch.minimum(q1_next, q2_next)


@torch.no_grad()
def polyak_update(main: nn.Module, target: nn.Module, tau: float) -> None:
    """θ' ← τ θ + (1 − τ) θ' in place, for every parameter pair of `main` and `target`.

    Same math as `ray.rllib.core.learner.utils.update_target_network`, done in place instead of
    building and loading a new state dict at every update.
    """
    for src, tgt in zip(main.parameters(), target.parameters(), strict=True):
        tgt.lerp_(src, tau)


def set_requires_grad(params: Iterable[nn.Parameter], flag: bool) -> None:
    """Freeze (False) or unfreeze (True) parameters, e.g. the critics during the actor loss."""
    for p in params:
        p.requires_grad_(flag)
