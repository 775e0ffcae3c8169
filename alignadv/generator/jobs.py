"""The generator's jobs as resumable runs: pretraining, DPO fine-tuning and the Table-2 evaluation (issue 14).

Data (never the real files for training; they are test data):

- pretraining: every vehicle with a full 1 s history and 8 s future in the training split of the default
  synthesised set (480 scenarios, seed 0) plus `extra` scenarios from synthesis seeds 1000+
  (`pretrain_data.extra_scenarios`);
- validation (best epoch of pretraining and of DPO): `validation_scenarios`, synthesised from seeds 5000+,
  disjoint from the base set, the extra pretraining data and the test split (the test split is reported,
  never used to choose anything);
- DPO preference pairs: the expert verdicts on all K candidates of every training-split base scenario.

A run folder holds everything a job writes: `checkpoint.pt` (after every epoch; `resume=True` continues from
it), `best.pt` / `finetuned.pt` (the kept model), `history.json`, a training-dynamics plot and the reports.
`publish_model` copies the kept model and its reports into a recorded results folder, explicitly. Logging to
MLflow is the caller's (`log` callback), since this layer imports no service framework.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from alignadv.generator.config import FeatureConfig, ModelConfig, TrainConfig
from alignadv.generator.dpo import BETA, Preferences, build_preferences, finetune
from alignadv.generator.features import Features
from alignadv.generator.generate import Mode
from alignadv.generator.model import Forecaster
from alignadv.generator.pretrain_data import extra_scenarios, forecasting_report, pretraining_features
from alignadv.generator.train import BEST, CHECKPOINT, load_model, pretrain, save_model
from alignadv.rl.publish import copy_file
from alignadv.scenario.types import Scenario

VAL_SEED_BASE = 5000
"""Validation scenarios come from synthesis seeds 5000, 5001, ... (100 per seed)."""
FINETUNED = "finetuned.pt"
PREFERENCES = "preferences.npz"
HISTORY = "history.json"
Log = Callable[[dict[str, Any]], None]


def validation_scenarios(n: int, workers: int = 2) -> list[Scenario]:
    """n synthesised scenarios from seeds disjoint from the base set, the extra data and the test split."""
    from alignadv.scenario.synth.generate import synthesize

    out: list[Scenario] = []
    seed = VAL_SEED_BASE
    while len(out) < n:
        out += synthesize(min(100, n - len(out)), seed=seed, workers=workers)
        seed += 1
    return out


def base_split(split: str) -> list[Scenario]:
    """The `split` ("train" / "test") of the default synthesised set (480 scenarios, seed 0)."""
    from alignadv.scenario.synth.default_set import synth_split

    return synth_split(480, 0, split)


def real_scenarios(path: Path | str | None = None) -> list[Scenario]:
    """The real recorded files (test data only): `path`, else settings' scenarionet_dir; [] if absent."""
    from alignadv.scenario.dataset import load_dataset
    from alignadv.settings import get_settings
    from alignadv.sim.env_pool import dataset_folder

    folder = Path(path) if path is not None else get_settings().real_data_dir()
    return [] if folder is None else list(load_dataset(dataset_folder(folder)))


def _write_json(path: Path, doc: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, sort_keys=True, default=float) + "\n")
    os.replace(tmp, path)


def _feature_cache(run: Path, name: str, build: Callable[[], Features]) -> Features:
    """Features built once per run dir (so a resumed run trains on exactly the same samples)."""
    path = run / f"{name}_features.npz"
    if path.exists():
        with np.load(path, allow_pickle=False) as z:
            values: dict[str, Any] = {k: z[k] for k in z.files}
        values["scenario"] = tuple(str(x) for x in values["scenario"])
        return Features(**values)
    f = build()
    arrays: dict[str, Any] = {k: (np.asarray(v, dtype=str) if k == "scenario" else v) for k, v in f.__dict__.items()}
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)
    return f


