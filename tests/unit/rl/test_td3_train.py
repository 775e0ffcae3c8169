"""End to end on Pendulum-v1 (~2 k env steps): TD3 trains through RLlib, checkpoints, and a run that is
interrupted and resumed ends at the same step and update counts as an uninterrupted one; the checkpoint
rebuilds a TD3 (not a SAC) and exports a bundle that acts like the trained module."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import ray
import torch

from alignadv.rl.bundle import PolicyBundle
from alignadv.rl.config import TD3Hyperparams
from alignadv.rl.td3 import REPLAY_FILE, TD3, TD3Config
from alignadv.rl.td3_learner import TD3TorchLearner
from alignadv.rl.train import build_or_resume, checkpoint_dirs, init_ray, train

TOTAL, WARMUP = 2_000, 500
SMALL = TD3Hyperparams(
    actor_hiddens=(64, 64), critic_hiddens=(64, 64), batch_size=64, warmup_steps=WARMUP, buffer_size=10_000, seed=3
)


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    init_ray(num_cpus=2)
    yield
    ray.shutdown()


def config() -> TD3Config:
    return (
        TD3Config.from_hyperparams(SMALL)
        .environment("Pendulum-v1")
        .env_runners(num_env_runners=0, rollout_fragment_length=50)
        .reporting(min_sample_timesteps_per_iteration=500)
    )


def updates(algo: TD3) -> int:
    return algo.learner_group._learner.num_critic_updates["default_policy"]


def test_interrupted_and_resumed_run_reaches_the_same_counts(local_ray: None, tmp_path: Path) -> None:
    """One Ray start for all end-to-end checks (the suite runs under pytest-xdist on 2 cores)."""
    straight = config().build_algo()
    train(straight, total_env_steps=TOTAL)
    expected = (straight.env_steps, updates(straight), straight.replay.num_added)
    assert expected == (TOTAL, TOTAL - WARMUP, TOTAL)
    straight.stop()

    run_dir = tmp_path / "run"
    first = build_or_resume(config(), run_dir)
    train(first, total_env_steps=1_000, run_dir=run_dir, checkpoint_every_steps=1_000)
    first.train()  # work after the last checkpoint, lost with the "crash" below
    assert first.env_steps == 1_500
    first.stop()
    (saved,) = checkpoint_dirs(run_dir)
    assert (saved / REPLAY_FILE).exists()

    resumed = build_or_resume(config(), run_dir)
    assert (resumed.env_steps, len(resumed.replay), updates(resumed)) == (1_000, 1_000, 1_000 - WARMUP)
    train(resumed, total_env_steps=TOTAL, run_dir=run_dir, checkpoint_every_steps=1_000, policy_every_steps=500,
          policy_meta={"run": "test"})  # fmt: skip
    assert (resumed.env_steps, updates(resumed), resumed.replay.num_added) == expected
    assert [p.name for p in checkpoint_dirs(run_dir)] == ["step_0000001000", "step_0000002000"]
    series = sorted((run_dir / "policies").iterdir())  # the dense policy series (issue 16's offline data)
    assert [p.name for p in series] == ["step_00001500", "step_00002000"]
    first_meta = PolicyBundle.load(series[0]).meta
    assert first_meta["env_steps"] == 1_500 and first_meta["run"] == "test"

    resumed.stop()

    # Algorithm.from_checkpoint rebuilds TD3 (not SAC) from the pickled class, with its buffer.
    restored = TD3.from_checkpoint(checkpoint_dirs(run_dir)[-1])
    assert type(restored) is TD3 and type(restored.learner_group._learner) is TD3TorchLearner
    assert (restored.env_steps, len(restored.replay), updates(restored)) == (TOTAL, TOTAL, TOTAL - WARMUP)
    bundle = PolicyBundle.load(restored.export_policy_bundle(tmp_path / "bundle"))
    assert bundle.meta["env_steps"] == TOTAL and bundle.action_space.shape == (1,)
    obs = np.random.default_rng(0).normal(size=(8, 3)).astype(np.float32)
    module = restored.get_module()
    with torch.no_grad():
        expected = module.forward_inference({"obs": torch.from_numpy(obs)})["actions"].numpy()
    np.testing.assert_allclose(bundle.act(obs), expected, atol=1e-6)
    restored.stop()
