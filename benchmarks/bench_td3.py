"""TD3 throughput: RLlib TD3 (`alignadv.rl`) vs the plain-PyTorch reference on Pendulum-v1, same run.

Each measurement runs in a fresh subprocess (so Ray starts cold and the plain TD3 runs without
Ray), alternating plain / RLlib, best of `reps`. Both train `steps` env steps with a 1 k random
warm-up and CAT's networks (2x256, batch 256, one update per env step after warm-up); reported
are env-steps/s and gradient-updates/s over the training loop (evaluation and set-up excluded):
- `plain_per_step`: the reference as CleanRL runs it (one update after every env step);
- `plain_rounds`: the reference with RLlib TD3's cadence (50 env steps, then 50 updates);
- `rllib`: RLlib TD3 with its default cadence (rollout_fragment_length 50, 1 local EnvRunner,
  1 local Learner), instrumented to split the time into env runner (env.step, module forward,
  RLlib's connectors/episode bookkeeping), replay buffer, learner (torch update vs RLlib's
  Learner overhead) and weight sync; plus Ray import/start-up time and memory.
The target is rllib / plain_per_step >= 0.70 in env-steps/s. Needs `ray[rllib]`; skipped otherwise.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
WARMUP = 1_000
ROUND = 50


def _mem_mb(pid: int) -> tuple[float, float]:
    """(RSS, PSS) of one process in MB; PSS splits shared pages between the processes sharing them."""
    rss = pss = 0.0
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            if line.startswith("Rss:"):
                rss = float(line.split()[1]) / 1024
            elif line.startswith("Pss:"):
                pss = float(line.split()[1]) / 1024
    except OSError:
        pass
    return rss, pss


def _descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = defaultdict(list)
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            children[int(fields[1])].append(int(stat.parent.name))
        except (OSError, IndexError, ValueError):
            continue
    out, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            out.append(child)
            todo.append(child)
    return out


def _tree_memory_mb() -> dict[str, float]:
    me = os.getpid()
    tree = [me, *_descendants(me)]
    mems = [_mem_mb(p) for p in tree]
    return {
        "driver_rss_mb": round(mems[0][0]),
        "tree_rss_mb": round(sum(m[0] for m in mems)),
        "tree_pss_mb": round(sum(m[1] for m in mems)),
        "processes": len(tree),
    }


def _timed(table: dict[str, float], key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            table[key] += time.perf_counter() - t

    return wrapper


def worker_plain(steps: int, train_every: int) -> dict[str, Any]:
    import torch

    from benchmarks import td3_reference

    torch.set_num_threads(1)
    args = td3_reference.Args(
        total_timesteps=steps, learning_starts=WARMUP, train_every=train_every, eval_every=10**9, eval_episodes=1
    )
    res = td3_reference.train(args, log=lambda _m: None)
    return {k: res[k] for k in ("env_steps", "num_updates", "train_s", "env_steps_per_s", "updates_per_s")}


def _instrument(algo: Any, t: dict[str, float]) -> None:
    """Wrap the parts of one training step with timers (bench-only; the library is untouched)."""
    runner = algo.env_runner
    runner.sample = _timed(t, "env_runner.sample", runner.sample)
    runner.env.step = _timed(t, "env_runner.env_step", runner.env.step)
    runner.module.forward_exploration = _timed(t, "env_runner.module_forward", runner.module.forward_exploration)
    algo.replay.add = _timed(t, "replay.add", algo.replay.add)
    algo.replay.sample = _timed(t, "replay.sample", algo.replay.sample)
    algo.learner_group.update = _timed(t, "learner_group.update", algo.learner_group.update)
    learner = algo.learner_group._learner
    learner._possibly_compiled_update = _timed(t, "learner.torch_update", learner._possibly_compiled_update)
    algo.env_runner_group.sync_weights = _timed(t, "sync_weights", algo.env_runner_group.sync_weights)


def _breakdown(t: dict[str, float], total: float) -> dict[str, float]:
    """Shares of the training-loop time; `*_overhead` = RLlib's machinery around the real work."""
    parts = {
        "env.step": t["env_runner.env_step"],
        "module_forward": t["env_runner.module_forward"],
        "env_runner_overhead": t["env_runner.sample"] - t["env_runner.env_step"] - t["env_runner.module_forward"],
        "replay_buffer": t["replay.add"] + t["replay.sample"],
        "torch_update": t["learner.torch_update"],
        "learner_overhead": t["learner_group.update"] - t["learner.torch_update"],
        "weight_sync": t["sync_weights"],
    }
    parts["rest (training_step, metrics, iteration)"] = total - sum(parts.values())
    return {k: round(v / total, 3) for k, v in parts.items()}