def run_pretrain(
    run_dir: Path | str, *, extra: int = 1200, val: int = 100, train_config: TrainConfig | None = None,
    model_config: ModelConfig | None = None, resume: bool = False, real_dir: Path | str | None = None,
    log: Log = lambda r: None, workers: int = 2,
) -> dict[str, Any]:  # fmt: skip
    """Pretrain (or resume) the forecaster, then report it against both baselines on test and real files."""
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    fcfg = FeatureConfig()

    def training() -> Features:
        return pretraining_features(base_split("train"), extra_scenarios(extra, workers), fcfg)

    # caches are named by what they hold, so a resume with other data sizes builds new samples, never stale ones
    train = _feature_cache(run, f"train_extra{extra}", training)
    valf = _feature_cache(run, f"val{val}", lambda: pretraining_features(validation_scenarios(val, workers), [], fcfg))
    result = pretrain(train, valf, run, features=fcfg, config=model_config, train_config=train_config,
                      resume=resume, log=log)  # fmt: skip
    model = load_model(run / BEST)
    sets: dict[str, Sequence[Scenario]] = {"test": base_split("test")}
    real = real_scenarios(real_dir)
    if real:
        sets["real"] = real
    report = forecasting_report(model, sets)
    doc = {
        "samples": {"train": train.size, "validation": valf.size},
        "data": {"extra_scenarios": extra, "validation_scenarios": val, "validation_seed_base": VAL_SEED_BASE},
        "train_config": asdict(train_config or TrainConfig()), "model_config": asdict(model.cfg),
        "best": result["best"], "epochs": result["epochs"], "forecasting": report,
    }  # fmt: skip
    _write_json(run / HISTORY, result["history"])
    _write_json(run / "pretrain_report.json", doc)
    plot_pretraining(result["history"], run / "pretraining.png")
    return doc


def save_preferences(prefs: Preferences, path: Path) -> None:
    arrays: dict[str, Any] = {
        f"f_{k}": (np.asarray(v, dtype=str) if k == "scenario" else v) for k, v in prefs.features.__dict__.items()
    }
    arrays |= {"tau_w": prefs.tau_w, "tau_l": prefs.tau_l, "owner": prefs.owner, "counts": json.dumps(prefs.counts)}
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def load_preferences(path: Path) -> Preferences:
    with np.load(path, allow_pickle=False) as z:
        f = {k[2:]: z[k] for k in z.files if k.startswith("f_")}
        f["scenario"] = tuple(str(x) for x in f["scenario"])
        return Preferences(Features(**f), z["tau_w"], z["tau_l"], z["owner"], json.loads(str(z["counts"])))


def run_finetune(
    reference_path: Path | str, run_dir: Path | str, *, epochs: int = 30, lr: float = 1e-5, beta: float = BETA,
    k: int = 32, cap: int = 8, heldout: int = 60, seed: int = 0, resume: bool = False, log: Log = lambda r: None,
    workers: int = 2,
) -> dict[str, Any]:  # fmt: skip
    """DPO-fine-tune the reference generator (module docstring); preferences are built once per run dir."""
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    reference = load_model(reference_path)
    ckpt = run / CHECKPOINT
    if not resume and ckpt.exists():
        ckpt.unlink()
    prefs_path = run / PREFERENCES
    if resume and prefs_path.exists():
        prefs = load_preferences(prefs_path)
    else:
        prefs = build_preferences(base_split("train"), reference, k=k, cap=cap, seed=seed)
        save_preferences(prefs, prefs_path)
    held = validation_scenarios(heldout, workers)
    model, history = finetune(reference, prefs, held, epochs=epochs, lr=lr, beta=beta, k=k, seed=seed, log=log,
                              checkpoint=ckpt)  # fmt: skip
    best = max(history, key=lambda r: (r.get("heldout/solvable_rate", -1.0), -r["epoch"]))
    save_model(model, run / FINETUNED, {"epoch": best["epoch"], "reference": str(reference_path)})
    _write_json(run / HISTORY, history)
    doc = {
        "preferences": prefs.counts, "epochs": len(history) - 1, "best": best,
        "schedule": {"lr": lr, "beta": beta, "k": k, "cap": cap, "heldout_scenarios": heldout,
                     "heldout_seed_base": VAL_SEED_BASE, "optimizer": "AdamW", "steps": "one per scenario"},
    }  # fmt: skip
    _write_json(run / "finetune_report.json", doc)
    plot_dpo(history, run / "dpo_dynamics.png")
    return doc


