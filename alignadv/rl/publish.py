"""Publishing a run: copy its outputs from `runs/...` into a recorded results folder, explicitly.

A training run writes only under its run dir (`runs/...`, gitignored). The recorded results that
later sessions build on (`results/rl/log_replay/`, `results/experts/e1/`, ...) change only when a
person asks for it: `alignadv train --publish` (or `--results-dir DIR`) publishes after every
evaluation, `alignadv publish RUN_DIR [--to DIR]` once afterwards. Publishing copies `PUBLISHED`
from the run dir; each file is written under a temporary name and renamed into place, each folder
built beside its target and swapped in, so a killed publish leaves every item old or new, never
half-written. Other files in the results folder (its README) are never touched.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from alignadv.errors import RunDirError

PUBLISHED = ("curve.json", "curve.png", "eval_latest.json", "resume_point", "bundle")
"""What a results folder records of a run (the rest of the run dir stays under runs/)."""
REQUIRED = ("curve.json", "bundle")


def recorded_results_dir(run_dir: str | Path) -> str | None:
    """The `job.results_dir` the run's config names (from its curve.json), or None."""
    path = Path(run_dir) / "curve.json"
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    value = doc.get("config", {}).get("results_dir") if isinstance(doc, dict) else None
    return value if isinstance(value, str) else None


def publish_run(run_dir: str | Path, results_dir: str | Path) -> list[Path]:
    """Copy the run's `PUBLISHED` items into `results_dir` (each atomically); returns the paths written.

    Raises RunDirError when the run has no curve or bundle yet, or when the two folders overlap.
    """
    run, out = Path(run_dir).resolve(), Path(results_dir).resolve()
    missing = [name for name in REQUIRED if not (run / name).exists()]
    if missing:
        raise RunDirError(
            f"{run_dir}: nothing to publish yet (no {' or '.join(missing)}; a run writes them at its first eval)"
        )
    if out == run or out.is_relative_to(run) or run.is_relative_to(out):
        raise RunDirError(f"cannot publish {run_dir} into {results_dir}: one folder contains the other")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in PUBLISHED:
        src = run / name
        if src.is_dir():
            written.append(_replace_dir(src, out / name))
        elif src.is_file():
            written.append(copy_file(src, out / name))
    return written


def copy_file(src: Path, target: Path) -> Path:
    """Copy file `src` to `target` under a temporary name beside it, then rename it into place (atomic)."""
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    shutil.copy2(src, tmp)
    os.replace(tmp, target)
    return target


def _replace_dir(src: Path, target: Path) -> Path:
    """Copy folder `src` to `target`: built beside it, then swapped in (the old one removed last)."""
    tmp = target.with_name(f".{target.name}.partial-{os.getpid()}")
    old = target.with_name(f".{target.name}.old-{os.getpid()}")
    for leftover in (tmp, old):
        shutil.rmtree(leftover, ignore_errors=True)
    shutil.copytree(src, tmp)
    if target.exists():
        target.rename(old)
    tmp.rename(target)
    shutil.rmtree(old, ignore_errors=True)
    return target
