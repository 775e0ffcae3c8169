"""Evaluation on every scenario of a split: one deterministic episode each, summary = means of the rows, GIFs."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

from alignadv.rl.bundle import PolicyBundle, export_bundle
from alignadv.rl.env_adapter import EnvSpec
from alignadv.rl.evaluate import SUMMARY_KEYS, evaluate_policy
from alignadv.rl.networks import DeterministicActor, QNetwork
from alignadv.scenario.types import Scenario


@pytest.fixture(scope="module")
def scenarios() -> tuple[Scenario, ...]:
    return tuple(EnvSpec(split="test", synth_n=24).scenarios())


def cruise(obs: np.ndarray) -> np.ndarray:
    return np.tile(np.array([0.0, 0.3], np.float32), (len(obs), 1))


def test_one_row_per_scenario_and_the_summary_is_their_mean(scenarios: tuple[Scenario, ...]) -> None:
    report = evaluate_policy(cruise, scenarios)
    assert [r["id"] for r in report.rows] == [s.id for s in scenarios]
    assert report.summary["num_scenarios"] == len(scenarios)
    for name, key in SUMMARY_KEYS.items():
        assert report.summary[name] == pytest.approx(np.mean([r[key] for r in report.rows]))
    assert 0.0 <= report.summary["crash_rate"] <= 1.0 and 0.0 <= report.summary["rc"] <= 1.0
    assert evaluate_policy(cruise, scenarios).rows == report.rows  # deterministic


def test_standing_still_completes_nothing(scenarios: tuple[Scenario, ...]) -> None:
    brake = evaluate_policy(lambda o: np.tile(np.array([0.0, -1.0], np.float32), (len(o), 1)), scenarios)
    assert brake.summary["success_rate"] == 0.0
    assert brake.summary["rc"] < evaluate_policy(cruise, scenarios).summary["rc"]


def test_a_policy_bundle_is_evaluated_without_ray_and_draws_gifs(
    scenarios: tuple[Scenario, ...], tmp_path: Path
) -> None:
    torch.manual_seed(0)
    nets = {"actor": DeterministicActor(112, 2, [16]), "qf": QNetwork(112, 2, [16]), "qf_twin": QNetwork(112, 2, [16])}
    state = {f"{n}.{k}": v for n, net in nets.items() for k, v in net.state_dict().items()}
    box = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    obs = gym.spaces.Box(0.0, 1.0, (112,), np.float32)
    path = export_bundle(tmp_path / "b", module_state=state, observation_space=obs, action_space=box,
                         actor_hiddens=[16], critic_hiddens=[16])  # fmt: skip
    report = evaluate_policy(PolicyBundle.load(path), scenarios[:2], gif=1, gif_dir=tmp_path / "gifs")
    assert len(report.rows) == 2 and len(report.gifs) == 1
    assert Path(report.gifs[0]).read_bytes()[:3] == b"GIF"
