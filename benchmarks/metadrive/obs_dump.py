"""Dump MetaDrive 0.4.3 ScenarioEnv observations along the logged ego path, for our fidelity check.

Reference tool only: run with the MetaDrive venv (``benchmarks/.venv-metadrive/bin/python``); the
``alignadv`` package never imports MetaDrive. Every real file is replayed with the default
ScenarioEnv config and ``agent_policy=ReplayEgoCarPolicy`` (the setup of replay_check.py, whose
offline patches and restricted unpickler are reused), and at every step we record MetaDrive's own
161-d observation, the ego pose MetaDrive used, and the pose and box of every traffic object
MetaDrive had spawned (to explain differences), into one ``<id>.npz`` per scenario::

    benchmarks/.venv-metadrive/bin/python benchmarks/metadrive/obs_dump.py \
        --data ../shared/data/scenarionet/waymo --data ../shared/data/scenarionet/nuscenes \
        --split-size --out /tmp/md_obs

``--preset cat`` sets CAT's sensors instead (30-beam lidar with 3 nearest vehicles, 30-beam side
detector, 12-beam lane-line detector; 112-d). ``--policy FILE.npz`` drives a NumPy actor
(``transfer_md.NumpyActor``) instead of replaying the log, with the ego's forces pinned to 800 N / 130 N·s,
so the states include sideslip (the ego's velocity is not along its heading) and real steering; the
episode ends when MetaDrive terminates it. npz keys: ``obs`` float32[S, D]; ``t`` int[S] (log frame
of the traffic = episode step); ``ego_velocity`` [S, 2] m/s world, ``ego_steering`` [S], ``last_action``
[S, 2] and ``prev_heading`` [S] rad (the ego state the observation was taken in);
``ego_xy`` float64[S, 2] in the *file* frame (MetaDrive frame minus its re-centring offset),
``ego_heading`` [S] rad, ``ego_speed`` [S] m/s; ``route_completion`` [S]; ``offset_xy`` [2]
(file frame = MetaDrive frame - offset); objects as flat rows ``obj_step`` int[M], ``obj_track``
str[M] (scenario track id), ``obj_xy`` [M, 2] (file frame), ``obj_heading`` [M],
``obj_length`` / ``obj_width`` [M] (MetaDrive's box), ``obj_class`` str[M]; and ``scenario_id``.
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

PRESETS: dict[str, dict[str, Any] | None] = {
    "scenarioenv": None,  # ScenarioEnv's defaults (161-d)
    "cat": {  # CAT's sensors (cat_RLtrain.py), distances 50 m
        "lidar": {"num_lasers": 30, "distance": 50, "num_others": 3},
        "side_detector": {"num_lasers": 30, "distance": 50},
        "lane_line_detector": {"num_lasers": 12, "distance": 50},
    },
}
"""`--preset`: vehicle_config overrides, matching alignadv's observation presets of the same name."""


def _objects(env: Any, step: int, offset: np.ndarray, rows: dict[str, list[Any]]) -> None:
    tm = env.engine.managers["traffic_manager"]
    for obj_id, track_id in tm.obj_id_to_scenario_id.items():
        obj = env.engine.get_objects([obj_id]).get(obj_id)
        if obj is None or obj is env.agent:
            continue
        rows["obj_step"].append(step)
        rows["obj_track"].append(str(track_id))
        rows["obj_xy"].append(np.asarray(obj.position, float)[:2] - offset)
        rows["obj_heading"].append(float(obj.heading_theta))
        rows["obj_length"].append(float(obj.LENGTH))
        rows["obj_width"].append(float(obj.WIDTH))
        rows["obj_class"].append(type(obj).__name__)


