"""The offline data set: checkpoint discovery, per-checkpoint rollouts and pairs (resumable), assembly; and the
capability predictor on the published probes and expert critics."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from alignadv.curriculum.context import CONTEXT_LENGTH
from alignadv.predictor import PredictorInputs, make_predictor
from alignadv.predictor.base import PredictorError
from alignadv.predictor.capability import newest_policy
from alignadv.predictor.dataset import (
    LABEL_RC,
    Checkpoint,
    ScenarioSet,
    assemble,
    build_run,
    checkpoints,
    load_rollout,
    policy_table,
    rollout_path,
)  # fmt: skip
from alignadv.predictor.features import context_features
from alignadv.predictor.model import CapabilityModel, PredictorConfig
from alignadv.predictor.probes import ProbeSet
from alignadv.predictor.train import CapabilityCheckpoint, Normaliser
from alignadv.rl.bundle import PolicyBundle
from alignadv.rl.evaluate import evaluate_policy
from alignadv.scenario.synth.generate import synthesize

ROOT = Path(__file__).resolve().parents[3]
BUNDLES = [ROOT / p for p in ("results/rl/log_replay/bundle", "results/experts/e1/bundle", "results/experts/e2/bundle")]
PROBES = ROOT / "results/predictor/probes/probes.npz"


@pytest.fixture(scope="module")
def sset() -> ScenarioSet:
    scenes = synthesize(4, seed=7)
    return ScenarioSet(scenes, np.array([False, False, False, True]), {"test": True})


@pytest.fixture(scope="module")
def experts() -> list[PolicyBundle]:
    return [PolicyBundle.load(b) for b in BUNDLES[1:]]


def test_checkpoints_in_step_order_with_identical_weights_once(tmp_path: Path) -> None:
    for step, src in ((1000, 0), (2000, 0), (3000, 1), (4000, 2)):
        shutil.copytree(BUNDLES[src], tmp_path / "run" / "policies" / f"step_{step:08d}")
    got = checkpoints(tmp_path / "run")
    assert [c.step for c in got] == [1000, 3000, 4000]  # 2000 has 1000's weights (the warm-up)
    assert {c.run for c in got} == {"run"}
    assert newest_policy(tmp_path / "run").name == "step_00004000"
    assert newest_policy(BUNDLES[0]) == BUNDLES[0]
    with pytest.raises(PredictorError, match="has no policies/ folder"):
        checkpoints(tmp_path)
    with pytest.raises(PredictorError, match="no policy bundle at"):
        newest_policy(tmp_path / "nothing")


def test_build_run_writes_labels_contexts_and_pairs_and_resumes(tmp_path: Path, sset: ScenarioSet,
                                                                experts: list[PolicyBundle]) -> None:  # fmt: skip
    probes = ProbeSet.load(PROBES)
    ckpts = [Checkpoint("r", 1000 * (i + 1), b) for i, b in enumerate(BUNDLES)]
    done = list(build_run(ckpts, sset, probes, experts, tmp_path))
    assert [fresh for _, fresh in done] == [True, True, True]
    first, second = (load_rollout(rollout_path(tmp_path, c)) for c in ckpts[:2])
    report = evaluate_policy(PolicyBundle.load(BUNDLES[0]), sset.scenarios)
    want = [not r["crash"] and r["route_completion"] >= LABEL_RC for r in report.rows]
    assert first.y.tolist() == want
    assert first.states.shape == (4, CONTEXT_LENGTH, probes.states.shape[1]) and first.mask.any(1).all()
    assert first.f.shape == (2 * probes.m,)
    z = np.load(rollout_path(tmp_path, ckpts[1]))
    assert not np.load(rollout_path(tmp_path, ckpts[0]))["has_pair"] and z["has_pair"]
    # the pair's features are π_2's on π_1's contexts
    pol = PolicyBundle.load(BUNDLES[1])
    feats = context_features(pol, experts, first.states.astype(np.float32), first.mask)
    assert np.allclose(z["pair_a"], feats.actions) and np.allclose(z["pair_q"], feats.q)
    assert np.allclose(z["pair_min_q"], np.where(first.mask, feats.q[..., :2].min(-1), np.inf).min(1))
    assert (z["pair_bc_gap"] <= 0).all()
    assert np.array_equal(z["y"], second.y)
    assert [fresh for _, fresh in build_run(ckpts, sset, probes, experts, tmp_path)] == [False, False, False]
    s = assemble(tmp_path, sset)
    assert len(s.pairs) == 2 and len(s.y) == 8
    assert s.is_adv.tolist() == [False, False, False, True] * 2
    assert [p["prev_step"] for p in s.pairs] == [1000, 2000]
    assert np.array_equal(s.prev_y[:4], first.y) and np.array_equal(s.y[:4], second.y)
    assert len(policy_table(tmp_path)) == 3


def _tiny_model(path: Path) -> Path:
    cfg = PredictorConfig(d_model=16, heads=2)
    f = (np.zeros(298, np.float32), np.ones(298, np.float32))
    q = (np.zeros(6, np.float32), np.full(6, 10.0, np.float32))
    u = (np.zeros(24, np.float32), np.full(24, 10.0, np.float32))
    norm = Normaliser(f, q, u)
    return CapabilityCheckpoint(CapabilityModel(cfg).eval(), norm).save(path)


def test_capability_predictor_scores_contexts_and_gives_the_prior_without(
    tmp_path: Path, sset: ScenarioSet, experts: list[PolicyBundle]
) -> None:
    probes = ProbeSet.load(PROBES)
    build = list(build_run([Checkpoint("r", 1, BUNDLES[0])], sset, probes, experts, tmp_path))
    assert build
    ctx = load_rollout(rollout_path(tmp_path, Checkpoint("r", 1, BUNDLES[0])))
    pred = make_predictor("capability", model=_tiny_model(tmp_path / "m.pt"))
    ids = tuple(s.id for s in sset.scenarios)
    contexts = {ids[i]: {"states": ctx.states[i].astype(np.float32), "mask": ctx.mask[i]} for i in range(3)}
    policy = PolicyBundle.load(BUNDLES[1])
    out = pred.predict(PredictorInputs(ids=ids, policy=policy, contexts=contexts | {ids[3]: None}))
    assert list(out) == list(ids) and out[ids[3]] == 0.5
    assert all(0.0 < out[i] < 1.0 for i in ids[:3])
    assert pred.last_counts["scored"] == 3 and pred.last_counts["prior"] == 1  # type: ignore[attr-defined]
    # one batched pass equals the scenarios one at a time
    alone = pred.predict(PredictorInputs(ids=ids[1:2], policy=policy, contexts=contexts))
    assert alone[ids[1]] == pytest.approx(out[ids[1]], abs=1e-5)
    with pytest.raises(PredictorError, match="needs a policy"):
        pred.predict(PredictorInputs(ids=ids, contexts=contexts))
