"""The capability predictor's scoring cost (issue 16): a library of 2,300 scenarios scored for one policy.

A library the paper's size: 46 synthesised scenarios, each with the log-replay policy's rollout context
(`curriculum.context.episode_context` of a deterministic episode), repeated to 2,300 contexts. Scoring =
`CapabilityPredictor.predict` on them: the features (the current policy's actions and its and both experts'
twin critics on all 2,300 × 20 context states, the Q statistics) and one model pass, timed apart (target:
<= 0.5 s in all). Also reading the 2,300 contexts from a real Redis library in one round trip (what the server
adds). The peer, in the same run: simulating the same 2,300 scenarios with the policy (one batched
deterministic episode each, `rl.evaluate.evaluate_policy`) — what prediction replaces. The model is the
published `results/predictor/table3/capability.pt` when present, else an untrained one of the same
configuration (the cost does not depend on the weights; the figure says which).
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.curriculum.context import episode_context
from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.redis_server import EmbeddedRedis
from alignadv.predictor import PredictorInputs
from alignadv.predictor.capability import MODEL, CapabilityPredictor
from alignadv.predictor.model import CapabilityModel, PredictorConfig
from alignadv.predictor.train import CapabilityCheckpoint, Normaliser
from alignadv.rl.bundle import PolicyBundle
from alignadv.rl.evaluate import evaluate_policy, rollout_states
from alignadv.scenario.synth.generate import synthesize
from alignadv.sim.sampler import EpisodeRecord

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "results/rl/log_replay/bundle"
LIBRARY = 2300
DISTINCT = 46


def _model(tmp: Path) -> tuple[Path, str]:
    if (ROOT / MODEL).is_file():
        return ROOT / MODEL, "published"
    cfg = PredictorConfig()
    z = (np.zeros(cfg.fingerprint_dim, np.float32), np.ones(cfg.fingerprint_dim, np.float32))
    norm = Normaliser(z, (np.zeros(6, np.float32), np.ones(6, np.float32)), (np.zeros(24, np.float32),
                      np.ones(24, np.float32)))  # fmt: skip
    return CapabilityCheckpoint(CapabilityModel(cfg).eval(), norm).save(tmp / "untrained.pt"), "untrained (same size)"


def run(quick: bool = False) -> dict[str, Any]:
    n = 460 if quick else LIBRARY
    policy = PolicyBundle.load(POLICY)
    scenes = synthesize(DISTINCT, seed=11)
    contexts = []
    for rec in rollout_states(policy, scenes):
        t = len(rec.obs)
        er = EpisodeRecord(rec.scenario_id, rec.scenario_id, rec.metrics, np.zeros((t, 2), np.float32),
                           np.zeros(t, np.float32), rec.ttc, rec.obs)  # fmt: skip
        contexts.append(episode_context(er))
    library = [dataclasses.replace(scenes[i % DISTINCT], id=f"lib-{i:04d}") for i in range(n)]
    ctx = {s.id: contexts[i % DISTINCT] for i, s in enumerate(library)}
    ids = tuple(ctx)
    with tempfile.TemporaryDirectory() as tmp:
        model_path, which = _model(Path(tmp))
        pred = CapabilityPredictor(model=model_path)
        pred.predict(PredictorInputs(ids=ids[:64], policy=policy, contexts=ctx))  # warm-up (torch threads, caches)
        runs = []
        for _ in range(3 if quick else 7):
            pred._fingerprints.clear()  # a new policy version each time: the fingerprint is part of the cost
            t0 = time.perf_counter()
            out = pred.predict(PredictorInputs(ids=ids, policy=policy, contexts=ctx))
            runs.append((time.perf_counter() - t0, pred.last_counts["features_s"], pred.last_counts["model_s"]))
        assert len(out) == n and pred.last_counts["scored"] == n
        with EmbeddedRedis(Path(tmp) / "redis") as server:
            lib = RedisLibrary.from_url(server.url, prefix="bench:")
            for s in library:
                lib.add_base(s, "train")
                lib.set_context(s.id, ctx[s.id])
            fetch = []
            for _ in range(3):
                t0 = time.perf_counter()
                got = lib.contexts_many(list(ids))
                fetch.append(time.perf_counter() - t0)
            assert all(v is not None for v in got.values())
    total, feat, mdl = (float(np.median([r[k] for r in runs])) for k in range(3))
    t0 = time.perf_counter()
    report = evaluate_policy(policy, library)
    sim_s = time.perf_counter() - t0
    return {
        "headline": f"score {n} scenarios {total:.3f} s (features {feat / total:.0%}, model {mdl / total:.0%}) "
        f"vs simulate {sim_s:.1f} s: {sim_s / total:.0f}x faster; target <= 0.5 s "
        f"{'met' if total <= 0.5 else 'MISSED'}",
        "scenarios": n,
        "score_s_median": round(total, 4),
        "features_s": round(feat, 4),
        "model_s": round(mdl, 4),
        "share_features": round(feat / total, 3),
        "share_model": round(mdl / total, 3),
        "redis_contexts_fetch_s_median": round(float(np.median(fetch)), 4),
        "simulate_s": round(sim_s, 3),
        "simulated_episodes": len(report.rows),
        "simulate_vs_score": round(sim_s / total, 1),
        "target_s": 0.5,
        "met": total <= 0.5,
        "model": which,
    }
