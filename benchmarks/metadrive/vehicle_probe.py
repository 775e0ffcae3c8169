"""Probe MetaDrive 0.4.3's ego vehicle response, for the simulator's vehicle model (`alignadv/sim/vehicle.py`).

Reference tool only: run it with the MetaDrive venv (``benchmarks/.venv-metadrive/bin/python``); the
``alignadv`` package never imports MetaDrive. Uses ``replay_check.py``'s offline patches.

    vehicle_probe.py grid OUT.json.gz              # step inputs: speeds x steering x throttle, ramps, random
    vehicle_probe.py sequences IN.json OUT.json.gz # open-loop replay of recorded action sequences on real files

``grid``: ScenarioEnv on one real file (nuScenes scene-0553, a wide area where the ego starts at rest)
with ``no_traffic=True`` and the ego's engine / brake forces pinned to 800 N / 130 N·s (the means of
MetaDrive's per-vehicle draws, which our simulator uses). Every run follows one protocol that our side
repeats exactly (``benchmarks/bench_vehicle.py``): reset, 10 steps of [0, 0] (the spawn drop settles),
``set_velocity`` to v0 along the heading, then the run's actions. Recorded per step after each action:
reported position x, y (m, MetaDrive frame), heading (rad), velocity vx, vy (m/s, world), the body's yaw
rate (rad/s) and speed (m/s).

``sequences``: IN.json is ``{"runs": [{"name", "file", "actions": [[steer, throttle], ...]}]}`` (written by
``transfer_check.sh``); each run resets ScenarioEnv on that real file alone (seed 0, no traffic, forces
pinned), so the ego starts from MetaDrive's own spawn (logged pose and velocity, z = 0), and replays the
actions open loop. Rows as above, plus the file-frame offset MetaDrive re-centred the scenario by.
"""

from __future__ import annotations

import gzip
import json
import logging
import math
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
import replay_check as rc

DATA = Path(__file__).resolve().parents[3] / "shared" / "data" / "scenarionet"
GRID_FILE = DATA / "nuscenes" / "sd_nuscenes_v1.0-mini_scene-0553.pkl"
FORCES = {"max_engine_force": 800.0, "max_brake_force": 130.0}
SETTLE_STEPS = 10
SPEEDS = (0.0, 3.0, 6.0, 10.0, 15.0, 20.0, 25.0)
STEERS = (-1.0, -0.5, -0.2, -0.05, 0.0, 0.05, 0.2, 0.5, 1.0)
THROTTLES = (-0.3, 0.0, 0.5)
GRID_STEPS = 30


def grid_plans(seed: int = 0) -> list[dict[str, Any]]:
    """Every grid run: name, kind, v0 (m/s after settling) and actions (the same list our side replays)."""
    plans: list[dict[str, Any]] = []
    for v0 in SPEEDS:
        for s in STEERS:
            for t in THROTTLES:
                plans.append({"name": f"step_v{v0:g}_s{s:g}_t{t:g}", "kind": "step", "v0": v0,
                              "actions": [[s, t]] * GRID_STEPS})  # fmt: skip
    for v0 in (5.0, 10.0, 15.0):
        ramp = [[-1.0 + 2.0 * k / 39.0, 0.0] for k in range(40)]
        plans.append({"name": f"steer_ramp_v{v0:g}", "kind": "ramp", "v0": v0, "actions": ramp})
        late = [[0.0, 0.0]] * 5 + [[0.4, 0.0]] * 25
        plans.append({"name": f"steer_step_late_v{v0:g}", "kind": "ramp", "v0": v0, "actions": late})
    plans.append({"name": "throttle_ramp", "kind": "ramp", "v0": 0.0,
                  "actions": [[0.0, -1.0 + 2.0 * k / 59.0] for k in range(60)]})  # fmt: skip
    rng = np.random.default_rng(seed)
    for k in range(24):
        v0 = float(rng.uniform(0.0, 20.0))
        steer = rng.uniform(-1.0, 1.0, 60)
        if k % 2:  # smooth steering (a moving average) half of the time
            steer = np.convolve(steer, np.ones(5) / 5.0, mode="same") * 2.0
        throttle = np.clip(rng.normal(0.2, 0.5, 60), -1.0, 1.0)
        acts = np.clip(np.stack([steer, throttle], axis=1), -1.0, 1.0).round(4).tolist()
        plans.append({"name": f"random_{k:02d}", "kind": "random", "v0": round(v0, 3), "actions": acts})
    return plans


