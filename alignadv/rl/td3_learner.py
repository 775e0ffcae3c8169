"""TD3's TorchLearner: clipped double-Q critic loss, delayed actor loss and delayed target updates.

Derives from RLlib's `DQNTorchLearner` (through `DQNLearner` it builds the module's target
networks, also for added modules, and requires `QNetAPI` + `TargetNetworkAPI`). What differs from
DQN/SAC, and why:

- Losses (TD3 paper, Alg. 1): y = r + γ(1 − d) min_i Q_θi'(s', ã) with smoothed ã;
  L_critic = MSE(Q_θ1, y) + MSE(Q_θ2, y); every `policy_delay`-th update also
  L_actor = −mean Q_θ1(s, μ_φ(s)), computed with the critics' parameters frozen so that its
  gradient reaches only φ (else it would leak into θ1).
- One backward pass of L_critic + L_actor: the two losses share no parameters.
- Targets are Polyak-updated right after each delayed actor step, per minibatch. DQN's hook syncs
  targets once per `update()` call; TD3's `training_step` sends many minibatches per call (one
  call per env-sampling round, for throughput), so that hook is bypassed here.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

import torch
import torch.nn.functional as F
from ray.rllib.algorithms.dqn.dqn_learner import DQNLearner
from ray.rllib.algorithms.dqn.torch.dqn_torch_learner import DQNTorchLearner
from ray.rllib.algorithms.sac.sac_learner import QF_PREDS, QF_TARGET_NEXT, QF_TWIN_PREDS
from ray.rllib.core.columns import Columns
from ray.rllib.core.learner.learner import POLICY_LOSS_KEY
from ray.rllib.utils.metrics import ALL_MODULES
from ray.rllib.utils.typing import ModuleID, ParamDict

from alignadv.rl.networks import clipped_double_q_target, polyak_update, set_requires_grad
from alignadv.rl.td3_module import QF_TWIN_TARGET_NEXT

CRITIC_LOSS_KEY = "critic_loss"
NUM_CRITIC_UPDATES_KEY = "num_critic_updates"
NUM_ACTOR_UPDATES_KEY = "num_actor_updates"


class TD3TorchLearner(DQNTorchLearner):
    """Learner for `TD3TorchRLModule`; reads γ, τ, lrs and `policy_delay` from `TD3Config`."""

    def build(self) -> None:
        super().build()
        self.num_critic_updates: dict[ModuleID, int] = defaultdict(int)
        """Critic updates so far per module (checkpointed: it fixes the phase of the delay)."""
        self._actor_stepped: set[ModuleID] = set()

    def configure_optimizers_for_module(self, module_id: ModuleID, config: Any = None) -> None:
        """Adam for both critics together (as CleanRL) and Adam for the actor."""
        module = self._module[module_id].unwrapped()
        critic_params = self.get_parameters(module.qf) + self.get_parameters(module.qf_twin)
        self.register_optimizer(
            module_id=module_id,
            optimizer_name="critic",
            optimizer=torch.optim.Adam(critic_params),
            params=critic_params,
            lr_or_lr_schedule=config.critic_lr,
        )
        actor_params = self.get_parameters(module.actor)
        self.register_optimizer(
            module_id=module_id,
            optimizer_name="actor",
            optimizer=torch.optim.Adam(actor_params),
            params=actor_params,
            lr_or_lr_schedule=config.actor_lr,
        )

    def compute_loss_for_module(
        self, *, module_id: ModuleID, config: Any, batch: dict[str, Any], fwd_out: dict[str, Any]
    ) -> torch.Tensor:
        y = clipped_double_q_target(
            batch[Columns.REWARDS],
            batch[Columns.TERMINATEDS],
            fwd_out[QF_TARGET_NEXT],
            fwd_out[QF_TWIN_TARGET_NEXT],
            config.gamma,
        ).detach()
        q1, q2 = fwd_out[QF_PREDS], fwd_out[QF_TWIN_PREDS]
        critic_loss = F.mse_loss(q1, y) + F.mse_loss(q2, y)
        self.num_critic_updates[module_id] += 1
        stats = {CRITIC_LOSS_KEY: critic_loss, "q1_mean": q1.mean(), "target_mean": y.mean()}
        total = critic_loss
        if self.num_critic_updates[module_id] % config.policy_delay == 0:
            actor_loss = self.actor_loss(self._module[module_id].unwrapped(), batch[Columns.OBS])
            stats[POLICY_LOSS_KEY] = actor_loss
            total = critic_loss + actor_loss
            self._actor_stepped.add(module_id)
        self.metrics.log_dict({k: v.detach() for k, v in stats.items()}, key=module_id, window=1)
        return total

    @staticmethod
    def actor_loss(module: Any, obs: torch.Tensor) -> torch.Tensor:
        """L_actor = −mean Q_θ1(s, μ_φ(s)), with θ1 frozen while the graph is built."""
        critic = list(module.qf.parameters())
        set_requires_grad(critic, False)
        try:
            flat = module.flat_obs(obs)
            return -module.qf(flat, module.actor(flat)).mean()
        finally:
            set_requires_grad(critic, True)

    def compute_gradients(self, loss_per_module: dict[ModuleID, torch.Tensor], **kwargs: Any) -> ParamDict:
        """One backward pass; returns only the gradients that exist (the actor's on delayed steps)."""
        for optim in self._optimizer_parameters:
            optim.zero_grad(set_to_none=True)
        total = sum(loss for mid, loss in loss_per_module.items() if mid != ALL_MODULES)
        if not isinstance(total, torch.Tensor):
            return {}
        total.backward()
        return {pid: p.grad for pid, p in self._params.items() if p.grad is not None}

    def apply_gradients(self, gradients_dict: ParamDict) -> None:
        """Adam steps, then θ' ← τθ + (1 − τ)θ' for all targets of modules whose actor just stepped."""
        super().apply_gradients(gradients_dict)
        for module_id in self._actor_stepped:
            module = self._module[module_id].unwrapped()
            tau = self.config.get_config_for_module(module_id).tau
            for main_net, target_net in module.get_target_network_pairs():
                polyak_update(main_net, target_net, tau)
        self._actor_stepped.clear()

    def after_gradient_based_update(self, *, timesteps: dict[str, Any]) -> None:
        # Skip DQNLearner's once-per-call target sync (targets were updated per minibatch above);
        # keep TorchLearner's/Learner's hooks (lr schedules, metrics).
        super(DQNLearner, self).after_gradient_based_update(timesteps=timesteps)
        for module_id, n in self.num_critic_updates.items():
            self.metrics.log_value((module_id, NUM_CRITIC_UPDATES_KEY), n, reduce="max")  # a counter

    def get_state(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        state = super().get_state(*args, **kwargs)
        state[NUM_CRITIC_UPDATES_KEY] = dict(self.num_critic_updates)
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        super().set_state(state)
        if NUM_CRITIC_UPDATES_KEY in state:
            self.num_critic_updates = defaultdict(int, state[NUM_CRITIC_UPDATES_KEY])
