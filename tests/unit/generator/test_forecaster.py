"""The forecaster's pieces: features in the agent's frame, the exact mixture density, NMS, metrics, baselines,
and a short resumable pretraining run."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from alignadv.generator.baselines import constant_velocity, lane_following
from alignadv.generator.config import FeatureConfig, ModelConfig, NMSConfig, TrainConfig
from alignadv.generator.features import candidates, extract, training_features
from alignadv.generator.metrics import summary
from alignadv.generator.model import Forecaster, as_tensors, laplace_log_density, log_prob
from alignadv.generator.nms import radius, select
from alignadv.generator.train import BEST, CHECKPOINT, load_model, pretrain
from alignadv.scenario.types import AgentType
from tests.unit.scenario.builders import AgentSpec, make_scenario

CFG = FeatureConfig()
SMALL = ModelConfig(d_model=32, heads=2, encoder_layers=1, decoder_layers=1, raw_modes=8, k=4)


@pytest.fixture(scope="module")
def scene():  # type: ignore[no-untyped-def]
    """An eastbound car 25 m ahead of the SDC at 9 m/s and a westbound one in the opposite lane."""
    return make_scenario(
        [AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0)), AgentSpec(AgentType.VEHICLE, (60.0, -3.5), (-8.0, 0.0))]
    )


def test_features_are_in_the_agents_frame(scene) -> None:  # type: ignore[no-untyped-def]
    rows = candidates(scene, CFG, need_future=True)
    assert rows.tolist() == [1, 2]  # the two non-SDC vehicles, never the SDC
    f = extract(scene, rows, CFG)
    np.testing.assert_allclose(f.agent[:, -1, :4], [[0, 0, 1, 0]] * 2, atol=1e-6)  # at its origin, heading +x
    np.testing.assert_allclose(f.agent[0, -1, 4:6], [0.9, 0.0], atol=1e-6)  # 9 m/s along its own x, / 10
    # the lead car: the SDC comes first among its neighbours, 25 m behind it
    assert f.neighbour_type[0, 0] == 4 and f.neighbour_mask[0, 0]
    np.testing.assert_allclose(f.neighbours[0, 0, -1, :2] * CFG.scale, [-25.0, 0.0], atol=1e-4)
    # the westbound car (heading pi; the SDC 60.1 m away is out of range): the lead car is 35 m ahead of it,
    # 3.5 m to its right
    assert f.neighbour_type[1, 0] == 1 and f.neighbour_mask[1].sum() == 1
    np.testing.assert_allclose(f.neighbours[1, 0, -1, :2] * CFG.scale, [35.0, -3.5], atol=1e-4)
    np.testing.assert_allclose(f.future[0, -1], [9.0 * 8.0, 0.0], atol=1e-3)  # 8 s at 9 m/s straight on
    np.testing.assert_allclose(f.to_world(f.future[:, None])[:, 0], scene.agents.position[rows, 11:91], atol=1e-3)
    assert f.lane_mask.any(axis=1).all()


def test_log_prob_is_the_laplace_mixture() -> None:
    torch.manual_seed(0)
    mu, scale = torch.randn(2, 3, 5, 2), torch.rand(2, 3, 5, 2) + 0.1
    logits, tau = torch.randn(2, 3), torch.randn(2, 5, 2)
    manual = torch.zeros(2)
    for b in range(2):
        prior = torch.softmax(logits[b], 0)
        terms = [
            math.log(prior[m]) + float((-torch.log(2 * scale[b, m]) - (tau[b] - mu[b, m]).abs() / scale[b, m]).sum())
            for m in range(3)
        ]
        manual[b] = torch.logsumexp(torch.tensor(terms), 0)
    torch.testing.assert_close(log_prob(mu, scale, logits, tau), manual, rtol=1e-5, atol=1e-4)
    assert laplace_log_density(tau, mu, scale, torch.zeros(2, 5, dtype=torch.bool)).abs().max() == 0


def test_nms_keeps_diverse_goals_and_scales_with_speed() -> None:
    cfg = NMSConfig()
    np.testing.assert_allclose(radius(np.array([0.0, 1.4, 6.2, 11.0, 20.0]), cfg), [3.6, 3.6, 5.4, 7.2, 7.2])
    goals = np.array([[[0, 0], [1, 0], [20, 0], [21, 0], [40, 0]]], float)  # pairs 1 m apart
    probs = np.array([[0.3, 0.25, 0.2, 0.15, 0.1]])
    assert select(goals, probs, np.array([11.0]), 3, cfg).tolist() == [[0, 2, 4]]
    assert select(goals, probs, np.array([11.0]), 5, cfg).tolist() == [[0, 2, 4, 1, 3]]  # padded by probability


def test_metrics_and_baselines(scene) -> None:  # type: ignore[no-untyped-def]
    f = extract(scene, candidates(scene, CFG, need_future=True), CFG)
    cv = constant_velocity(f, 6)
    m = summary(cv, f.future, f.future_valid, 6)
    assert m["minADE"] < 1e-3 and m["miss_rate"] == 0.0  # constant-velocity agents are exactly extrapolated
    lanes = lane_following(f, {scene.id: scene}, 6)
    assert summary(lanes, f.future, f.future_valid, 1)["minADE"] < 0.05  # straight lanes: the same futures
    shifted = cv + np.array([3.0, 0.0])
    assert summary(shifted, f.future, f.future_valid, 6)["minFDE"] == pytest.approx(3.0, abs=1e-3)


def test_pretraining_learns_and_resumes(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from alignadv.scenario.synth.generate import synthesize

    f = training_features(synthesize(6, seed=21), CFG)
    tc = TrainConfig(epochs=2, batch_size=32, lr=2e-3)
    first = pretrain(f, f, tmp_path, config=SMALL, train_config=tc)
    assert first["epochs"] == 2 and (tmp_path / CHECKPOINT).exists() and (tmp_path / BEST).exists()
    more = pretrain(f, f, tmp_path, config=SMALL, train_config=TrainConfig(epochs=4, batch_size=32, lr=2e-3),
                    resume=True)  # fmt: skip
    hist = more["history"]
    assert [r["epoch"] for r in hist] == [1, 2, 3, 4] and hist[-1]["train/loss"] < hist[0]["train/loss"]
    model = load_model(tmp_path / BEST)
    mu, scale, _ = model(as_tensors(f.take([0, 1])))
    assert mu.shape == (2, SMALL.raw_modes, CFG.future, 2) and torch.all(scale > 0)
    assert isinstance(model, Forecaster)
    assert model.anchored and torch.equal(model.anchors, torch.load(tmp_path / CHECKPOINT, weights_only=False)[
        "model"]["anchors"])  # the intention points survive the resume and the model file  # fmt: skip


def test_intention_points_assign_winners_and_spread_the_modes() -> None:
    """k-means intention points cover distinct goals; the winner is the mode of the nearest point; an untrained
    model's modes already end near their own points (so no mode can win everything)."""
    from alignadv.generator.losses import nearest_anchor
    from alignadv.generator.model import anchors_from

    rng = np.random.default_rng(0)
    goals = np.array([[0.0, 0.0], [40.0, 0.0], [20.0, 20.0], [20.0, -20.0]])
    ends = np.concatenate([g + rng.normal(0, 0.5, (50, 2)) for g in goals])
    a = anchors_from(ends, 4)
    assert sorted(np.round(a).tolist()) == sorted(goals.tolist())
    future = torch.zeros(2, 5, 2)
    future[0, -1] = torch.tensor([39.0, 1.0])
    future[1, 2] = torch.tensor([19.0, 19.0])
    valid = torch.tensor([[True] * 5, [True, True, True, False, False]])  # the second ends at step 2
    best = nearest_anchor(torch.as_tensor(a, dtype=torch.float32), future, valid)
    assert [a[int(i)].round().tolist() for i in best] == [[40.0, 0.0], [20.0, 20.0]]
    torch.manual_seed(0)
    model = Forecaster(CFG, ModelConfig(d_model=32, heads=2, encoder_layers=1, decoder_layers=1, raw_modes=4, k=4))
    assert not model.anchored
    model.set_anchors(torch.as_tensor(a))
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (20.0, 3.5), (8.0, 0.0))])
    mu, _, _ = model(as_tensors(extract(s, candidates(s, CFG, need_future=False), CFG)))
    spread = torch.cdist(mu[0, :, -1], mu[0, :, -1])
    assert float(spread[~torch.eye(4, dtype=torch.bool)].min()) > 10.0  # four distinct goals, not one collapsed mode
