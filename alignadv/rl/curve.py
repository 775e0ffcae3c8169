"""The learning curve of a training job: eval and train rows, saved as `curve.json` + `curve.png`.

`curve.json`: {"config": job config, "evals": [{env_steps, crash_rate, rc, reward, cost,
success_rate, out_of_road_rate, length, num_scenarios, eval_s, time}], "train": [{env_steps,
episode_return_mean, critic_loss, time_this_iter_s}]}; `eval_latest.json`: the per-scenario rows of
the newest evaluation. `curve.png`: crash rate, RC, success and reward on the eval split vs env steps.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

CURVE_FILE = "curve.json"
PLOT_FILE = "curve.png"
LATEST_FILE = "eval_latest.json"
PANELS = (
    ("crash_rate", "crash rate"),
    ("rc", "route completion (RC)"),
    ("success_rate", "success"),
    ("reward", "reward"),
)


@dataclass
class Curve:
    config: dict[str, Any]
    evals: list[dict[str, Any]] = field(default_factory=list)
    train: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def resume(cls, folder: str | Path, upto: int, config: dict[str, Any]) -> Curve:
        """The curve in `folder` cut to rows with env_steps <= `upto` (a fresh one if absent or upto == 0)."""
        path = Path(folder) / CURVE_FILE
        if upto <= 0 or not path.exists():
            return cls(config)
        doc = json.loads(path.read_text())
        keep = [[r for r in doc.get(k, []) if r["env_steps"] <= upto] for k in ("evals", "train")]
        return cls(config, keep[0], keep[1])

    def add_eval(self, row: Mapping[str, Any]) -> None:
        self.evals.append(dict(row))

    def add_train(self, row: Mapping[str, Any]) -> None:
        self.train.append({k: (None if v is None else float(v)) for k, v in row.items()})

    def save(self, folder: str | Path, latest_rows: list[dict[str, Any]] | None = None) -> list[Path]:
        """Write curve.json, curve.png (and eval_latest.json); returns the paths written."""
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        doc = {"config": self.config, "evals": self.evals, "train": self.train}
        paths = [_write_json(out / CURVE_FILE, doc)]
        if latest_rows is not None:
            paths.append(
                _write_json(out / LATEST_FILE, {"env_steps": self.evals[-1]["env_steps"], "rows": latest_rows})
            )
        if self.evals:
            paths.append(plot(self.evals, out / PLOT_FILE))
        return paths


def _write_json(path: Path, doc: Any) -> Path:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=1, default=float) + "\n")
    tmp.replace(path)
    return path


def plot(evals: list[dict[str, Any]], path: Path) -> Path:
    """Four panels of eval metrics vs env steps (k)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["env_steps"] / 1000 for r in evals]
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.2))
    for ax, (key, title) in zip(axes, PANELS, strict=True):
        ax.plot(steps, [r[key] for r in evals], marker="o")
        ax.set_title(title)
        ax.set_xlabel("env steps (k)")
        ax.grid(alpha=0.3)
    n = int(evals[-1].get("num_scenarios", 0))
    fig.suptitle(f"TD3 log replay, deterministic policy on the {n} eval scenarios")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
