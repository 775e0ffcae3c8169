"""Correctness check: RLlib TD3 (`alignadv.rl`) and the plain-PyTorch reference both solve Pendulum-v1.

Both train for 30 k env steps per seed with CAT's TD3 hyperparameters except a 1 k random
warm-up (instead of 10 k; `PENDULUM_HYPERPARAMS`), and are evaluated with the same function
(`td3_reference.evaluate`: 10 deterministic episodes, seeds 10_000+seed+i) every 2 k steps.
Pass: the final mean return is >= -250 for every seed and both implementations.
Writes results/rl/pendulum/{curves.json, curves.png, README.md}.

    /work/rlvenv/bin/python -m benchmarks.td3_pendulum            # 3 seeds, ~25 min on 2 busy cores
    /work/rlvenv/bin/python -m benchmarks.td3_pendulum --seeds 0 --steps 4000   # smoke
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks import td3_reference

OUT = Path(__file__).resolve().parents[1] / "results" / "rl" / "pendulum"
PASS_RETURN = -250.0


def run_reference(seed: int, steps: int, warmup: int, eval_every: int) -> dict[str, Any]:
    args = td3_reference.Args(seed=seed, total_timesteps=steps, learning_starts=warmup, eval_every=eval_every)
    return td3_reference.train(args, log=lambda m: print("[reference]", m, flush=True))


def rllib_policy(algo: Any) -> Any:
    """obs[B, D] -> env-unit actions via the EnvRunner's (synced, inference-only) TD3 module."""
    import torch

    module = algo.get_module()
    low, high = algo._action_bounds

    def policy(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            a = module.forward_inference({"obs": torch.from_numpy(obs)})["actions"].numpy()
        return low + (a + 1.0) * 0.5 * (high - low)

    return policy


def run_rllib(seed: int, steps: int, warmup: int, eval_every: int) -> dict[str, Any]:
    from alignadv.rl.config import PENDULUM_HYPERPARAMS
    from alignadv.rl.td3 import TD3Config
    from alignadv.rl.train import init_ray, train

    init_ray()
    hp = PENDULUM_HYPERPARAMS.replace(seed=seed, warmup_steps=warmup, total_steps=steps)
    config = TD3Config.from_hyperparams(hp).environment("Pendulum-v1").env_runners(num_env_runners=0)
    algo = config.build_algo()
    curve: list[tuple[int, float]] = []
    eval_s = 0.0

    def evaluate(a: Any) -> dict[str, Any]:
        nonlocal eval_s
        t = time.perf_counter()
        ret = td3_reference.evaluate(rllib_policy(a), "Pendulum-v1", 10, seed)
        eval_s += time.perf_counter() - t
        curve.append((a.env_steps, ret))
        print(f"[rllib] seed={seed} step={a.env_steps} eval_return={ret:.1f}", flush=True)
        return {"return_mean": ret}

    started = time.perf_counter()
    train(algo, total_env_steps=steps, eval_every_steps=eval_every, evaluate=evaluate)
    train_s = time.perf_counter() - started - eval_s
    updates = int(algo.learner_group._learner.num_critic_updates["default_policy"])
    algo.stop()
    return {
        "curve": curve,
        "final_return": curve[-1][1],
        "env_steps": algo.env_steps,
        "num_updates": updates,
        "train_s": train_s,
        "env_steps_per_s": algo.env_steps / train_s,
        "updates_per_s": updates / train_s,
    }


def plot(results: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for impl, color in (("reference", "tab:blue"), ("rllib", "tab:orange")):
        for i, (seed, res) in enumerate(sorted(results[impl].items())):
            steps, returns = zip(*res["curve"], strict=True)
            ax.plot(steps, returns, color=color, alpha=0.8, label=f"{impl}" if i == 0 else None, marker=".")
            ax.annotate(f"s{seed}", (steps[-1], returns[-1]), fontsize=7, color=color)
    ax.axhline(PASS_RETURN, color="grey", ls="--", lw=1, label=f"pass ({PASS_RETURN:.0f})")
    ax.set(xlabel="env steps", ylabel="mean eval return (10 episodes)", title="TD3 on Pendulum-v1")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--steps", type=int, default=30_000)
    parser.add_argument("--warmup", type=int, default=1_000)
    parser.add_argument("--eval-every", type=int, default=2_000)
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    results: dict[str, dict[str, Any]] = {"reference": {}, "rllib": {}}
    for seed in args.seeds:
        results["reference"][str(seed)] = run_reference(seed, args.steps, args.warmup, args.eval_every)
        results["rllib"][str(seed)] = run_rllib(seed, args.steps, args.warmup, args.eval_every)
    passed = all(r["final_return"] >= PASS_RETURN for impl in results.values() for r in impl.values())
    args.out.mkdir(parents=True, exist_ok=True)
    doc = {"command": "python -m benchmarks.td3_pendulum " + " ".join(argv or sys.argv[1:]), "args": vars(args)}
    doc |= {"pass_return": PASS_RETURN, "passed": passed, "results": results}
    (args.out / "curves.json").write_text(json.dumps(doc, indent=2, default=str) + "\n")
    plot(results, args.out / "curves.png")
    for impl, per_seed in results.items():
        for seed, r in per_seed.items():
            print(f"{impl:9s} seed={seed} final={r['final_return']:8.1f} env_steps/s={r['env_steps_per_s']:.0f}")
    print("PASS" if passed else "FAIL")
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
