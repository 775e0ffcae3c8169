"""Policy bundles: round trip, clear errors, and (with Ray installed) a Ray-blocked process reproduces the RLModule."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from alignadv.rl.bundle import BUNDLE_FILE, PolicyBundle, PolicyBundleError, export_bundle
from alignadv.rl.networks import DeterministicActor, QNetwork

OBS = gym.spaces.Box(-np.inf, np.inf, (6,), np.float32)
ACT = gym.spaces.Box(-2.0, 2.0, (2,), np.float32)


def module_state(hiddens: list[int]) -> dict[str, torch.Tensor]:
    nets = {
        "actor": DeterministicActor(6, 2, hiddens),
        "qf": QNetwork(6, 2, hiddens),
        "qf_twin": QNetwork(6, 2, hiddens),
    }
    nets["target_actor"] = DeterministicActor(6, 2, hiddens)  # targets are in module states; bundles drop them
    return {f"{name}.{k}": v for name, net in nets.items() for k, v in net.state_dict().items()}


def test_round_trip_without_ray(tmp_path: Path) -> None:
    state = module_state([16, 16])
    path = export_bundle(
        tmp_path / "b",
        module_state=state,
        observation_space=OBS,
        action_space=ACT,
        actor_hiddens=[16, 16],
        critic_hiddens=[16, 16],
        meta={"env_steps": 7},
    )
    bundle = PolicyBundle.load(path)
    obs = np.random.default_rng(0).normal(size=(11, 6)).astype(np.float32)
    actions = bundle.act(obs)
    assert actions.shape == (11, 2) and np.abs(actions).max() <= 1.0
    q1, q2 = bundle.q(obs, actions)
    assert q1.shape == (11,) and q2.shape == (11,) and not np.allclose(q1, q2)
    expected = DeterministicActor(6, 2, [16, 16])
    expected.load_state_dict({k.removeprefix("actor."): v for k, v in state.items() if k.startswith("actor.")})
    np.testing.assert_allclose(actions, expected(torch.from_numpy(obs)).detach().numpy(), rtol=0, atol=0)
    assert bundle.meta["env_steps"] == 7 and np.isinf(bundle.observation_space.low).all()
    np.testing.assert_allclose(bundle.to_env_units(np.array([[-1.0, 1.0]])), [[-2.0, 2.0]])


def test_bad_bundles_raise_policy_bundle_error(tmp_path: Path) -> None:
    with pytest.raises(PolicyBundleError):
        PolicyBundle.load(tmp_path / "missing")
    with pytest.raises(PolicyBundleError, match="no weights"):
        export_bundle(
            tmp_path / "x",
            module_state={},
            observation_space=OBS,
            action_space=ACT,
            actor_hiddens=[4],
            critic_hiddens=[4],
        )
    path = export_bundle(
        tmp_path / "b",
        module_state=module_state([8]),
        observation_space=OBS,
        action_space=ACT,
        actor_hiddens=[8],
        critic_hiddens=[8],
    )
    doc = json.loads((path / BUNDLE_FILE).read_text())
    doc["architecture"]["actor_hiddens"] = [9]
    (path / BUNDLE_FILE).write_text(json.dumps(doc))
    with pytest.raises(PolicyBundleError, match="do not fit"):
        PolicyBundle.load(path)


BLOCKED_RAY_SCRIPT = """
import sys
sys.modules["ray"] = None  # any `import ray` now raises ImportError
import numpy as np
from alignadv.rl.bundle import PolicyBundle
bundle = PolicyBundle.load(sys.argv[1])
obs = np.load(sys.argv[2])
actions = bundle.act(obs)
q1, q2 = bundle.q(obs, actions)
ray_loaded = sys.modules.get("ray") is not None
np.savez(sys.argv[3], actions=actions, q1=q1, q2=q2, ray_loaded=np.array(ray_loaded))
"""


def test_bundle_in_a_ray_blocked_process_matches_the_rl_module(tmp_path: Path) -> None:
    from ray.rllib.core.columns import Columns
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from alignadv.rl.td3_module import TD3TorchRLModule

    module = RLModuleSpec(
        module_class=TD3TorchRLModule,
        observation_space=OBS,
        action_space=ACT,
        model_config={"actor_hiddens": [32, 32], "critic_hiddens": [32, 32]},
    ).build()
    module.make_target_networks()
    path = export_bundle(
        tmp_path / "bundle",
        module_state=module.get_state(),
        observation_space=OBS,
        action_space=ACT,
        actor_hiddens=[32, 32],
        critic_hiddens=[32, 32],
    )
    obs = np.random.default_rng(1).normal(size=(64, 6)).astype(np.float32)
    np.save(tmp_path / "obs.npy", obs)
    subprocess.run(
        [sys.executable, "-c", BLOCKED_RAY_SCRIPT, str(path), str(tmp_path / "obs.npy"), str(tmp_path / "out.npz")],
        check=True,
        capture_output=True,
        text=True,
    )
    got = np.load(tmp_path / "out.npz")
    assert not bool(got["ray_loaded"])
    with torch.no_grad():
        actions = module.forward_inference({Columns.OBS: torch.from_numpy(obs)})[Columns.ACTIONS]
        q = module.compute_q_values({Columns.OBS: torch.from_numpy(obs), Columns.ACTIONS: actions})
    np.testing.assert_allclose(got["actions"], actions.numpy(), rtol=0, atol=1e-6)
    np.testing.assert_allclose(got["q1"], q["qf_preds"].numpy(), rtol=0, atol=1e-5)
    np.testing.assert_allclose(got["q2"], q["qf_twin_preds"].numpy(), rtol=0, atol=1e-5)