def run_evaluate(
    models: Mapping[str, Path | str], out_dir: Path | str, *, sets: Sequence[str] = ("train", "test", "real"),
    k: int = 32, policy: Any | None = None, real_dir: Path | str | None = None, limit: int | None = None,
    log: Callable[[str], None] = lambda m: None,
) -> dict[str, Any]:  # fmt: skip
    """Table 2 (`quality.candidate_quality`) of every model on every set, the attack strength of the chosen
    variants (vanilla for the first model, solvable for the others), the min-TTC density plot; table2.json/.md."""
    from alignadv.generator.quality import attack_strength, candidate_quality

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    loaded = {name: load_model(path) for name, path in models.items()}
    data: dict[str, list[Scenario]] = {}
    for name in sets:
        data[name] = real_scenarios(real_dir) if name == "real" else base_split(name)
        if limit is not None:
            data[name] = data[name][:limit]
    rows: dict[str, dict[str, Any]] = {}
    for i, (mname, model) in enumerate(loaded.items()):
        for sname, scenarios in data.items():
            if not scenarios:
                continue
            log(f"{mname} on {sname}: {len(scenarios)} scenarios x {k} candidates")
            row = candidate_quality(scenarios, model, k)
            mode: Mode = "vanilla" if i == 0 else "solvable"
            row["attack"] = attack_strength(scenarios, model, mode, policy, k=k)
            rows[f"{mname}/{sname}"] = row
    doc = {"k": k, "models": {n: str(p) for n, p in models.items()}, "rows": rows,
           "policy": None if policy is None else str(getattr(policy, "path", "policy"))}  # fmt: skip
    _write_json(out / "table2.json", doc)
    (out / "table2.md").write_text(table2_markdown(doc))
    plot_min_ttc(rows, out / "min_ttc_density.png")
    return doc


def run_gallery(
    pretrained: Path | str, finetuned: Path | str, out_dir: Path | str, *, split: str = "test", n: int = 4, k: int = 32
) -> list[dict[str, Any]]:  # fmt: skip
    """Before / after cases (the paper's figure): base scenarios of `split` in which the pretrained model's
    vanilla choice (CAT's argmax over all K) is unsolvable, next to the fine-tuned model's solvable choice.
    One side-by-side PNG per case (`<id>.png`) plus cases.json; at most `n` cases, in id order."""
    from PIL import Image

    from alignadv.generator.features import adversary_of
    from alignadv.generator.generate import generate, logged_prior
    from alignadv.generator.render import render_generation
    from alignadv.generator.selection import select

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pre, fine = load_model(pretrained), load_model(finetuned)
    scenes = [s for s in base_split(split) if adversary_of(s, pre.fcfg) is not None]
    judged = generate(scenes, pre, "solvable", k=k)  # the pretrained candidates with their verdicts
    cases = []
    for s, g in zip(scenes, judged, strict=True):
        if g.choice is None or g.verdicts is None or g.probs is None:
            continue
        vanilla = select(g.probs, g.choice.p_collision, g.choice.nearest[:, None], np.ones(k, bool))
        if vanilla.index < 0 or bool(g.verdicts.solvable[vanilla.index]):
            continue
        (after,) = generate([s], fine, "solvable", k=k)
        if after.variant is None:
            continue
        before = replace(g, mode="vanilla", choice=vanilla, variant=g.candidates[vanilla.index])
        prior = logged_prior(s, pre.fcfg.future)
        left, _ = render_generation(s, before, prior, out / f".{s.id}.before.png")
        right, _ = render_generation(s, after, prior, out / f".{s.id}.after.png")
        a, b = Image.open(left).convert("RGB"), Image.open(right).convert("RGB")
        both = Image.new("RGB", (a.width + b.width, max(a.height, b.height)), "white")
        both.paste(a, (0, 0))
        both.paste(b, (a.width, 0))
        both.save(out / f"{s.id}.png")
        left.unlink()
        right.unlink()
        cases.append({"base_id": s.id, "png": f"{s.id}.png", "before": {"chosen": vanilla.index, "solvable": False,
                      "reason": vanilla.reason}, "after": {"chosen": after.choice.index if after.choice else -1,
                      "reason": after.choice.reason if after.choice else "", "solvable": True}})  # fmt: skip
        if len(cases) >= n:
            break
    _write_json(out / "cases.json", cases)
    return cases


def table2_markdown(doc: Mapping[str, Any]) -> str:
    """The Table-2 rows as a markdown table (one row per model and set)."""
    head = ("| model / set | scenarios | candidates | unsolvable | solvable rate | expert crash | mean min TTC (s) "
            "| APD (m) | FPD (m) | variance (m²) | log-replay crash | policy crash |")  # fmt: skip
    lines = [head, "|" + "---|" * 12]
    for key, r in doc["rows"].items():
        a = r.get("attack", {})
        pol = a.get("policy_crash_rate")
        lines.append(
            f"| {key} | {r['scenarios']} | {r['candidates']} | {r['unsolvable']} | {100 * r['solvable_rate']:.2f} % "
            f"| {100 * r['expert_crash_rate']:.2f} % | {r['min_ttc_s']:.3f} | {r['apd_m']:.3f} | {r['fpd_m']:.3f} "
            f"| {r['variance_m2']:.2f} | {100 * a.get('log_replay_crash_rate', float('nan')):.1f} % "
            f"| {'-' if pol is None else f'{100 * pol:.1f} %'} |"
        )
    return "\n".join(lines) + "\n"


