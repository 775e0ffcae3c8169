"""Training and scoring the capability model C_ω on the offline data set; Table 3's metrics and variants.

Inputs are standardised with the training split's statistics (fingerprint, Q sequence and Q statistics; the
actions are already in [−1, 1]); the statistics travel with the model (`CapabilityCheckpoint`). Training: Adam,
BCE, mini-batches, the epoch with the best validation AUC is kept. Metrics (`metrics`), with failure as the
"negative" outcome the curriculum looks for: best accuracy over all thresholds, ROC AUC, AP of failures (score
1 − p̂), AP of successes (score p̂), and precision at the top 10 % of negative predictions (of the 10 % of
samples with the lowest p̂, the share that failed).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from alignadv.predictor.base import PredictorError
from alignadv.predictor.dataset import Samples
from alignadv.predictor.model import CapabilityModel, PredictorConfig, loss

VARIANTS: dict[str, dict[str, Any]] = {
    "full": {},
    "mlp": {"backbone": "mlp"},
    "lstm": {"backbone": "lstm"},
    "no_actions": {"actions": False},
    "no_q_seq": {"q_seq": False},
    "no_fingerprint": {"fingerprint": False},
    "no_q_stats": {"q_stats": False},
    "expert_q": {"q_components": "expert"},
    "self_q": {"q_components": "self"},
}
"""Table 3's structural variants and ablations, as PredictorConfig overrides of the full model."""
HEURISTICS = ("bc_gap", "avg_q", "min_q")
LABELS = {
    "bc_gap": "BC-Gap", "avg_q": "Avg-Q", "min_q": "Min-Q", "mlp": "MLP backbone", "lstm": "LSTM backbone",
    "no_actions": "w/o action sequence", "no_q_seq": "w/o Q sequence", "no_fingerprint": "w/o fingerprint",
    "no_q_stats": "w/o Q statistics", "expert_q": "expert Q only", "self_q": "self Q only", "full": "full model",
    "prev_outcome": "π_{i−1}'s own outcome (reference)",
}  # fmt: skip
METRICS = ("best_acc", "auc", "ap_neg", "ap_pos", "prec_top10_neg")


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 8
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0


def metrics(y: NDArray[np.bool_], p: NDArray[np.floating]) -> dict[str, float]:
    """Table 3's metrics of success probabilities (or any success score) `p` for labels `y` (module docstring)."""
    from sklearn.metrics import average_precision_score, roc_auc_score

    y = np.asarray(y, bool)
    p = np.asarray(p, np.float64)
    if y.all() or not y.any():
        raise PredictorError("the metrics need both successes and failures among the labels")
    order = np.argsort(-p, kind="stable")
    ys = y[order]
    # accuracy when the top k scores are called successes, for every k (ties split like any threshold would)
    tp = np.concatenate([[0], np.cumsum(ys)])
    tn = (~y).sum() - np.concatenate([[0], np.cumsum(~ys)])
    best_acc = float(((tp + tn) / len(y)).max())
    k = max(1, round(0.1 * len(y)))
    lowest = np.argsort(p, kind="stable")[:k]
    return {
        "best_acc": best_acc,
        "auc": float(roc_auc_score(y, p)),
        "ap_neg": float(average_precision_score(~y, -p)),
        "ap_pos": float(average_precision_score(y, p)),
        "prec_top10_neg": float((~y[lowest]).mean()),
    }


