"""The committed expert TD3 policies (results/experts/e1, e2): 100 k steps, loadable without Ray, distinct."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from alignadv.rl.bundle import PolicyBundle

EXPERTS = Path(__file__).resolve().parents[3] / "results" / "experts"


@pytest.mark.parametrize("name", ["e1", "e2"])
def test_expert_bundle_is_complete_and_final(name: str) -> None:
    curve = json.loads((EXPERTS / name / "curve.json").read_text())
    steps = [e["env_steps"] for e in curve["evals"]]
    assert steps == list(range(0, 100_001, 25_000))  # every 25 k evaluation, to 100 k (raycast dynamics)
    final = curve["evals"][-1]
    # synth-3's test split (harder again: U-turns, slip lanes, standing tight turns): RC 0.827 / 0.834 at 100 k, where
    # the synth-2 bundles reach 0.824 / 0.831 (synth-2 split: 0.876 / 0.877; synth-1: above 0.9)
    assert final["num_scenarios"] == 98 and final["rc"] > 0.8 and final["crash_rate"] < curve["evals"][0]["crash_rate"]
    bundle = PolicyBundle.load(EXPERTS / name / "bundle")
    obs = np.random.default_rng(0).uniform(0, 1, (16, 112)).astype(np.float32)
    actions = bundle.act(obs)
    q1, q2 = bundle.q(obs, actions)
    assert actions.shape == (16, 2) and np.all(np.abs(actions) <= 1.0)
    assert q1.shape == q2.shape == (16,) and np.all(np.isfinite(q1)) and np.all(np.isfinite(q2))


def test_the_two_experts_are_independent_policies() -> None:
    obs = np.random.default_rng(1).uniform(0, 1, (64, 112)).astype(np.float32)
    a1 = PolicyBundle.load(EXPERTS / "e1" / "bundle").act(obs)
    a2 = PolicyBundle.load(EXPERTS / "e2" / "bundle").act(obs)
    assert not np.allclose(a1, a2, atol=1e-3)
