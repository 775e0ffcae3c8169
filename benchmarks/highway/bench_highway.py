"""highway-env `highway-v0` throughput, the second peer of benchmarks/bench_sim.py (prints JSON).

Run with the highway venv (`bash benchmarks/highway/setup.sh`)::

    benchmarks/.venv-highway/bin/python benchmarks/highway/bench_highway.py --steps 1000

Config: ContinuousAction, Kinematics observation, 30 vehicles, 10 Hz (policy and simulation
frequency 10, one 0.1 s step per action), no rendering; uniform random actions from --seed.
`steps_per_s` counts `env.step` time only; `resets_per_s` = 1 / mean `env.reset` time.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

CONFIG = {
    "action": {"type": "ContinuousAction"},
    "observation": {"type": "Kinematics"},
    "vehicles_count": 30,
    "policy_frequency": 10,
    "simulation_frequency": 10,
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    import gymnasium as gym
    import highway_env  # noqa: F401  (registers highway-v0)
    import numpy as np

    env = gym.make("highway-v0", config=CONFIG)
    env.action_space.seed(args.seed)
    rng = np.random.default_rng(args.seed)
    step_s = reset_s = 0.0
    steps = episodes = 0
    while steps < args.steps:
        t0 = time.perf_counter()
        env.reset(seed=int(rng.integers(1 << 31)))
        reset_s += time.perf_counter() - t0
        episodes += 1
        done = False
        while not done and steps < args.steps:
            t1 = time.perf_counter()
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            step_s += time.perf_counter() - t1
            steps += 1
            done = term or trunc
    env.close()
    import importlib.metadata as md

    print(json.dumps({
        "steps": steps, "episodes": episodes, "steps_per_s": steps / step_s, "resets_per_s": episodes / reset_s,
        "reset_s_mean": reset_s / episodes, "config": CONFIG, "highway_env": md.version("highway-env"),
    }))  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
