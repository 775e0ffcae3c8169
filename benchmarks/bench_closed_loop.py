"""The learner's env-steps/s with the full closed loop on vs plain log-replay training (issue 15; target >= 0.8x).

Both runs train the same TD3 job (configs/td3_log_replay.yaml, the default synthesised training split of 382
scenarios, warm-up 1,000 steps, no evaluation but the initial one) for the same env steps, one after the other
in this run, on this machine:

- plain: `alignadv train` (uniform sampling over the split, no services);
- closed loop: `alignadv up --until-learner-done` — redis-server, MLflow server, 2 evaluator workers, the
  generator and predictor servers, the coordinator (re-weighting every 2,000 steps) and the learner with the
  capability sampler and the trigger schedule (T_max such that ρ reaches ρ_min at a quarter of the run, so most
  of the measured steps fire generation requests) — every service sharing the same two cores.

The rate is env steps / the training iterations' own time (RLlib's time_this_iter_s) after the warm-up, read
from each run's curve.json: start-up, library seeding and the evaluation are excluded from both.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
ALIGNADV = str(Path(sys.executable).with_name("alignadv"))
WARMUP = 1_000
SUMMARY_KEYS = (
    "episodes",
    "episodes_adversarial",
    "triggers",
    "generation_misses",
    "variants_generated",
    "weight_versions",
)
OVERRIDES = [f"td3.warmup_steps={WARMUP}", "td3.eval_every_steps=1000000"]


def _rate(curve: Path) -> dict[str, float]:
    rows = [r for r in json.loads(curve.read_text())["train"] if r["env_steps"] > WARMUP]
    steps = rows[-1]["env_steps"] - WARMUP if rows else 0.0
    seconds = sum(float(r["time_this_iter_s"]) for r in rows)
    return {"env_steps": steps, "train_s": round(seconds, 2), "env_steps_per_s": round(steps / seconds, 2)}


def run(quick: bool = False) -> dict[str, Any]:
    steps = 3_000 if quick else 6_000
    sets = [x for o in OVERRIDES for x in ("--set", o)]
    with tempfile.TemporaryDirectory() as tmp:
        env = os.environ | {"CI": "true"}
        plain_dir = Path(tmp) / "plain"
        subprocess.run(
            [ALIGNADV, "train", "--config", "configs/td3_log_replay.yaml", "--steps", str(steps), "--run-dir",
             str(plain_dir), "--set", f"job.tracking_uri=sqlite:///{tmp}/plain.db", *sets],
            cwd=ROOT, env=env, check=True, capture_output=True, timeout=3600,
        )  # fmt: skip
        plain = _rate(plain_dir / "curve.json")
        loop_dir = Path(tmp) / "loop"
        out = subprocess.run(
            [ALIGNADV, "up", "--run-dir", str(loop_dir), "--steps", str(steps), "--every", "2000", "--t-max",
             str(steps // 2), *sets, "--until-learner-done", "--json"],
            cwd=ROOT, env=env, check=True, capture_output=True, text=True, timeout=3600,
        )  # fmt: skip
        loop = _rate(loop_dir / "learner" / "curve.json")
        summary = json.loads(out.stdout)
    ratio = loop["env_steps_per_s"] / plain["env_steps_per_s"]
    return {
        "steps": steps,
        "plain_log_replay": plain,
        "closed_loop": loop,
        "closed_loop_vs_plain": round(ratio, 3),
        "target": 0.8,
        "met": ratio >= 0.8,
        "closed_loop_summary": {k: summary[k] for k in SUMMARY_KEYS},
    }
