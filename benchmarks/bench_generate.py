"""Generation latency (issue 14): `generate()` for one scenario, and batched over 32 scenarios vs one at a time.

One scenario, solvable mode: features of its adversary candidate, the forecaster's K = 32 NMS futures, the 32
variants, the batched expert verdicts of all 32 (rule + search ensemble, `expert.evaluate`), CAT's score
against a 5-trajectory ego prior, the chosen variant. Timed per scenario over the test split of the default
synthesised set (one call per scenario; p50 / p99 and the per-stage breakdown; targets p50 <= 150 ms,
p99 <= 400 ms), after one warm-up call (numba kernels, torch). The peer in the same run: the same 32
scenarios generated one at a time vs in one batched call (scenarios/s of each). The model is the recorded
fine-tuned generator when present, else the pretrained one, else a freshly initialised model of the same
size (the timing does not depend on the weights; the result says which). Nothing is asserted about time.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from alignadv.generator.features import adversary_of
from alignadv.generator.generate import generate, logged_prior
from alignadv.generator.model import Forecaster
from alignadv.generator.train import load_model
from alignadv.scenario.synth.default_set import synth_split

ROOT = Path(__file__).resolve().parents[1]
MODELS = (ROOT / "results/generation/finetuned/finetuned.pt", ROOT / "results/generation/pretrained/best.pt")


def _model() -> tuple[Forecaster, str]:
    for path in MODELS:
        if path.is_file():
            return load_model(path), str(path.relative_to(ROOT))
    torch.manual_seed(0)
    return Forecaster().eval(), "untrained (no recorded model)"


def run(quick: bool = False) -> dict[str, Any]:
    torch.set_num_threads(1)
    model, which = _model()
    scenes = [s for s in synth_split(480, 0, "test") if adversary_of(s, model.fcfg) is not None]
    scenes = scenes[: 12 if quick else 64]
    priors = {s.id: np.repeat(logged_prior(s, model.fcfg.future), 5, axis=0) for s in scenes}  # 5 prior copies
    generate(scenes[:1], model, "solvable", priors=priors)  # warm-up: numba kernels, torch
    per: list[float] = []
    stages: dict[str, list[float]] = {k: [] for k in ("features", "forecast", "variants", "verdicts", "select")}
    for s in scenes:
        t0 = time.perf_counter()
        (g,) = generate([s], model, "solvable", priors=priors)
        per.append(time.perf_counter() - t0)
        for k in stages:
            stages[k].append(g.seconds[k])
    ms = np.asarray(per) * 1e3
    batch = scenes[: 8 if quick else 32]
    t0 = time.perf_counter()
    for s in batch:
        generate([s], model, "solvable", priors=priors)
    one = time.perf_counter() - t0
    t0 = time.perf_counter()
    generate(batch, model, "solvable", priors=priors)
    together = time.perf_counter() - t0
    p50, p99 = float(np.percentile(ms, 50)), float(np.percentile(ms, 99))
    speedup = one / together
    return {
        "model": which,
        "scenarios_timed": len(scenes),
        "k": model.cfg.k,
        "per_scenario_ms": {
            "p50": round(p50, 1),
            "p90": round(float(np.percentile(ms, 90)), 1),
            "p99": round(p99, 1),
            "max": round(float(ms.max()), 1),
        },
        "breakdown_ms_p50": {k: round(float(np.median(v)) * 1e3, 1) for k, v in stages.items()},
        "batched": {
            "scenarios": len(batch),
            "one_at_a_time_per_s": round(len(batch) / one, 2),
            "batched_per_s": round(len(batch) / together, 2),
            "speedup": round(speedup, 2),
        },
        "targets": {"p50_ms": 150, "p99_ms": 400, "met": p50 <= 150 and p99 <= 400},
        "headline": f"generate(), solvable, K = {model.cfg.k}: p50 {p50:.0f} ms, p99 {p99:.0f} ms per scenario "
        f"(targets 150 / 400); 32 batched {len(batch) / together:.1f}/s vs one at a time {len(batch) / one:.1f}/s "
        f"({speedup:.2f}x)",
    }