def _env(files: list[Path]) -> tuple[Any, Path]:
    rc.patch_metadrive()
    rc.install_warning_counter(verbose=False)
    tmp = Path(tempfile.mkdtemp(prefix="md_vehicle_probe_"))
    entries, failures = rc.prepare([(p.name, p) for p in files], tmp, True)
    if failures:
        raise SystemExit(f"vehicle_probe: could not load {failures}")
    from metadrive.envs.scenario_env import ScenarioEnv

    cfg = dict(data_directory=str(tmp), num_scenarios=len(entries), use_render=False, log_level=logging.ERROR,
               no_traffic=True)  # fmt: skip
    return ScenarioEnv(cfg), tmp


def _row(ego: Any) -> list[float]:
    v = ego.velocity
    return [float(ego.position[0]), float(ego.position[1]), float(ego.heading_theta), float(v[0]), float(v[1]),
            float(ego.body.getAngularVelocity()[2]), float(ego.speed)]  # fmt: skip


def _reset(env: Any, seed: int) -> Any:
    env.reset(seed=seed)
    ego = env.agent
    ego.config.update(FORCES)
    return ego


def grid(out: Path) -> None:
    env, _ = _env([GRID_FILE])
    runs = []
    t0 = time.perf_counter()
    try:
        for plan in grid_plans():
            ego = _reset(env, 0)
            for _ in range(SETTLE_STEPS):
                env.step([0.0, 0.0])
            if plan["v0"] > 0:
                h = ego.heading_theta
                ego.set_velocity([math.cos(h), math.sin(h)], plan["v0"])
            start = _row(ego)
            rows = []
            for a in plan["actions"]:
                env.step(a)
                rows.append(_row(ego))
            runs.append({**plan, "start": start, "rows": rows})
    finally:
        env.close()
    result = {"metadrive": rc.versions(), "file": GRID_FILE.name, "forces": FORCES, "settle_steps": SETTLE_STEPS,
              "seconds": round(time.perf_counter() - t0, 1), "runs": runs,
              "row_fields": ["x", "y", "heading", "vx", "vy", "yaw_rate", "speed"]}  # fmt: skip
    with gzip.open(out, "wt") as f:
        json.dump(result, f, separators=(",", ":"))
    print(f"vehicle_probe grid: {len(runs)} runs in {result['seconds']} s -> {out}")


def sequences(src: Path, out: Path) -> None:
    spec = json.loads(src.read_text())
    runs = []
    for run in spec["runs"]:
        env, _ = _env([Path(run["file"])])
        try:
            ego = _reset(env, 0)
            sc = env.engine.data_manager.current_scenario
            offset = np.asarray(sc["metadata"].get("old_origin_in_current_coordinate", [0.0, 0.0]), float)[:2]
            start = _row(ego)
            rows = []
            for a in run["actions"]:
                env.step(a)
                rows.append(_row(ego))
        finally:
            env.close()
        runs.append({**run, "offset_xy": offset.tolist(), "start": start, "rows": rows})
        print(f"vehicle_probe sequences: {run['name']} ({len(rows)} steps)", file=sys.stderr)
    with gzip.open(out, "wt") as f:
        json.dump({"metadrive": rc.versions(), "forces": FORCES, "runs": runs}, f, separators=(",", ":"))


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] not in ("grid", "sequences"):
        raise SystemExit(__doc__.split("\n\n")[2])
    if sys.argv[1] == "grid":
        grid(Path(sys.argv[2]))
    else:
        sequences(Path(sys.argv[2]), Path(sys.argv[3]))
