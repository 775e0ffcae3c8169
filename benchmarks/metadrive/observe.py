"""Dump MetaDrive 0.4.3's 161-d ScenarioEnv observation (LidarStateObservation) at given ego poses.

For a fidelity check of our own observation vector: the world (log traffic, lights) is replayed to
frame ``t``, the ego is placed at the requested pose, and the observation is taken with MetaDrive's
own observer, then split into named components. Run with ``benchmarks/.venv-metadrive/bin/python``.

    observe.py --data FILE_OR_DIR [--scenario ID] [--poses POSES.json | --frames 0,10,20] --out OBS.json
               [--frame file|metadrive] [--split-size]

POSES.json: a list of objects ``{"t": int, "x": m, "y": m, "heading": rad, "vx": m/s, "vy": m/s}``
with optional ``"steering"`` (the vehicle's normalised steering in [-1, 1], as after an action),
``"action"`` ([steer, throttle] of the last step; default [0, 0]) and ``"prev_heading"`` (rad, the
ego heading one step earlier; sets the yaw-rate entry, which is 0 without it). Coordinates are in
the scenario file's frame by default (``--frame file``); MetaDrive itself works in a frame moved so
that the SDC's first position is the origin (``--frame metadrive`` takes poses in that frame).
Without ``--poses`` the logged SDC poses at ``--frames`` (default: every frame 0..T-2) are used,
so the output is MetaDrive's observation along the log.

Layout of the 161 entries (0.4.3 ScenarioEnv defaults, checked in obs/state_obs.py and
component/navigation_module/trajectory_navigation.py):

    [0:12]    side detector, 12 beams, 50 m, against the static world (road borders / sidewalks)
    [12]      heading difference to the reference trajectory (vehicle.heading_diff)
    [13]      speed: clip((speed_km_h + 1) / (max_speed_km_h + 1))
    [14]      steering: clip((steering / MAX_STEERING + 1) / 2)
    [15:17]   the last action (steer, throttle), each (a + 1) / 2
    [17]      yaw rate: angle between this and last step's heading / 0.1 s, clipped to [0, 1]
    [18]      lane-line slot (0 lane-line beams): lateral offset on vehicle.lane, (2 lat / MAX_LANE_WIDTH + 1) / 2
    [19:37]   9 way-points of the reference trajectory (2 m spacing, from the next one on), each
              (forward, right) / 30 m mapped to [0, 1]
    [37]      lateral error to the reference trajectory, (lat / max_lateral_dist + 1) / 2
    [38]      heading error to the reference trajectory, (wrap(h_ref - h) / pi + 1) / 2
    [39:41]   always 0: NUM_WAY_POINT = 10 sizes the block as 10 x 2 + 2, but only ckpts[1:] (9) are written
    [41:161]  lidar, 120 beams, 50 m, against the dynamic world (vehicles, pedestrians, objects)
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
import replay_check as rc

LAYOUT: dict[str, tuple[int, int]] = {
    "side_detector": (0, 12),
    "heading_diff": (12, 13),
    "speed": (13, 14),
    "steering": (14, 15),
    "last_action": (15, 17),
    "yaw_rate": (17, 18),
    "lane_line_slot": (18, 19),
    "waypoints": (19, 37),
    "nav_lateral": (37, 38),
    "nav_heading": (38, 39),
    "nav_unused": (39, 41),
    "lidar": (41, 161),
}


def split(obs: np.ndarray) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, (a, b) in LAYOUT.items():
        v = obs[a:b].astype(float)
        out[name] = float(v[0]) if b - a == 1 else v.tolist()
    return out


def _load_poses(path: Path | None, frames: str | None, T: int) -> list[dict]:
    if path is not None:
        poses = json.loads(path.read_text())
        if not isinstance(poses, list):
            raise SystemExit("--poses must hold a JSON list of pose objects")
        return sorted(poses, key=lambda p: int(p["t"]))
    ts = range(T - 1) if not frames else [int(x) for x in frames.split(",") if x.strip()]
    return [{"t": int(t), "log": True} for t in ts]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", required=True, type=Path, help="a scenario .pkl, a folder of them, or a dataset")
    ap.add_argument("--scenario", help="scenario id or file name (default: the first one)")
    ap.add_argument("--poses", type=Path, help="JSON list of ego poses (see the module docstring)")
    ap.add_argument("--frames", help="comma-separated frames for the logged poses (without --poses)")
    ap.add_argument("--frame", choices=("file", "metadrive"), default="file", help="coordinate frame of --poses")
    ap.add_argument("--split-size", action="store_true", help="layout-C fix, as in replay_check.py")
    ap.add_argument("--out", required=True, type=Path)
    args = ap.parse_args(argv)

    rc.patch_metadrive()
    rc.install_warning_counter(verbose=False)
    if args.data.is_file():
        files = [(args.data.name, args.data)]
    else:
        files, _ = rc.discover(args.data)
    if args.scenario:
        files = [f for f in files if args.scenario in (f[0], Path(f[0]).stem) or f[0].endswith(f"_{args.scenario}.pkl")]
        if not files:
            raise SystemExit(f"scenario {args.scenario!r} not found in {args.data}")
    files = files[:1]
    tmp = Path(tempfile.mkdtemp(prefix="md_observe_"))
    try:
        entries, failures = rc.prepare(files, tmp, args.split_size)
        if failures:
            raise SystemExit(f"cannot load {failures[0]['file']}: {failures[0]['error']}")
        out = run(str(tmp), entries[0], args)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=rc._f) + "\n")
    print(f"wrote {args.out}: {len(out['rows'])} observations of {out['id']}", file=sys.stderr)
    return 0


def run(data_dir: str, entry: dict, args: argparse.Namespace) -> dict[str, Any]:
    from metadrive.envs.scenario_env import ScenarioEnv
    from metadrive.policy.replay_policy import ReplayEgoCarPolicy

    env = ScenarioEnv(
        dict(
            data_directory=data_dir,
            num_scenarios=1,
            use_render=False,
            log_level=logging.ERROR,
            agent_policy=ReplayEgoCarPolicy,
        )
    )
    try:
        obs0, _ = env.reset(seed=0)
        dm = env.engine.data_manager
        sc = dm.current_scenario
        T = int(dm.current_scenario_length)
        sdc = sc["metadata"]["sdc_id"]
        st = sc["tracks"][sdc]["state"]
        log = {
            "position": np.asarray(st["position"])[..., :2].astype(float),
            "heading": np.asarray(st["heading"]).reshape(-1).astype(float),
            "velocity": np.asarray(st["velocity"])[..., :2].astype(float),
            "valid": np.asarray(st["valid"]).astype(bool).reshape(-1),
        }
        # file frame = metadrive frame - old_origin_in_current_coordinate (= + the SDC's first xy)
        old = np.asarray(sc["metadata"].get("old_origin_in_current_coordinate", [0.0, 0.0]), float)[:2]
        to_md = old  # add to a file-frame xy to get the metadrive-frame xy
        poses = _load_poses(args.poses, args.frames, T)
        agent = env.agent
        observer = env.observations[next(iter(env.observations))]
        rows = []
        step = 0
        for pose in poses:
            t = int(pose["t"])
            if t < step:
                raise SystemExit(f"pose frames must be non-decreasing (got {t} after {step})")
            if not 0 <= t < T:
                raise SystemExit(f"frame {t} outside 0..{T - 1}")
            while step < t:
                env.step([0.0, 0.0])  # ReplayEgoCarPolicy ignores the action; traffic goes to frame `step`
                step += 1
            ego_before = np.asarray(agent.position, float)[:2]
            if pose.get("log"):
                row_pose = None
                used = {
                    "x": float(ego_before[0]),
                    "y": float(ego_before[1]),
                    "heading": float(agent.heading_theta),
                    "speed": float(agent.speed),
                }
                obs = np.asarray(observer.observe(agent), float)
            else:
                xy = np.array([float(pose["x"]), float(pose["y"])])
                if args.frame == "file":
                    xy = xy + to_md
                h = float(pose["heading"])
                agent.set_position(xy.tolist())
                agent.set_heading_theta(h)
                agent.set_velocity([float(pose.get("vx", 0.0)), float(pose.get("vy", 0.0))])
                if "steering" in pose:
                    agent.steering = float(pose["steering"])
                a = pose.get("action", [0.0, 0.0])
                agent.last_current_action.append((float(a[0]), float(a[1])))
                if "prev_heading" in pose:
                    ph = float(pose["prev_heading"])
                    agent.last_heading_dir = np.array([math.cos(ph), math.sin(ph)])
                agent.navigation.update_localization(agent)
                obs = np.asarray(observer.observe(agent), float)
                row_pose = pose
                used = {"x": float(xy[0]), "y": float(xy[1]), "heading": h, "speed": float(agent.speed)}
            nav = agent.navigation
            long, lat = nav.reference_trajectory.local_coordinates(agent.position)
            row = {
                "t": t,
                "pose": row_pose,
                "ego_metadrive_frame": used,
                "ego_file_frame": {"x": used["x"] - float(to_md[0]), "y": used["y"] - float(to_md[1])},
                "log_sdc_metadrive_frame": {
                    "x": float(log["position"][t, 0]),
                    "y": float(log["position"][t, 1]),
                    "heading": float(log["heading"][t]),
                    "valid": bool(log["valid"][t]),
                },
                "ref_long_m": float(long),
                "ref_lat_m": float(lat),
                "route_completion": float(nav.route_completion),
                "n_lidar_hits": int(np.sum(obs[41:161] < 1.0)),
                "obs": obs.astype(float).tolist(),
                "components": split(obs),
            }
            rows.append(row)
        return {
            "tool": "benchmarks/metadrive/observe.py",
            "versions": rc.versions(),
            "id": str(dm.current_scenario_id),
            "file": entry["file"],
            "T": T,
            "obs_dim": int(np.asarray(obs0).shape[0]),
            "file_to_metadrive_offset_xy": to_md.tolist(),
            "layout": {k: list(v) for k, v in LAYOUT.items()},
            "notes": [
                "traffic and lights are at log frame t; the ego is at the row's pose (log mode: where "
                "ReplayEgoCarPolicy put it after t steps, which is the logged SDC pose at frame t)",
                "components are MetaDrive's normalised values in [0, 1]",
            ],
            "rows": rows,
        }
    finally:
        env.close()


if __name__ == "__main__":
    sys.exit(main())
