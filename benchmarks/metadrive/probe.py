"""Record MetaDrive 0.4.3 ScenarioEnv reference data for the simulator's fidelity checks.

Reference tool only (never imported by alignadv): run it with the MetaDrive venv, which
``benchmarks/metadrive/setup.sh`` creates; it reuses ``benchmarks/metadrive/replay_check.py``'s
offline patches and restricted unpickler.

    benchmarks/.venv-metadrive/bin/python benchmarks/metadrive/probe.py trace OUT.json.gz [DATA_DIR]
    benchmarks/.venv-metadrive/bin/python benchmarks/metadrive/probe.py dynamics OUT.json.gz [FILE.pkl]

``trace``: every real file, ScenarioEnv defaults, in replay mode (ReplayEgoCarPolicy) and with the
constant action [0, 0.5]; every episode runs T - 1 steps (past MetaDrive's done) and each step's
ego pose, route completion, lateral offset, reward terms, cost and contact flags are stored.
``dynamics``: the ego's step response (speed, heading, position) to constant actions, without
traffic, from rest (and from 8 / 15 m/s for steering), on one scenario (default scene-0553, where
the ego starts at rest). The recorded outputs are results/sim/metadrive_probe/{trace,dynamics}.json.gz.
"""

from __future__ import annotations

import gzip
import json
import logging
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
DATA = Path("/work/shared/data/scenarionet")
sys.path.insert(0, str(ROOT / "benchmarks" / "metadrive"))

REPLAY_KEYS = ("step_reward", "step_reward_lateral", "step_reward_heading", "step_reward_action_smooth", "cost")
FLAGS = ("crash_vehicle", "crash_object", "crash_human", "out_of_road", "arrive_dest")


def _env(files: list[Path], replay: bool, **extra: Any) -> Any:
    import replay_check as rc  # the benchmark engineer's MetaDrive helpers (offline patches, prepare)

    rc.patch_metadrive()
    tmp = Path(tempfile.mkdtemp())
    entries, _ = rc.prepare([(p.name, p) for p in files], tmp, True)
    from metadrive.envs.scenario_env import ScenarioEnv

    cfg: dict[str, Any] = dict(
        data_directory=str(tmp), num_scenarios=len(entries), use_render=False, log_level=logging.ERROR
    )
    if replay:
        from metadrive.policy.replay_policy import ReplayEgoCarPolicy

        cfg["agent_policy"] = ReplayEgoCarPolicy
    cfg.update(extra)
    return ScenarioEnv(cfg), len(entries)


def _row(env: Any, info: dict[str, Any] | None, reward: float | None) -> dict[str, Any]:
    v = env.agent
    nav = v.navigation
    row: dict[str, Any] = {
        "x": float(v.position[0]),
        "y": float(v.position[1]),
        "h": float(v.heading_theta),
        "speed": float(v.speed),
        "long": float(nav.current_longitude),
        "lat": float(nav.current_lateral),
        "rc": float(nav.route_completion),
        "ref_h": float(nav.current_heading_theta_at_long),
        "on_white": bool(v.on_white_continuous_line),
        "on_yellow": bool(v.on_yellow_continuous_line),
    }
    if info is not None:
        row["reward"] = float(reward or 0.0)
        row.update({k: float(info[k]) for k in REPLAY_KEYS})
        row.update({k: bool(info[k]) for k in FLAGS})
    return row


def trace(out: Path, data: Path) -> None:
    files = sorted(data.rglob("*.pkl"))
    result: dict[str, Any] = {"metadrive": "0.4.3", "modes": {}}
    for mode in ("replay", "const"):
        env, n = _env(files, replay=mode == "replay")
        episodes = []
        for seed in range(n):
            env.reset(seed=seed)
            length = int(env.engine.data_manager.current_scenario_length)
            rows = [_row(env, None, None)]
            for _ in range(1, length):
                _, reward, _, _, info = env.step([0.0, 0.5])
                rows.append(_row(env, info, reward))
            nav = env.agent.navigation
            sid = str(env.engine.data_manager.current_scenario_id)
            episodes.append({"id": sid, "T": length, "length": float(nav.reference_trajectory.length), "rows": rows})
            print(mode, sid, length, flush=True)
        env.close()
        result["modes"][mode] = episodes
    with gzip.open(out, "wt") as f:
        json.dump(result, f, separators=(",", ":"))


def dynamics(out: Path, scenario: Path) -> None:
    env, _ = _env([scenario], replay=False, no_traffic=True)
    result: dict[str, Any] = {"metadrive": "0.4.3", "file": scenario.name, "runs": []}
    plans = [([0.0, a], 0.0) for a in (1.0, 0.5, 0.0, -0.1, -0.3, -1.0)]
    plans += [([s, 0.4], 0.0) for s in (0.2, 0.5, 1.0)]
    plans += [([s, 0.0], v) for v in (8.0, 15.0) for s in (0.1, 0.3, 0.6, 1.0)]
    for action, speed in plans:
        env.reset(seed=0)
        ego, rows, k = env.agent, [], 0
        target = speed if speed > 0 else (16.0 if action[1] <= 0 else 0.0)
        while ego.speed < target and k < 300:  # accelerate to the test speed first
            env.step([0.0, 1.0])
            k += 1
        for _ in range(60):
            env.step(action)
            rows.append([float(ego.position[0]), float(ego.position[1]), float(ego.heading_theta), float(ego.speed)])
        cfg = {key: float(ego.config[key]) for key in ("max_engine_force", "max_brake_force", "max_steering")}
        result["runs"].append({"action": action, "start_speed": target, "config": cfg, "rows": rows})
    env.close()
    with gzip.open(out, "wt") as f:
        json.dump(result, f, separators=(",", ":"))


if __name__ == "__main__":
    cmd, target = sys.argv[1], Path(sys.argv[2])
    if cmd == "trace":
        trace(target, Path(sys.argv[3]) if len(sys.argv) > 3 else DATA)
    elif cmd == "dynamics":
        dynamics(
            target, Path(sys.argv[3]) if len(sys.argv) > 3 else DATA / "nuscenes/sd_nuscenes_v1.0-mini_scene-0553.pkl"
        )
    else:
        raise SystemExit(f"unknown command {cmd!r}: trace | dynamics")
