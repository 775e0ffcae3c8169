"""TD3 hyperparameters with the paper's defaults (CAT's TD3 setup, paper §5 "Implementation details").

The paper trains its driving policy with TD3 "following the setup in CAT"; these are CAT's values
(see `shared/reference/ANCHORS.md`). This module is plain data: no Ray, no torch. The RLlib
algorithm (`alignadv.rl.td3.TD3Config.from_hyperparams`) and the plain-PyTorch reference
(`benchmarks/td3_reference.py`) both read their numbers from here or mirror them.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class TD3Hyperparams:
    """TD3 (Fujimoto et al. 2018) as CAT configures it. Symbols as in the TD3 paper.

    Actions live in the module's normalised space [-1, 1]^A (RLlib unsquashes them to the env's
    bounds); all noise scales below are in those normalised units.
    """

    actor_hiddens: tuple[int, ...] = (256, 256)
    """Deterministic actor μ_φ(s): MLP hidden sizes (ReLU), tanh output."""
    critic_hiddens: tuple[int, ...] = (256, 256)
    """Each twin critic Q_θ1, Q_θ2(s, a): MLP hidden sizes (ReLU) on concat(s, a)."""
    actor_lr: float = 3e-4
    """Adam learning rate of the actor (α_φ)."""
    critic_lr: float = 3e-4
    """Adam learning rate of both critics (α_θ)."""
    gamma: float = 0.99
    """Discount γ."""
    tau: float = 0.005
    """Polyak rate τ of the target networks: θ' ← τ θ + (1 − τ) θ'."""
    target_noise: float = 0.2
    """Target-policy smoothing noise σ̃: ã = clip(μ_φ'(s') + clip(ε, −c, c), −1, 1), ε ~ N(0, σ̃²)."""
    target_noise_clip: float = 0.5
    """Clip c of the target-policy smoothing noise."""
    policy_delay: int = 2
    """d: the actor and all target networks are updated once every d critic updates."""
    exploration_noise: float = 0.1
    """σ of the Gaussian exploration noise added to μ_φ(s) while collecting data."""
    batch_size: int = 256
    """N: transitions per gradient update."""
    warmup_steps: int = 10_000
    """Env steps of uniformly random actions before the first update (CAT's 10 k warm-up)."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity, transitions."""
    updates_per_step: float = 1.0
    """Gradient updates per collected env step (update-to-data ratio; 1 as in CAT/TD3)."""
    eval_every_steps: int = 25_000
    """Evaluate the deterministic policy every this many env steps (paper: every 25 k)."""
    total_steps: int = 1_000_000
    """CAT trains for 1e6 env steps."""
    seed: int = 0
    """Seeds the env runners, torch, and the replay sampler."""
    extra: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    """Free-form notes that travel with the config (e.g. why a value was changed); not used by code."""

    def replace(self, **changes: Any) -> TD3Hyperparams:
        """A copy with some fields changed (the dataclass is frozen)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able dict (for checkpoints, MLflow params, bundles)."""
        out = dataclasses.asdict(self)
        out["actor_hiddens"] = list(self.actor_hiddens)
        out["critic_hiddens"] = list(self.critic_hiddens)
        return out


PENDULUM_HYPERPARAMS = TD3Hyperparams(
    warmup_steps=1_000,
    buffer_size=100_000,
    eval_every_steps=2_000,
    total_steps=30_000,
    extra={"why": "Pendulum-v1 check: 30 k steps total, so the 10 k random warm-up is cut to 1 k"},
)
"""The Pendulum-v1 correctness check: CAT's values except a 1 k warm-up (30 k steps in all)."""
