"""TD3's RLModule: output shapes, action bounds, inference-only form, target networks, RLlib APIs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.apis import InferenceOnlyAPI, QNetAPI, TargetNetworkAPI
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from alignadv.rl.td3_module import QF_TWIN_TARGET_NEXT, TD3TorchRLModule

OBS = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
ACT = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)
MODEL = {"actor_hiddens": [32, 32], "critic_hiddens": [32, 32], "exploration_noise": 0.1}


def build(inference_only: bool = False) -> TD3TorchRLModule:
    spec = RLModuleSpec(
        module_class=TD3TorchRLModule,
        observation_space=OBS,
        action_space=ACT,
        model_config=MODEL,
        inference_only=inference_only,
    )
    return spec.build()


def test_implements_rllib_apis_and_shapes() -> None:
    module = build()
    assert isinstance(module, TargetNetworkAPI | QNetAPI | InferenceOnlyAPI)
    assert all(isinstance(module, api) for api in (TargetNetworkAPI, QNetAPI, InferenceOnlyAPI))
    module.make_target_networks()
    obs = torch.randn(9, 6) * 10
    act = module.forward_inference({Columns.OBS: obs})[Columns.ACTIONS]
    assert act.shape == (9, 2) and act.abs().max() <= 1.0 and not act.requires_grad  # EnvRunner path: no autograd
    explore = module.forward_exploration({Columns.OBS: obs}, t=0)[Columns.ACTIONS]
    assert explore.shape == (9, 2) and explore.abs().max() <= 1.0 and not torch.equal(explore, act)
    batch = {Columns.OBS: obs, Columns.ACTIONS: act, Columns.NEXT_OBS: obs}
    out = module.forward_train(batch)
    assert {k: tuple(v.shape) for k, v in out.items()} == {
        "qf_preds": (9,),
        "qf_twin_preds": (9,),
        "q_target_next": (9,),
        QF_TWIN_TARGET_NEXT: (9,),
    }
    assert not out["q_target_next"].requires_grad and out["qf_preds"].requires_grad


def test_targets_start_as_copies_and_are_not_trainable() -> None:
    module = build()
    module.make_target_networks()
    pairs = module.get_target_network_pairs()
    assert len(pairs) == 3
    for main, target in pairs:
        for p, t in zip(main.parameters(), target.parameters(), strict=True):
            assert torch.equal(p, t) and not t.requires_grad and p.data_ptr() != t.data_ptr()


def test_inference_only_module_holds_just_the_actor() -> None:
    full, small = build(), build(inference_only=True)
    full.make_target_networks()
    assert not hasattr(small, "qf") and not hasattr(small, "qf_twin")
    weights = full.get_state(inference_only=True)
    assert weights and all(k.startswith("actor.") for k in weights)
    small.set_state(weights)
    obs = torch.randn(4, 6)
    torch.testing.assert_close(
        small.forward_inference({Columns.OBS: obs})[Columns.ACTIONS],
        full.forward_inference({Columns.OBS: obs})[Columns.ACTIONS],
    )
