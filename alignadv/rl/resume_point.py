"""Small, committable resume points of a TD3 job, and how a job is built fresh or resumed.

A full RLlib checkpoint of a long run carries the replay buffer (~(2D + A + 2)·4 B per row, ~0.9 GB
at 1e6 rows of the 112-float "cat" observation); it stays under `run_dir/checkpoints/` (gitignored).
A *resume point* (`resume_point/`, ~4 MB; written into the run dir at every evaluation, and into
the job's recorded `results_dir` when publishing) keeps what cannot be re-collected:
- `state.pt`: the learner group's state (actor, twin critics, their targets, both Adam states, the
  critic-update counter that phases the policy delay), as torch tensors (`weights_only` load);
- `counters.json`: env steps, fractional updates owed, iteration, the job config.

Resuming from it (`build(..., resume=True)` when `run_dir` has no full checkpoint) LOSES, exactly:
the replay buffer contents (re-filled with `job.refill_steps` env steps of the restored policy with
exploration noise σ, stored but not counted in the training step count and with no updates in
between); the replay sampler's and the env's RNG state (re-seeded from the job's seed); the envs'
episodes in progress; RLlib's metric windows. The step count, update count and policy-delay phase
continue exactly. The training curve is continued from `curve.json` (entries past the resume step
are dropped).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

DIRNAME = "resume_point"
STATE_FILE = "state.pt"
COUNTERS_FILE = "counters.json"


def _to_torch(tree: Any) -> Any:
    if isinstance(tree, dict):
        return {k: _to_torch(v) for k, v in tree.items()}
    if isinstance(tree, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(tree))
    return tree


def save(algo: Any, folder: str | Path, job: Any) -> Path:
    """Write the resume point of `algo` to `folder` atomically (tmp folder + rename)."""
    out = Path(folder)
    tmp = out.with_name(f".tmp-{out.name}")
    tmp.mkdir(parents=True, exist_ok=True)
    torch.save(_to_torch(algo.learner_group.get_state()), tmp / STATE_FILE)
    counters = {
        "env_steps": int(algo.env_steps),
        "updates_owed": float(algo._updates_owed),
        "iteration": int(algo.iteration),
        "job": job.to_dict(),
    }
    (tmp / COUNTERS_FILE).write_text(json.dumps(counters, indent=2, default=str) + "\n")
    if out.exists():
        old = out.with_name(f".old-{out.name}")
        out.rename(old)
        tmp.rename(out)
        for f in old.iterdir():
            f.unlink()
        old.rmdir()
    else:
        tmp.rename(out)
    return out


def restore(algo: Any, folder: str | Path) -> int:
    """Load a resume point into a freshly built `algo`; returns its env-step count (buffer still empty)."""
    folder = Path(folder)
    state = torch.load(folder / STATE_FILE, map_location="cpu", weights_only=True)
    counters = json.loads((folder / COUNTERS_FILE).read_text())
    algo.learner_group.set_state(state)
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group, inference_only=True)
    algo.env_steps = int(counters["env_steps"])
    algo._updates_owed = float(counters["updates_owed"])
    algo._iteration = int(counters["iteration"])
    return algo.env_steps


def refill(algo: Any, steps: int) -> int:
    """Collect >= `steps` env steps with the current exploring policy into the replay buffer (no updates)."""
    from ray.rllib.execution.rollout_ops import synchronous_parallel_sample

    from alignadv.rl.episodes import episodes_to_transitions

    added = 0
    while added < steps:
        episodes = synchronous_parallel_sample(
            worker_set=algo.env_runner_group, concat=True, random_actions=False, _uses_new_env_runners=True
        )
        rows = episodes_to_transitions(episodes, env_unit_bounds=None)
        if rows:
            algo.replay.add(**rows)
            added += len(rows["rewards"])
    # Drop the runners' metrics of the refill, or the next `train()` counts these steps as its own.
    algo.env_runner_group.foreach_env_runner(lambda runner: runner.get_metrics(), local_env_runner=True)
    return added


def build(config: Any, job: Any, *, resume: bool, log: Callable[[str], None] = print) -> tuple[Any, str, Path]:
    """A TD3 for `job`: fresh, or (with `resume`) restored from the most advanced of: the newest full
    checkpoint in the run dir, the run dir's resume point, the recorded `results_dir`'s resume point
    (ties in that order). Returns (algo, source, curve folder) with source "fresh",
    "checkpoint:<path>" or "resume_point:<path> (+N refill steps)"; the curve folder is where the
    curve to continue lives. Reading a recorded resume point never writes to its folder.
    """
    from alignadv.rl.train import checkpoint_dirs

    run_dir = Path(job.run_dir)
    algo = config.build_algo()
    if not resume:
        return algo, "fresh", run_dir
    candidates: list[tuple[int, int, Path]] = []
    full = checkpoint_dirs(run_dir)
    if full:
        candidates.append((int(full[-1].name.removeprefix("step_")), 2, full[-1]))
    folders = [(1, run_dir / DIRNAME)] + ([(0, Path(job.results_dir) / DIRNAME)] if job.results_dir else [])
    for rank, folder in folders:
        steps = _point_steps(folder)
        if steps >= 0:
            candidates.append((steps, rank, folder))
    if not candidates:
        log(f"--resume: nothing to resume in {run_dir} or the job's results_dir; starting fresh")
        return algo, "fresh", run_dir
    _, rank, path = max(candidates)
    curve_dir = run_dir if rank > 0 or not job.results_dir else Path(job.results_dir)
    if rank > 0 and not (run_dir / "curve.json").exists() and job.results_dir:
        curve_dir = Path(job.results_dir)
    if rank == 2:
        algo.restore_from_path(path)
        return algo, f"checkpoint:{path}", curve_dir
    restore(algo, path)
    log(f"resume point at {algo.env_steps} env steps; re-filling the replay buffer ({job.refill_steps} steps)")
    added = refill(algo, job.refill_steps) if algo.env_steps > 0 else 0
    return algo, f"resume_point:{path} (+{added} refill steps)", curve_dir


def _point_steps(point: Path) -> int:
    counters = point / COUNTERS_FILE
    return int(json.loads(counters.read_text())["env_steps"]) if counters.exists() else -1
