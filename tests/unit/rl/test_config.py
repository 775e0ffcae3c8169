"""TD3Hyperparams: CAT's values are the defaults, the dataclass is frozen, `import alignadv` pulls in no Ray."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from alignadv.rl.config import PENDULUM_HYPERPARAMS, TD3Hyperparams


def test_defaults_are_cats_td3_setup() -> None:
    hp = TD3Hyperparams()
    assert hp.actor_hiddens == (256, 256) and hp.critic_hiddens == (256, 256)
    assert (hp.actor_lr, hp.critic_lr, hp.gamma, hp.tau) == (3e-4, 3e-4, 0.99, 0.005)
    assert (hp.target_noise, hp.target_noise_clip, hp.policy_delay, hp.exploration_noise) == (0.2, 0.5, 2, 0.1)
    assert (hp.batch_size, hp.warmup_steps, hp.buffer_size, hp.eval_every_steps) == (256, 10_000, 1_000_000, 25_000)


def test_frozen_and_replace() -> None:
    hp = TD3Hyperparams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        hp.gamma = 0.5  # type: ignore[misc]
    assert hp.replace(seed=3).seed == 3 and hp.seed == 0
    assert hp.to_dict()["actor_hiddens"] == [256, 256]


def test_pendulum_check_changes_only_the_warmup_budget() -> None:
    changed = {
        f.name
        for f in dataclasses.fields(TD3Hyperparams)
        if getattr(PENDULUM_HYPERPARAMS, f.name) != getattr(TD3Hyperparams(), f.name)
    }
    assert changed == {"warmup_steps", "buffer_size", "eval_every_steps", "total_steps", "extra"}


def test_importing_alignadv_and_the_ray_free_parts_does_not_import_ray() -> None:
    code = (
        "import sys; import alignadv, alignadv.rl, alignadv.rl.config, alignadv.rl.replay, alignadv.rl.episodes, "
        "alignadv.rl.bundle, alignadv.rl.networks; print('ray' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