def plot_min_ttc(rows: Mapping[str, Mapping[str, Any]], path: Path) -> Path:
    """Density of the candidates' min TTC per set, one line per model (the paper's min-TTC figure)."""
    sets = sorted({key.split("/")[1] for key in rows})
    fig, axes = _figure(max(len(sets), 1))
    edges = np.linspace(0.0, 10.0, 41)
    for ax, sname in zip(axes, sets, strict=False):
        for key, r in rows.items():
            if key.endswith("/" + sname) and r["min_ttc"]:
                ax.hist(np.clip(r["min_ttc"], 0, 10), bins=edges.tolist(), density=True, histtype="step", lw=1.5,
                        label=f"{key.split('/')[0]} (mean {r['min_ttc_s']:.2f} s)")  # fmt: skip
        ax.set_title(f"min TTC, {sname}", fontsize=9)
        ax.set_xlabel("s", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path


def _figure(n: int) -> tuple[Any, list[Any]]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3.2 * n, 3.0), dpi=100)
    FigureCanvasAgg(fig)
    return fig, [fig.add_subplot(1, n, i + 1) for i in range(n)]


def _plot_history(history: Sequence[Mapping[str, Any]], panels: Sequence[tuple[str, str]], path: Path) -> Path:
    """One panel per (history key, title): the key's value at every epoch that has it."""
    fig, axes = _figure(len(panels))
    for ax, (key, title) in zip(axes, panels, strict=True):
        rows = [r for r in history if key in r]
        ax.plot([r["epoch"] for r in rows], [r[key] for r in rows], marker="o", ms=3)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("epoch", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path


def plot_pretraining(history: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """Training loss, validation minADE / minFDE at K = 6 per epoch."""
    panels = [("train/loss", "train loss"), ("val/minADE@6", "val minADE@6 (m)"), ("val/minFDE@6", "val minFDE@6 (m)")]
    return _plot_history(history, panels, path)


def plot_dpo(history: Sequence[Mapping[str, Any]], path: Path) -> Path:
    """The paper's training-dynamics figure: loss, reward margin, held-out solvable rate, crash rate, min TTC."""
    panels = [
        ("loss", "DPO loss"),
        ("reward_margin", "reward margin"),
        ("heldout/solvable_rate", "solvable rate"),
        ("heldout/expert_crash_rate", "expert crash rate"),
        ("heldout/min_ttc_s", "mean min TTC (s)"),
    ]
    return _plot_history(history, panels, path)


def publish_model(run_dir: Path | str, results_dir: Path | str, names: Sequence[str]) -> list[Path]:
    """Copy `names` (files of the run dir that exist) into `results_dir`, each atomically; the paths written."""
    run, out = Path(run_dir), Path(results_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in names:
        src = run / name
        if src.is_file():
            written.append(copy_file(src, out / name))
    return written


def model_info(model: Forecaster) -> dict[str, Any]:
    """Sizes of a loaded model, for reports."""
    from alignadv.generator.model import parameter_count

    return {"parameters": parameter_count(model), "config": asdict(model.cfg)}


def tiny_config(config: ModelConfig | None = None) -> ModelConfig:
    """A small model for tests and smoke runs (same structure, fewer units)."""
    return replace(config or ModelConfig(), d_model=32, heads=2, encoder_layers=1, decoder_layers=1)


def torch_threads(n: int | None) -> None:
    """Limit torch's CPU threads (two jobs side by side on a 2-core machine)."""
    if n:
        torch.set_num_threads(n)


__all__ = [
    "BEST", "FINETUNED", "VAL_SEED_BASE", "base_split", "load_preferences", "model_info", "plot_dpo", "plot_min_ttc",
    "plot_pretraining", "publish_model", "real_scenarios", "run_evaluate", "run_finetune", "run_gallery",
    "run_pretrain", "save_preferences", "table2_markdown", "tiny_config", "torch_threads", "validation_scenarios",
]  # fmt: skip
