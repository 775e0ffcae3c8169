"""Pretraining the forecaster (winner-takes-all), resumable: every epoch is a checkpoint.

`pretrain(train, val, run_dir)` trains `Forecaster` on the training samples with AdamW (`TrainConfig`), the
learning rate halved at 60 % and 85 % of the epochs; after every epoch it evaluates minADE / minFDE / miss rate
at K = 6 and K = 32 on `val` (NMS candidates), writes `run_dir/checkpoint.pt` (model, optimiser, epoch, history;
atomically) and keeps the best epoch by val minADE@6 in `run_dir/best.pt`. Called again with `resume=True` it
continues from the checkpoint with the same data order (epoch k shuffles with seed (seed, k)). `log(record)`
receives one dict per epoch (the CLI sends it to MLflow and a progress display). torch only, no tracking
library.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from alignadv.generator.config import FeatureConfig, ModelConfig, NMSConfig, TrainConfig
from alignadv.generator.features import Features
from alignadv.generator.forecast import forecast
from alignadv.generator.losses import wta_loss
from alignadv.generator.metrics import summary
from alignadv.generator.model import Forecaster, anchors_from, as_tensors

CHECKPOINT, BEST = "checkpoint.pt", "best.pt"


def evaluate(model: Forecaster, f: Features, ks: tuple[int, ...] | None = None) -> dict[str, float]:
    """minADE / minFDE / miss rate at every K of `ks` (default 6 and the model's K) on `f` (K = 6: the six most
    probable NMS candidates)."""
    ks = ks or (min(6, model.cfg.k), model.cfg.k)
    fc = forecast(model, f, max(ks))
    out: dict[str, float] = {}
    for k in ks:
        for name, value in summary(fc.trajectories, f.future, f.future_valid, k).items():
            if name != "n":
                out[f"{name}@{k}"] = value
    return out


def _save(obj: dict[str, Any], path: Path) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def save_model(model: Forecaster, path: Path, extra: dict[str, Any] | None = None) -> None:
    """A model file: weights + the configs that rebuild it (+ extra metadata)."""
    _save({"model": model.state_dict(), "features": dataclasses.asdict(model.fcfg),
           "config": dataclasses.asdict(model.cfg), **(extra or {})}, path)  # fmt: skip


def load_model(path: Path | str) -> Forecaster:
    """A Forecaster from `save_model`'s file (weights only: `torch.load(weights_only=True)`)."""
    doc = torch.load(path, map_location="cpu", weights_only=True)
    model = Forecaster(FeatureConfig(**doc["features"]), ModelConfig(**doc["config"]))
    model.load_state_dict(doc["model"])
    model.eval()
    return model


def pretrain(
    train: Features,
    val: Features,
    run_dir: Path | str,
    *,
    features: FeatureConfig | None = None,
    config: ModelConfig | None = None,
    train_config: TrainConfig | None = None,
    resume: bool = False,
    log: Callable[[dict[str, Any]], None] = lambda r: None,
) -> dict[str, Any]:
    """Train (or resume) to `train_config.epochs`; the history and the best epoch (module docstring)."""
    tc = train_config or TrainConfig()
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(tc.seed)
    model = Forecaster(features, config)
    opt = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    history: list[dict[str, Any]] = []
    start = 0
    if resume and (run / CHECKPOINT).exists():
        doc = torch.load(run / CHECKPOINT, map_location="cpu", weights_only=False)
        model.load_state_dict(doc["model"])
        opt.load_state_dict(doc["optimizer"])
        history, start = doc["history"], doc["epoch"]
    else:
        model.set_anchors(torch.as_tensor(anchors_from(train.future[:, -1], model.cfg.raw_modes, tc.seed)))
    fut, val_mask = torch.as_tensor(train.future), torch.as_tensor(train.future_valid)
    for epoch in range(start, tc.epochs):
        lr = tc.lr * (0.5 if epoch >= 0.6 * tc.epochs else 1.0) * (0.5 if epoch >= 0.85 * tc.epochs else 1.0)
        for g in opt.param_groups:
            g["lr"] = lr
        model.train()
        order = np.random.default_rng([tc.seed, epoch]).permutation(train.size)
        t0, sums, n = time.perf_counter(), {"loss": 0.0, "nll": 0.0, "ce": 0.0, "ade_winner": 0.0}, 0
        for lo in range(0, train.size, tc.batch_size):
            idx = order[lo : lo + tc.batch_size]
            mu, scale, logits = model(as_tensors(train.take(idx)))
            loss, stats = wta_loss(
                mu, scale, logits, fut[idx], val_mask[idx], tc.classification_weight, anchors=model.anchors
            )
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), tc.grad_clip)
            opt.step()
            sums["loss"] += float(loss.detach()) * len(idx)
            for k, v in stats.items():
                sums[k] += v * len(idx)
            n += len(idx)
        record = {"epoch": epoch + 1, "lr": lr, "train_s": round(time.perf_counter() - t0, 2)}
        record.update({f"train/{k}": v / max(n, 1) for k, v in sums.items()})
        record.update({f"val/{k}": v for k, v in evaluate(model, val).items()})
        history.append(record)
        key = f"val/minADE@{min(6, model.cfg.k)}"
        best = min(history, key=lambda r: r[key])
        if best is record:
            save_model(model, run / BEST, {"epoch": epoch + 1, "val": {k: v for k, v in record.items() if "val/" in k}})
        _save({"model": model.state_dict(), "optimizer": opt.state_dict(), "epoch": epoch + 1, "history": history},
              run / CHECKPOINT)  # fmt: skip
        log(record)
    key = f"val/minADE@{min(6, model.cfg.k)}"
    best = min(history, key=lambda r: r[key]) if history else {}
    return {"epochs": len(history), "history": history, "best": best, "run_dir": str(run)}


__all__ = ["BEST", "CHECKPOINT", "NMSConfig", "evaluate", "load_model", "pretrain", "save_model"]