@dataclass(frozen=True, eq=False)
class Normaliser:
    """Per-feature mean and std of f, q, u on the training split."""

    f: tuple[NDArray[np.float32], NDArray[np.float32]]
    q: tuple[NDArray[np.float32], NDArray[np.float32]]
    u: tuple[NDArray[np.float32], NDArray[np.float32]]

    @classmethod
    def fit(cls, s: Samples) -> Normaliser:
        def ms(x: NDArray[np.floating], axes: tuple[int, ...]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
            return x.mean(axes).astype(np.float32), np.maximum(x.std(axes), 1e-6).astype(np.float32)

        q = s.q[s.mask]
        return cls(ms(s.f, (0,)), ms(q, (0,)), ms(s.u, (0,)))

    def state(self) -> dict[str, list[list[float]]]:
        return {k: [v[0].tolist(), v[1].tolist()] for k, v in (("f", self.f), ("q", self.q), ("u", self.u))}

    @classmethod
    def from_state(cls, st: Mapping[str, Any]) -> Normaliser:
        def pair(k: str) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
            return np.asarray(st[k][0], np.float32), np.asarray(st[k][1], np.float32)

        return cls(pair("f"), pair("q"), pair("u"))

    def tensors(self, f: NDArray[Any], a: NDArray[Any], q: NDArray[Any], u: NDArray[Any],
                mask: NDArray[Any]) -> tuple[torch.Tensor, ...]:  # fmt: skip
        def z(x: NDArray[Any], st: tuple[NDArray[np.float32], NDArray[np.float32]]) -> torch.Tensor:
            return torch.as_tensor((np.asarray(x, np.float32) - st[0]) / st[1])

        return (z(f, self.f), torch.as_tensor(np.asarray(a, np.float32)), z(q, self.q), z(u, self.u),
                torch.as_tensor(np.asarray(mask, bool)))  # fmt: skip


@dataclass(eq=False)
class CapabilityCheckpoint:
    """A trained C_ω with its input statistics (what serving loads)."""

    model: CapabilityModel
    norm: Normaliser
    meta: dict[str, Any] = field(default_factory=dict)

    @torch.no_grad()
    def predict(self, f: NDArray[Any], a: NDArray[Any], q: NDArray[Any], u: NDArray[Any], mask: NDArray[Any],
                batch: int = 4096) -> NDArray[np.float32]:  # fmt: skip
        """p̂ float32[N] for N samples (f may be one fingerprint [2M] shared by all)."""
        self.model.eval()
        n = len(a)
        f = np.broadcast_to(np.asarray(f, np.float32), (n, self.model.cfg.fingerprint_dim))
        out = []
        for i in range(0, n, batch):
            sl = slice(i, i + batch)
            out.append(self.model.probability(*self.norm.tensors(f[sl], a[sl], q[sl], u[sl], mask[sl])).numpy())
        return np.concatenate(out).astype(np.float32) if out else np.zeros(0, np.float32)

    def save(self, path: str | Path) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(p.name + ".tmp")
        torch.save({"config": dataclasses.asdict(self.model.cfg), "state": self.model.state_dict(),
                    "norm": self.norm.state(), "meta": self.meta}, tmp)  # fmt: skip
        tmp.replace(p)
        return p

    @classmethod
    def load(cls, path: str | Path) -> CapabilityCheckpoint:
        p = Path(path)
        if not p.is_file():
            raise PredictorError(f"no capability model at {p} (train one: alignadv predictor train)")
        try:
            doc = torch.load(p, map_location="cpu", weights_only=True)
            model = CapabilityModel(PredictorConfig(**doc["config"]))
            model.load_state_dict(doc["state"])
        except Exception as exc:  # a corrupt or foreign file: torch raises many kinds, all mean "unusable"
            raise PredictorError(f"{p} is not a capability model ({type(exc).__name__}: {exc})"[:300]) from exc
        model.eval()
        return cls(model, Normaliser.from_state(doc["norm"]), dict(doc.get("meta", {})))


History = list[dict[str, float]]


def fit(train: Samples, val: Samples, cfg: PredictorConfig, tc: TrainConfig,
        log: Callable[[dict[str, float]], None] | None = None) -> tuple[CapabilityCheckpoint, History]:  # fmt: skip
    """Train C_ω on `train`, keep the epoch with the best AUC on `val`; returns it and the per-epoch history."""
    torch.manual_seed(tc.seed)
    rng = np.random.default_rng(tc.seed)
    norm = Normaliser.fit(train)
    model = CapabilityModel(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    xt = norm.tensors(train.f, train.a, train.q, train.u, train.mask)
    yt = torch.as_tensor(train.y)
    ckpt = CapabilityCheckpoint(model, norm)
    best: tuple[float, dict[str, Any]] = (-1.0, {})
    history = []
    for epoch in range(tc.epochs):
        t0 = time.perf_counter()
        model.train()
        order = torch.as_tensor(rng.permutation(len(yt)))
        total = 0.0
        for i in range(0, len(order), tc.batch_size):
            idx = order[i : i + tc.batch_size]
            batch_loss = loss(model(*(x[idx] for x in xt)), yt[idx])
            opt.zero_grad()
            batch_loss.backward()
            opt.step()
            total += float(batch_loss.detach()) * len(idx)
        m = metrics(val.y, ckpt.predict(val.f, val.a, val.q, val.u, val.mask))
        row = {"epoch": epoch, "train_loss": total / len(yt), **{f"val_{k}": v for k, v in m.items()},
               "seconds": time.perf_counter() - t0}  # fmt: skip
        history.append(row)
        if log is not None:
            log(row)
        if m["auc"] > best[0]:
            best = (m["auc"], {k: v.clone() for k, v in model.state_dict().items()})
    model.load_state_dict(best[1])
    model.eval()
    ckpt.meta = {"config": dataclasses.asdict(cfg), "train": dataclasses.asdict(tc),
                 "best_epoch": int(np.argmax([h["val_auc"] for h in history])), "best_val_auc": best[0]}  # fmt: skip
    return ckpt, history


def variant_config(name: str, base: PredictorConfig) -> PredictorConfig:
    try:
        return dataclasses.replace(base, **VARIANTS[name])
    except KeyError:
        raise PredictorError(f"unknown variant '{name}' (known: {', '.join(VARIANTS)})") from None