def dump_episode(env: Any, seed: int, cap: int | None, policy: Any = None) -> dict[str, Any]:
    obs, _ = env.reset(seed=seed)
    if policy is not None:
        env.agent.config.update({"max_engine_force": 800.0, "max_brake_force": 130.0})
    dm = env.engine.data_manager
    sc = dm.current_scenario
    offset = np.asarray(sc["metadata"].get("old_origin_in_current_coordinate", [0.0, 0.0]), float)[:2]
    limit = int(dm.current_scenario_length) - 1 if cap is None else cap
    rows: dict[str, list[Any]] = {
        k: [] for k in ("obj_step", "obj_track", "obj_xy", "obj_heading", "obj_length", "obj_width", "obj_class")
    }
    keys = ("obs", "t", "ego_xy", "ego_heading", "ego_speed", "route_completion", "ego_velocity", "ego_steering",
            "last_action", "prev_heading")  # fmt: skip
    out: dict[str, list[Any]] = {k: [] for k in keys}
    step, done = 0, False
    last_action = [0.0, 0.0]
    prev_heading = float(env.agent.heading_theta)
    while True:
        agent = env.agent
        out["obs"].append(np.asarray(obs, np.float32))
        out["t"].append(step)
        out["ego_xy"].append(np.asarray(agent.position, float)[:2] - offset)
        out["ego_heading"].append(float(agent.heading_theta))
        out["ego_speed"].append(float(agent.speed))
        out["route_completion"].append(float(agent.navigation.route_completion))
        out["ego_velocity"].append(np.asarray(agent.velocity, float)[:2])
        out["ego_steering"].append(float(agent.steering))
        out["last_action"].append(list(last_action))
        out["prev_heading"].append(prev_heading)
        _objects(env, step, offset, rows)
        if done or step >= limit:
            break
        action = [0.0, 0.0] if policy is None else np.clip(policy(obs), -1.0, 1.0).astype(float).tolist()
        prev_heading = float(agent.heading_theta)
        obs, _, term, trunc, _ = env.step(action)  # ReplayEgoCarPolicy ignores the action
        last_action = action if policy is not None else [0.0, 0.0]
        done = bool(term or trunc)
        step += 1
    arrays = {k: np.asarray(v) for k, v in out.items()}
    # replaying, MetaDrive places the ego with set_heading_theta, which resets last_heading_dir: its yaw-rate
    # entry is then 0, i.e. the observation was taken with prev_heading = heading
    arrays["driven"] = np.asarray(policy is not None)
    if policy is None:
        arrays["prev_heading"] = arrays["ego_heading"].copy()
    arrays.update({k: np.asarray(v) for k, v in rows.items()})
    arrays["offset_xy"] = offset
    arrays["scenario_id"] = np.asarray(str(dm.current_scenario_id))
    return arrays


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", action="append", required=True, type=Path, help="folder of .pkl files (repeatable)")
    ap.add_argument("--split-size", action="store_true", help="layout-C fix, as in replay_check.py")
    ap.add_argument("--cap", type=int, default=None, help="max steps per episode (default: T - 1)")
    ap.add_argument("--preset", choices=sorted(PRESETS), default="scenarioenv", help="sensor configuration")
    ap.add_argument("--out", required=True, type=Path, help="output folder for <id>.npz + index.json")
    ap.add_argument("--policy", type=Path, default=None, help="drive this NumPy actor (policy_<name>.npz) instead")
    args = ap.parse_args(argv)
    policy = None
    if args.policy is not None:
        from transfer_md import NumpyActor

        policy = NumpyActor(args.policy)
    rc.patch_metadrive()
    rc.install_warning_counter(verbose=False)
    files: list[tuple[str, Path]] = []
    for d in args.data:
        files += rc.discover(d)[0]
    tmp = Path(tempfile.mkdtemp(prefix="md_obs_dump_"))
    args.out.mkdir(parents=True, exist_ok=True)
    index: dict[str, Any] = {"versions": rc.versions(), "files": {}, "failures": []}
    try:
        entries, failures = rc.prepare(files, tmp, args.split_size)
        index["failures"] = failures
        from metadrive.envs.scenario_env import ScenarioEnv
        from metadrive.policy.replay_policy import ReplayEgoCarPolicy

        config: dict[str, Any] = dict(
            data_directory=str(tmp),
            num_scenarios=len(entries),
            use_render=False,
            log_level=logging.ERROR,
        )
        if policy is None:
            config["agent_policy"] = ReplayEgoCarPolicy
        if PRESETS[args.preset]:
            config["vehicle_config"] = PRESETS[args.preset]
        env = ScenarioEnv(config)
        try:
            for seed in range(len(entries)):
                t0 = time.perf_counter()
                arrays = dump_episode(env, seed, args.cap, policy)
                sid = str(arrays["scenario_id"])
                np.savez_compressed(args.out / f"{sid}.npz", **arrays)
                index["files"][sid] = {"steps": len(arrays["t"]), "seconds": round(time.perf_counter() - t0, 2)}
                print(f"{sid}: {len(arrays['t'])} steps", file=sys.stderr)
        finally:
            env.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    (args.out / "index.json").write_text(json.dumps(index, indent=1, default=rc._f) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
