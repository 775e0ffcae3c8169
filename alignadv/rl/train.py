"""Run TD3 to an exact env-step count with periodic checkpoints, resuming where a run stopped.

`init_ray` starts a local Ray the way this machine needs (1 torch thread per process, no
dashboard). `build_or_resume` builds a `TD3` from its config and restores the newest checkpoint
in `run_dir/checkpoints/` if there is one. `train` calls `algo.train()` until
`algo.env_steps >= total_env_steps`; every iteration samples the same number of steps
(`min_sample_timesteps_per_iteration`, rounded up to whole sampling rounds), so an interrupted
and resumed run stops at the same step count as an uninterrupted one. Work done after the last
checkpoint of an interrupted run is redone (its env steps are not counted twice).
Checkpoints are written to a temporary folder and renamed into place (`step_<env steps>`).
"""

from __future__ import annotations

import json
import logging
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import torch

from alignadv.rl.td3 import TD3, TD3Config

CHECKPOINTS = "checkpoints"
POLICIES = "policies"
"""Sub-folder of a run holding its dense policy-bundle series (`policy_every_steps`)."""
KEEP_CHECKPOINTS = 2


def init_ray(num_cpus: int = 2, **kwargs: Any) -> float:
    """Start (or join) a local Ray; returns the start-up time in seconds (its own logs at WARNING)."""
    import ray

    torch.set_num_threads(1)
    started = time.perf_counter()
    if not ray.is_initialized():
        ray.init(
            num_cpus=num_cpus, include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING, **kwargs
        )
    return time.perf_counter() - started


def checkpoint_dirs(run_dir: str | Path) -> list[Path]:
    """Finished checkpoints of a run, oldest first."""
    root = Path(run_dir) / CHECKPOINTS
    return sorted(root.glob("step_*"), key=lambda p: int(p.name.removeprefix("step_"))) if root.is_dir() else []


def save_checkpoint(algo: TD3, run_dir: str | Path) -> Path:
    """Write `run_dir/checkpoints/step_<n>` atomically; keep the newest `KEEP_CHECKPOINTS`."""
    root = Path(run_dir) / CHECKPOINTS
    final = root / f"step_{algo.env_steps:010d}"
    tmp = root / f".tmp-{final.name}"
    shutil.rmtree(tmp, ignore_errors=True)
    if not final.exists():
        algo.save_to_path(tmp)
        tmp.rename(final)
    for old in checkpoint_dirs(run_dir)[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(old, ignore_errors=True)
    return final


def build_or_resume(config: TD3Config, run_dir: str | Path | None = None) -> TD3:
    """A TD3 built from `config`, restored from the newest checkpoint in `run_dir` if any."""
    algo = config.build_algo()
    existing = checkpoint_dirs(run_dir) if run_dir is not None else []
    if existing:
        algo.restore_from_path(existing[-1])
    return algo


def train(
    algo: TD3,
    *,
    total_env_steps: int,
    run_dir: str | Path | None = None,
    checkpoint_every_steps: int | None = None,
    eval_every_steps: int | None = None,
    evaluate: Callable[[TD3], dict[str, Any]] | None = None,
    log: Callable[[dict[str, Any]], None] | None = None,
    policy_every_steps: int | None = None,
    policy_meta: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Train until `total_env_steps`; returns one record per iteration (and eval results on boundaries).

    Records are also appended to `run_dir/progress.jsonl`. Evaluations run whenever the step
    count crosses a multiple of `eval_every_steps`; checkpoints likewise for `checkpoint_every_steps`
    and once at the end; policy bundles (`run_dir/policies/step_<n>`, with `policy_meta`) for
    `policy_every_steps`.
    """
    records: list[dict[str, Any]] = []
    progress = Path(run_dir) / "progress.jsonl" if run_dir is not None else None
    while algo.env_steps < total_env_steps:
        before = algo.env_steps
        result = algo.train()
        record = _record(algo, result)
        if evaluate is not None and eval_every_steps and _crossed(before, algo.env_steps, eval_every_steps):
            record["eval"] = evaluate(algo)
        if run_dir is not None and checkpoint_every_steps and _crossed(before, algo.env_steps, checkpoint_every_steps):
            record["checkpoint"] = str(save_checkpoint(algo, run_dir))
        if run_dir is not None and policy_every_steps and _crossed(before, algo.env_steps, policy_every_steps):
            path = Path(run_dir) / POLICIES / f"step_{algo.env_steps:08d}"
            record["policy"] = str(algo.export_policy_bundle(path, meta=dict(policy_meta or {})))
        records.append(record)
        if progress is not None:
            progress.parent.mkdir(parents=True, exist_ok=True)
            with progress.open("a") as f:
                f.write(json.dumps(record, default=float) + "\n")
        if log is not None:
            log(record)
    if run_dir is not None:
        save_checkpoint(algo, run_dir)
    return records


def _crossed(before: int, after: int, every: int) -> bool:
    return after // every > before // every


def env_stats(algo: TD3) -> dict[str, float]:
    """Crash rate and RC of the training envs' last finished episodes (`AlignADVVectorEnv.episode_stats`;
    {} for other envs or before the first episode ends). Reads the local EnvRunner's env."""
    try:
        env = algo.env_runner_group.local_env_runner.env.unwrapped
    except AttributeError:
        return {}
    stats = getattr(env, "episode_stats", None)
    return dict(stats()) if callable(stats) else {}


def _record(algo: TD3, result: dict[str, Any]) -> dict[str, Any]:
    runners = result.get("env_runners", {})
    learner = result.get("learners", {}).get("default_policy", {})
    stats = env_stats(algo)
    return {
        "env_steps": algo.env_steps,
        "iteration": algo.iteration,
        "episode_return_mean": runners.get("episode_return_mean"),
        "critic_loss": learner.get("critic_loss"),
        "num_critic_updates": learner.get("num_critic_updates"),
        "time_this_iter_s": result.get("time_this_iter_s"),
        "train_crash_rate": stats.get("crash_rate"),
        "train_rc": stats.get("rc"),
    }
