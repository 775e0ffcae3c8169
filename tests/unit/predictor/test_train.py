"""Table 3's metrics, training C_ω on pair samples (kept by val AUC), and the checkpoint's round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from alignadv.predictor.base import PredictorError
from alignadv.predictor.dataset import Samples, split_pairs
from alignadv.predictor.model import PredictorConfig
from alignadv.predictor.train import VARIANTS, CapabilityCheckpoint, TrainConfig, fit, metrics, variant_config

L = 20


def test_metrics_on_a_hand_checked_ranking() -> None:
    y = np.array([0, 0, 0, 1, 1, 1, 1, 1, 1, 1], bool)
    p = np.array([0.1, 0.2, 0.6, 0.3, 0.7, 0.8, 0.9, 0.95, 0.96, 0.99])
    m = metrics(y, p)
    assert m["auc"] == pytest.approx(roc_auc_score(y, p))
    assert m["auc"] == pytest.approx(20 / 21)  # one (failure, success) pair of 21 out of order
    assert m["best_acc"] == pytest.approx(0.9)  # threshold between 0.6 and 0.7 or 0.2 and 0.3: one wrong
    assert m["prec_top10_neg"] == 1.0  # the lowest p̂ (0.1) failed
    assert m["ap_neg"] > m["ap_pos"] - 1.0 and 0.0 < m["ap_neg"] <= 1.0
    flipped = metrics(y, 1.0 - p)
    assert flipped["auc"] == pytest.approx(1 / 21)
    assert flipped["prec_top10_neg"] == 0.0
    with pytest.raises(PredictorError, match="both successes and failures"):
        metrics(np.ones(4, bool), np.ones(4))


def _samples(n_pairs: int = 12, per: int = 40, seed: int = 0) -> Samples:
    """Pairs whose label is carried by the Q sequence (a low own Q on the context -> failure)."""
    rng = np.random.default_rng(seed)
    n = n_pairs * per
    q = rng.normal(size=(n, L, 6)).astype(np.float32)
    y = q[:, :, :2].mean((1, 2)) + 0.02 * rng.normal(size=n) > 0
    u = np.concatenate([q.mean(1), q.max(1), q.min(1), q.std(1)], 1).astype(np.float32)
    return Samples(
        f=rng.normal(size=(n, 298)).astype(np.float32), a=rng.uniform(-1, 1, (n, L, 2)).astype(np.float32), q=q, u=u,
        mask=np.ones((n, L), bool), y=y, bc_gap=np.zeros(n, np.float32), avg_q=q[:, :, :2].mean((1, 2)),
        min_q=q[:, :, :2].min((1, 2)), prev_y=y.copy(), pair=np.repeat(np.arange(n_pairs, dtype=np.int32), per),
        scenario=np.tile(np.arange(per, dtype=np.int32), n_pairs), is_adv=np.zeros(n, bool),
        pairs=[{"run": "r", "step": i} for i in range(n_pairs)],
    )  # fmt: skip


def test_split_is_by_pairs_disjoint_and_complete() -> None:
    parts = split_pairs(20, seed=3)
    together = np.concatenate(list(parts.values()))
    assert sorted(together.tolist()) == list(range(20))
    assert len(parts["test"]) == 4 and len(parts["val"]) == 3
    assert split_pairs(20, seed=3)["test"].tolist() == parts["test"].tolist()
    with pytest.raises(PredictorError, match="at least 3 pairs"):
        split_pairs(2, 0)


def test_fit_learns_the_q_borne_label_and_round_trips(tmp_path: Path) -> None:
    s = _samples()
    idx = {k: np.flatnonzero(np.isin(s.pair, v)) for k, v in split_pairs(len(s.pairs), 0).items()}
    train, val, test = (s.take(idx[k]) for k in ("train", "val", "test"))
    ckpt, history = fit(train, val, PredictorConfig(d_model=32, heads=2), TrainConfig(epochs=8, batch_size=64))
    assert len(history) == 8
    assert ckpt.meta["best_val_auc"] == max(h["val_auc"] for h in history)
    p = ckpt.predict(test.f, test.a, test.q, test.u, test.mask)
    assert metrics(test.y, p)["auc"] > 0.85
    again = CapabilityCheckpoint.load(ckpt.save(tmp_path / "m.pt"))
    assert np.allclose(again.predict(test.f, test.a, test.q, test.u, test.mask), p, atol=1e-6)
    (tmp_path / "bad.pt").write_bytes(b"not a model")
    with pytest.raises(PredictorError, match="is not a capability model"):
        CapabilityCheckpoint.load(tmp_path / "bad.pt")
    with pytest.raises(PredictorError, match="no capability model at"):
        CapabilityCheckpoint.load(tmp_path / "missing.pt")


def test_variants_are_the_table3_rows() -> None:
    base = PredictorConfig()
    assert variant_config("lstm", base).backbone == "lstm"
    assert variant_config("self_q", base).q_components == "self"
    assert not variant_config("no_fingerprint", base).fingerprint
    assert len(VARIANTS) == 9
    with pytest.raises(PredictorError, match="unknown variant 'gru'"):
        variant_config("gru", base)
