"""TD3's learner: delayed actor step, critics untouched by the actor loss, Polyak targets, config checks."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch

from alignadv.rl.td3 import TD3Config
from alignadv.rl.td3_learner import TD3TorchLearner

OBS = gym.spaces.Box(-np.inf, np.inf, (5,), np.float32)
ACT = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
B = 32


def make_learner(policy_delay: int = 2) -> TD3TorchLearner:
    config = TD3Config().training(
        actor_hiddens=[32, 32],
        critic_hiddens=[32, 32],
        train_batch_size_per_learner=B,
        policy_delay=policy_delay,
        tau=0.1,
    )
    return config.build_learner(spaces={DEFAULT_MODULE_ID: (OBS, ACT)})


def batch(n: int, seed: int = 0) -> MultiAgentBatch:
    rng = np.random.default_rng(seed)
    data = {
        Columns.OBS: rng.normal(size=(n, 5)).astype(np.float32),
        Columns.ACTIONS: rng.uniform(-1, 1, (n, 2)).astype(np.float32),
        Columns.REWARDS: rng.normal(size=n).astype(np.float32),
        Columns.NEXT_OBS: rng.normal(size=(n, 5)).astype(np.float32),
        Columns.TERMINATEDS: rng.random(n) < 0.1,
    }
    return MultiAgentBatch({DEFAULT_MODULE_ID: SampleBatch(data)}, env_steps=n)


def params(net: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in net.parameters()]


def update(learner: TD3TorchLearner, n_minibatches: int) -> None:
    learner.update(batch=batch(n_minibatches * B), minibatch_size=B, num_epochs=1, timesteps={})


def test_actor_loss_gradient_reaches_only_the_actor() -> None:
    module = make_learner().module[DEFAULT_MODULE_ID]
    obs = torch.randn(B, 5)
    TD3TorchLearner.actor_loss(module, obs).backward()
    assert all(p.grad is None for p in module.qf.parameters())
    assert all(p.grad is not None for p in module.actor.parameters())
    assert all(p.requires_grad for p in module.qf.parameters())  # unfrozen again


def test_actor_and_targets_update_every_second_step_and_critics_match_a_critic_only_run() -> None:
    with_actor, critic_only = make_learner(policy_delay=2), make_learner(policy_delay=10**6)
    critic_only.module[DEFAULT_MODULE_ID].set_state(with_actor.module[DEFAULT_MODULE_ID].get_state())
    m = with_actor.module[DEFAULT_MODULE_ID]
    actor0, target_qf0 = params(m.actor), params(m.target_qf)

    torch.manual_seed(0)
    update(with_actor, 1)
    assert with_actor.num_critic_updates[DEFAULT_MODULE_ID] == 1
    assert all(torch.equal(a, b) for a, b in zip(actor0, params(m.actor), strict=True))  # delayed
    assert all(torch.equal(a, b) for a, b in zip(target_qf0, params(m.target_qf), strict=True))
    torch.manual_seed(1)
    update(with_actor, 1)
    assert not all(torch.equal(a, b) for a, b in zip(actor0, params(m.actor), strict=True))
    for t0, p, t in zip(target_qf0, m.qf.parameters(), m.target_qf.parameters(), strict=True):
        torch.testing.assert_close(t, 0.1 * p + 0.9 * t0)  # θ' ← τθ + (1 − τ)θ', τ = 0.1

    c = critic_only.module[DEFAULT_MODULE_ID]
    for seed in (0, 1):  # same minibatches, same smoothing noise, no actor loss at all
        torch.manual_seed(seed)
        update(critic_only, 1)
    for a, b in zip(m.qf.parameters(), c.qf.parameters(), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert all(torch.equal(a, b) for a, b in zip(actor0, params(c.actor), strict=True))


def test_many_minibatches_in_one_call_count_each_update() -> None:
    learner = make_learner()
    update(learner, 6)
    assert learner.num_critic_updates[DEFAULT_MODULE_ID] == 6
    state = learner.get_state()
    fresh = make_learner()
    fresh.set_state(copy.deepcopy(state))
    assert fresh.num_critic_updates[DEFAULT_MODULE_ID] == 6


def test_config_refuses_a_sac_module_or_bad_settings() -> None:
    from ray.rllib.algorithms.sac.torch.default_sac_torch_rl_module import DefaultSACTorchRLModule
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    base = TD3Config().environment("Pendulum-v1")
    base.validate()
    with pytest.raises(ValueError, match="TD3TorchRLModule"):
        copy.deepcopy(base).rl_module(rl_module_spec=RLModuleSpec(module_class=DefaultSACTorchRLModule)).validate()
    with pytest.raises(ValueError, match="n_step"):
        copy.deepcopy(base).training(n_step=3).validate()
    with pytest.raises(ValueError, match="normalize_actions"):
        copy.deepcopy(base).environment(normalize_actions=False).validate()