def worker_rllib(steps: int) -> dict[str, Any]:
    t0 = time.perf_counter()
    import ray

    import_s = time.perf_counter() - t0
    from alignadv.rl.config import PENDULUM_HYPERPARAMS
    from alignadv.rl.td3 import TD3Config
    from alignadv.rl.train import init_ray, train

    import_rllib_s = time.perf_counter() - t0 - import_s

    mem_before = _tree_memory_mb()
    init_s = init_ray(num_cpus=2)
    mem_ray = _tree_memory_mb()
    t1 = time.perf_counter()
    hp = PENDULUM_HYPERPARAMS.replace(warmup_steps=WARMUP, total_steps=steps)
    config = TD3Config.from_hyperparams(hp).environment("Pendulum-v1").env_runners(num_env_runners=0)
    algo = config.build_algo()
    build_s = time.perf_counter() - t1
    timers: dict[str, float] = defaultdict(float)
    _instrument(algo, timers)
    started = time.perf_counter()
    train(algo, total_env_steps=steps)
    train_s = time.perf_counter() - started
    updates = int(algo.learner_group._learner.num_critic_updates["default_policy"])
    out = {
        "env_steps": algo.env_steps,
        "num_updates": updates,
        "train_s": train_s,
        "env_steps_per_s": algo.env_steps / train_s,
        "updates_per_s": updates / train_s,
        "time_shares": _breakdown(timers, train_s),
        "ray": {
            "import_ray_s": round(import_s, 2),
            "import_rllib_and_td3_s": round(import_rllib_s, 2),
            "ray_init_s": round(init_s, 2),
            "build_algo_s": round(build_s, 2),
            "memory_before_ray": mem_before,
            "memory_after_ray_init": mem_ray,
            "memory_after_training": _tree_memory_mb(),
        },
    }
    algo.stop()
    ray.shutdown()
    return out


def _spawn(kind: str, steps: int, train_every: int = 1) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "benchmarks.bench_td3", "--worker", kind, "--steps", str(steps)]
    cmd += ["--train-every", str(train_every)]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, check=False)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("{")]
    if proc.returncode != 0 or not lines:
        raise RuntimeError(f"{kind} worker failed ({proc.returncode}): {proc.stderr[-2000:]}")
    return json.loads(lines[-1])


def _best(runs: list[dict[str, Any]]) -> dict[str, Any]:
    best = max(runs, key=lambda r: r["env_steps_per_s"])
    return best | {"env_steps_per_s_all": [round(r["env_steps_per_s"], 1) for r in runs]}


def run(quick: bool = False) -> dict[str, Any]:
    if importlib.util.find_spec("ray") is None:
        return {"skipped": "ray is not installed here (pip install 'ray[rllib]==2.61.0')"}
    steps, reps = (2_000, 1) if quick else (6_000, 2)
    runs: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for _ in range(reps):
        runs["plain_per_step"].append(_spawn("plain", steps, train_every=1))
        runs["rllib"].append(_spawn("rllib", steps))
        runs["plain_rounds"].append(_spawn("plain", steps, train_every=ROUND))
    best = {k: _best(v) for k, v in runs.items()}
    ratio = best["rllib"]["env_steps_per_s"] / best["plain_per_step"]["env_steps_per_s"]
    ratio_matched = best["rllib"]["env_steps_per_s"] / best["plain_rounds"]["env_steps_per_s"]
    ray_info = best["rllib"]["ray"]
    ray_mb = ray_info["memory_after_ray_init"]["tree_pss_mb"] - ray_info["memory_before_ray"]["tree_pss_mb"]
    return {
        "headline": (
            f"RLlib/plain env-steps/s {ratio:.2f} (matched cadence {ratio_matched:.2f}, target >= 0.70); "
            f"ray.init {ray_info['ray_init_s']} s, +{ray_mb} MB PSS"
        ),
        "env": "Pendulum-v1",
        "steps_per_run": steps,
        "warmup_steps": WARMUP,
        "reps": reps,
        "ratio_env_steps_per_s": round(ratio, 3),
        "ratio_env_steps_per_s_matched_cadence": round(ratio_matched, 3),
        "ratio_updates_per_s": round(best["rllib"]["updates_per_s"] / best["plain_per_step"]["updates_per_s"], 3),
        "meets_target": ratio >= 0.70,
        "runs": best,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--worker", choices=["plain", "rllib"], required=True)
    parser.add_argument("--steps", type=int, required=True)
    parser.add_argument("--train-every", type=int, default=1)
    args = parser.parse_args()
    out = worker_plain(args.steps, args.train_every) if args.worker == "plain" else worker_rllib(args.steps)
    print(json.dumps(out, default=float), flush=True)


if __name__ == "__main__":
    main()
