"""The predictor's evaluation jobs over the offline data set: Table 3 and the fingerprint study (issue 16).

`run_table3`: the pairs split once into train / val / test (`dataset.split_pairs`, seed `split_seed`: test
pairs never seen in training); every model variant trained with each seed on train, kept by val AUC, scored on
test; the heuristic scores (BC-Gap, Avg-Q, Min-Q) scored on the same test pairs (deterministic). One JSON per
(variant, seed) under `cells/`, so a stopped job resumes. Writes table3.json (mean ± std), table3.md, the two
radar charts and the seed-0 full model (`capability.pt`, what the predictor server loads).

`run_fingerprint_study`: every checkpoint's fingerprint and its mean success over the data set's scenarios; a
fingerprint-only MLP regressor, 5-fold cross-validated over policies (MAE), the scatter of predicted vs true,
the pairwise cosine-distance heat map of one run's checkpoints and its t-SNE trajectory.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.predictor.base import PredictorError
from alignadv.predictor.dataset import (
    SCENARIOS_FILE,
    Samples,
    assemble,
    load_scenarios,
    policy_table,
    split_pairs,
    write_json,
)  # fmt: skip
from alignadv.predictor.fingerprint import cosine_distances
from alignadv.predictor.model import PredictorConfig
from alignadv.predictor.train import HEURISTICS, LABELS, METRICS, VARIANTS, TrainConfig, fit, metrics, variant_config


def load_samples(dataset: Path) -> Samples:
    return assemble(dataset, load_scenarios(dataset / SCENARIOS_FILE))


def split_samples(samples: Samples, split_seed: int) -> dict[str, Samples]:
    parts = split_pairs(len(samples.pairs), split_seed)
    return {k: samples.take(np.flatnonzero(np.isin(samples.pair, v))) for k, v in parts.items()}


def run_table3(dataset: Path, out: Path, *, variants: Sequence[str] = tuple(VARIANTS), seeds: Sequence[int] = (0, 1, 2),
               base: PredictorConfig | None = None, tc: TrainConfig | None = None, split_seed: int = 0,
               log: Callable[[str], None] | None = None, train: bool = True) -> dict[str, Any]:  # fmt: skip
    """Table 3 (module docstring); returns the table document. `train=False` tabulates the cells there are."""
    base = base or PredictorConfig()
    tc = tc or TrainConfig()
    parts = split_samples(load_samples(dataset), split_seed)
    test = parts["test"]
    cells: dict[str, list[dict[str, float]]] = {}
    for name in HEURISTICS:
        cells[name] = [metrics(test.y, getattr(test, name))]
    reference = {"prev_outcome": metrics(test.y, test.prev_y.astype(np.float64))}  # not a model: what π_{i-1} did
    for name in variants:
        cfg = variant_config(name, base)
        for seed in seeds:
            cell = out / "cells" / f"{name}_seed{seed}.json"
            if cell.exists():
                done = json.loads(cell.read_text())
                if done["meta"]["config"] != dataclasses.asdict(cfg):
                    raise PredictorError(f"{cell} was trained with another model configuration; pass the same "
                                         "sizes or a new --out")  # fmt: skip
                cells.setdefault(name, []).append(done["test"])
                continue
            if not train:
                continue
            ckpt, history = fit(parts["train"], parts["val"], cfg, TrainConfig(**{**tc.__dict__, "seed": seed}))
            m = metrics(test.y, ckpt.predict(test.f, test.a, test.q, test.u, test.mask))
            write_json(cell, {"variant": name, "seed": seed, "test": m, "history": history, "meta": ckpt.meta})
            if name == "full" and seed == seeds[0]:
                ckpt.meta |= {"dataset": str(dataset), "split_seed": split_seed, "test": m}
                ckpt.save(out / "capability.pt")
            cells.setdefault(name, []).append(m)
            if log is not None:
                log(f"{name} seed {seed}: AUC {m['auc']:.3f}, Prec@Top10%Neg {m['prec_top10_neg']:.3f}")
    rows = {}
    for name, ms in cells.items():
        rows[name] = {k: {"mean": float(np.mean([m[k] for m in ms])), "std": float(np.std([m[k] for m in ms])),
                          "runs": len(ms)} for k in METRICS}  # fmt: skip
    doc = {
        "rows": rows, "labels": LABELS, "seeds": list(seeds), "split_seed": split_seed, "reference": reference,
        "pairs": {k: len(np.unique(v.pair)) for k, v in parts.items()},
        "samples": {k: len(v.y) for k, v in parts.items()},
        "test_positive_rate": float(test.y.mean()),
        "config": base.__dict__, "train": tc.__dict__,
    }  # fmt: skip
    write_json(out / "table3.json", doc)
    (out / "table3.md").write_text(table3_markdown(doc))
    radar(doc, [n for n in ("full", "no_actions", "no_q_seq", "no_fingerprint", "no_q_stats", "expert_q", "self_q")
                if n in rows], out / "radar_ablations.png", "Feature ablations")  # fmt: skip
    radar(doc, [n for n in ("full", "lstm", "mlp", *HEURISTICS) if n in rows], out / "radar_baselines.png",
          "Baselines and backbones")  # fmt: skip
    return doc


def run_sweep(dataset: Path, out: Path, *, d_models: Sequence[int], dropouts: Sequence[float], heads: int = 4,
              tc: TrainConfig | None = None, split_seed: int = 0, fingerprint_dim: int = 298,
              log: Callable[[str], None] | None = None) -> dict[str, Any]:  # fmt: skip
    """The sizes the paper leaves open, chosen on validation only: the full model for each (d_model, dropout),
    its best val AUC; the test pairs are not touched. Writes sweep.json; returns it with the choice."""
    tc = tc or TrainConfig()
    parts = split_samples(load_samples(dataset), split_seed)
    rows = []
    for d in d_models:
        for p in dropouts:
            cfg = PredictorConfig(fingerprint_dim=fingerprint_dim, d_model=d, heads=heads, dropout=p)
            ckpt, history = fit(parts["train"], parts["val"], cfg, tc)
            rows.append({"d_model": d, "dropout": p, "heads": heads, "val_auc": ckpt.meta["best_val_auc"],
                         "best_epoch": ckpt.meta["best_epoch"],
                         "epoch_s": float(np.mean([h["seconds"] for h in history]))})  # fmt: skip
            if log is not None:
                log(f"d_model {d}, dropout {p}: val AUC {rows[-1]['val_auc']:.4f} (epoch {rows[-1]['best_epoch']})")
    best = max(rows, key=lambda r: r["val_auc"])
    doc = {"rows": rows, "chosen": best, "split_seed": split_seed, "train": tc.__dict__}
    write_json(out / "sweep.json", doc)
    return doc


def table3_markdown(doc: dict[str, Any]) -> str:
    head = "| variant | best acc. | AUC | AP (neg.) | AP (pos.) | Prec@Top10% neg. |\n|---|---|---|---|---|---|\n"
    lines = []
    for name, row in doc["rows"].items():
        cells = [f"{row[k]['mean']:.3f} ± {row[k]['std']:.3f}" if row[k]["runs"] > 1 else f"{row[k]['mean']:.3f}"
                 for k in METRICS]  # fmt: skip
        lines.append(f"| {doc['labels'].get(name, name)} | " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def radar(doc: dict[str, Any], names: Sequence[str], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    angles = np.linspace(0, 2 * np.pi, len(METRICS), endpoint=False)
    fig = plt.figure(figsize=(6, 6), dpi=120)
    ax = fig.add_subplot(projection="polar")
    for name in names:
        vals = [doc["rows"][name][k]["mean"] for k in METRICS]
        ax.plot([*angles, angles[0]], [*vals, vals[0]], label=doc["labels"].get(name, name),
                lw=2.5 if name == "full" else 1.2)  # fmt: skip
    ax.set_xticks(angles)
    ax.set_xticklabels(["best acc.", "AUC", "AP neg.", "AP pos.", "Prec@10% neg."])
    lo = min(doc["rows"][n][k]["mean"] for n in names for k in METRICS)
    ax.set_ylim(max(0.0, lo - 0.05), 1.0)
    ax.set_title(title)
    ax.legend(loc="upper right", bbox_to_anchor=(1.35, 1.1), fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def run_fingerprint_study(dataset: Path, out: Path, *, folds: int = 5, seed: int = 0, trajectory_run: str | None = None
                          ) -> dict[str, Any]:  # fmt: skip
    """The fingerprint figures and the fingerprint-only success regressor (module docstring)."""
    from sklearn.model_selection import KFold
    from sklearn.neural_network import MLPRegressor

    rows = policy_table(dataset)
    f = np.stack([r["f"] for r in rows])
    y = np.array([r["success_rate"] for r in rows])
    pred = np.zeros_like(y)
    for tr, te in KFold(folds, shuffle=True, random_state=seed).split(f):
        # the fingerprint's actions are in [-1, 1] already; lbfgs (full batch) suits ~120 training policies (Adam
        # on standardised inputs gave MAE 0.26, worse than predicting the mean)
        reg = MLPRegressor(hidden_layer_sizes=(64, 32), alpha=1e-2, solver="lbfgs", max_iter=5000, random_state=seed)
        reg.fit(f[tr], y[tr])
        pred[te] = reg.predict(f[te])
    mae = float(np.abs(pred - y).mean())
    mean_baseline = float(np.abs(y - y.mean()).mean())
    runs = sorted({r["run"] for r in rows})
    run = trajectory_run or runs[0]
    sel = [i for i, r in enumerate(rows) if r["run"] == run]
    out.mkdir(parents=True, exist_ok=True)
    _plot_fingerprints(f[sel], [rows[i]["step"] for i in sel], run, out, seed)
    _plot_scatter(y, pred, mae, len(rows), out / "fingerprint_mae.png")
    table = [{"run": r["run"], "step": r["step"], "success_rate": r["success_rate"], "predicted": float(p)}
             for r, p in zip(rows, pred, strict=True)]  # fmt: skip
    doc = {"policies": len(rows), "runs": {r: sum(x["run"] == r for x in rows) for r in runs}, "folds": folds,
           "mae": mae, "mae_predict_mean": mean_baseline, "success_rate_range": [float(y.min()), float(y.max())],
           "trajectory_run": run, "rows": table}  # fmt: skip
    write_json(out / "fingerprint.json", doc)
    return doc


def _plot_fingerprints(f: np.ndarray, steps: list[int], run: str, out: Path, seed: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sklearn.manifold import TSNE

    d = cosine_distances(f)
    fig, ax = plt.subplots(figsize=(6.5, 5.5), dpi=120)
    im = ax.imshow(d, cmap="viridis")
    ticks = np.linspace(0, len(steps) - 1, min(8, len(steps))).round().astype(int)
    ax.set_xticks(ticks, [f"{steps[i] // 1000}k" for i in ticks])
    ax.set_yticks(ticks, [f"{steps[i] // 1000}k" for i in ticks])
    ax.set_title(f"Fingerprint cosine distance, {run} checkpoints")
    fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(out / "fingerprint_cosine.png")
    plt.close(fig)
    xy = TSNE(2, random_state=seed, init="pca", perplexity=min(15, len(f) - 1)).fit_transform(f)
    fig, ax = plt.subplots(figsize=(6.5, 5.5), dpi=120)
    ax.plot(xy[:, 0], xy[:, 1], "-", c="#bbbbbb", lw=1)
    sc = ax.scatter(xy[:, 0], xy[:, 1], c=np.array(steps) / 1000, cmap="plasma", s=28, zorder=3)
    fig.colorbar(sc, ax=ax, label="env steps (k)")
    ax.set_title(f"t-SNE trajectory of the fingerprints, {run}")
    ax.set_xticks([])
    ax.set_yticks([])
    fig.tight_layout()
    fig.savefig(out / "fingerprint_tsne.png")
    plt.close(fig)


def _plot_scatter(y: np.ndarray, pred: np.ndarray, mae: float, n: int, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5.5), dpi=120)
    ax.scatter(y, pred, s=14)
    lo, hi = float(min(y.min(), pred.min())), float(max(y.max(), pred.max()))
    ax.plot([lo, hi], [lo, hi], "k--", lw=1)
    ax.set_xlabel("true mean success over the scenario set")
    ax.set_ylabel("predicted from the fingerprint (5-fold CV)")
    ax.set_title(f"{n} policies, MAE {mae:.4f}")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
