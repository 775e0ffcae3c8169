"""MetaDrive 0.4.3 ScenarioEnv throughput (the peer of benchmarks/bench_sim.py): steps/s and resets/s.

Run with the MetaDrive venv; bench_sim.py calls it as a subprocess and reads the JSON it prints::

    benchmarks/.venv-metadrive/bin/python benchmarks/metadrive/bench_metadrive.py \
        --data ../shared/data/scenarionet/waymo --data ../shared/data/scenarionet/nuscenes --split-size --steps 2000

Method (the reference note's, METADRIVE_SCENARIOENV.md): ScenarioEnv defaults (+ data_directory,
num_scenarios, use_render=False, log_level=ERROR), uniform random actions from --seed, scenario i =
reset(seed=i) cycling over the files, an episode ends at MetaDrive's done or at the last logged
frame (T - 1 steps). `steps_per_s` counts `env.step` time only, `steps_per_s_with_resets` the wall
time of the whole loop, `resets_per_s` = 1 / mean `env.reset` time. Offline (replay_check's patches).
"""

from __future__ import annotations

import argparse
import json
import logging
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
import replay_check as rc


def measure(env: Any, n_files: int, steps: int, seed: int) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    step_s = reset_s = 0.0
    done_steps = episodes = 0
    wall0 = time.perf_counter()
    while done_steps < steps:
        t0 = time.perf_counter()
        env.reset(seed=episodes % n_files)
        reset_s += time.perf_counter() - t0
        cap = int(env.engine.data_manager.current_scenario_length) - 1
        episodes += 1
        for _ in range(max(cap, 1)):
            t1 = time.perf_counter()
            _, _, term, trunc, _ = env.step(rng.uniform(-1.0, 1.0, size=2))
            step_s += time.perf_counter() - t1
            done_steps += 1
            if term or trunc or done_steps >= steps:
                break
    wall = time.perf_counter() - wall0
    return {
        "steps": done_steps,
        "episodes": episodes,
        "steps_per_s": done_steps / step_s,
        "steps_per_s_with_resets": done_steps / wall,
        "reset_s_mean": reset_s / episodes,
        "resets_per_s": episodes / reset_s,
        "mean_episode_length": done_steps / episodes,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", action="append", required=True, type=Path, help="folder of .pkl files (repeatable)")
    ap.add_argument("--split-size", action="store_true", help="layout-C fix (replay_check.py)")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    rc.patch_metadrive()
    rc.install_warning_counter(verbose=False)
    files: list[tuple[str, Path]] = []
    for d in args.data:
        files += rc.discover(d)[0]
    tmp = Path(tempfile.mkdtemp(prefix="md_bench_"))
    try:
        entries, failures = rc.prepare(files, tmp, args.split_size)
        from metadrive.envs.scenario_env import ScenarioEnv

        t0 = time.perf_counter()
        env = ScenarioEnv(
            dict(data_directory=str(tmp), num_scenarios=len(entries), use_render=False, log_level=logging.ERROR)
        )
        try:
            env.reset(seed=0)  # engine start-up and first map load, not counted
            startup = time.perf_counter() - t0
            out = measure(env, len(entries), args.steps, args.seed)
        finally:
            env.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out.update(
        files=len(entries),
        load_failures=[f["file"] for f in failures],
        startup_s=startup,
        versions=rc.versions(),
        config="ScenarioEnv defaults, random actions, cap T-1",
    )
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
