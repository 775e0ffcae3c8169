"""Drive policies closed loop in MetaDrive 0.4.3's ScenarioEnv on real files: the MetaDrive half of the transfer check.

Reference tool only: run with ``benchmarks/.venv-metadrive/bin/python`` (``transfer_check.sh`` does). The
policies come as NumPy actors (``policy_<name>.npz``: the bundle's actor layers ``w0, b0, w1, b1, ...``,
ReLU between them, tanh at the end — written by ``transfer_ours.py export``) or as constant actions.

    transfer_md.py --work DIR --data DIR [--data DIR ...] [--policies a,b] [--const "0,0.5" ...]

Every (policy, file) episode runs alone in its own ScenarioEnv (one scenario, seed 0, so no episode depends on
which other files are loaded), with ScenarioEnv's defaults except ``no`` rendering, CAT's sensors
(``obs_dump.PRESETS["cat"]``, the 112-value observation the policies were trained on) and the ego's engine /
brake forces pinned to 800 N / 130 N·s (our simulator's values). An episode ends when MetaDrive terminates it
(success, out of road) or after T − 1 steps (the last logged frame), as in ``replay_check.py``. Recorded per
step: the ego's position (file frame), heading, velocity, speed, the action, crash flags, out-of-road and
route completion. Writes ``DIR/md.json``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np
import replay_check as rc
from obs_dump import PRESETS

FORCES = {"max_engine_force": 800.0, "max_brake_force": 130.0}


class NumpyActor:
    """tanh(MLP(obs)) with ReLU hidden layers, from `policy_<name>.npz` (float64 arithmetic)."""

    def __init__(self, path: Path) -> None:
        data = np.load(path)
        n = len([k for k in data.files if k.startswith("w")])
        self.layers = [(data[f"w{i}"].astype(np.float64), data[f"b{i}"].astype(np.float64)) for i in range(n)]

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float64)
        for i, (w, b) in enumerate(self.layers):
            x = x @ w.T + b
            if i < len(self.layers) - 1:
                x = np.maximum(x, 0.0)
        return np.tanh(x).astype(np.float32)


def episode(env: Any, act: Any) -> dict[str, Any]:
    obs, _ = env.reset(seed=0)
    ego = env.agent
    ego.config.update(FORCES)
    dm = env.engine.data_manager
    offset = np.asarray(dm.current_scenario["metadata"].get("old_origin_in_current_coordinate", [0.0, 0.0]), float)
    limit = int(dm.current_scenario_length) - 1
    rows: list[list[float]] = []
    flags: dict[str, list[bool]] = {k: [] for k in ("crash_vehicle", "crash_object", "crash_human", "out_of_road")}
    end = "max"
    for _ in range(limit):
        a = np.clip(np.asarray(act(obs), np.float64).reshape(2), -1.0, 1.0)
        obs, _, term, trunc, info = env.step(a)
        p, v = np.asarray(ego.position, float) - offset[:2], ego.velocity
        rows.append([float(p[0]), float(p[1]), float(ego.heading_theta), float(v[0]), float(v[1]), float(ego.speed),
                     float(a[0]), float(a[1]), float(ego.navigation.route_completion)])  # fmt: skip
        for k in flags:
            flags[k].append(bool(info.get(k, False)))
        if term or trunc:
            end = "arrive" if info.get("arrive_dest") else ("out_of_road" if info.get("out_of_road") else "done")
            break
    return {"id": str(dm.current_scenario_id), "end": end, "steps": len(rows), "rows": rows, "flags": flags,
            "arrive": end == "arrive"}  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, required=True, help="folder with policy_*.npz; md.json is written here")
    ap.add_argument("--data", type=Path, action="append", required=True, help="folder of real .pkl files")
    ap.add_argument("--policies", default="", help="comma-separated policy names (policy_<name>.npz)")
    ap.add_argument("--const", action="append", default=[], help="a constant action 'steer,throttle' (repeatable)")
    args = ap.parse_args(argv)
    rc.patch_metadrive()
    rc.install_warning_counter(verbose=False)
    files: list[tuple[str, Path]] = []
    for d in args.data:
        files += rc.discover(d)[0]
    names = [n for n in args.policies.split(",") if n]
    policies: dict[str, Any] = {n: NumpyActor(args.work / f"policy_{n}.npz") for n in names}
    for c in args.const:
        s, t = (float(x) for x in c.split(","))
        policies[f"const_{s:g}_{t:g}"] = lambda _obs, a=np.array([s, t], np.float32): a
    from metadrive.envs.scenario_env import ScenarioEnv

    out: dict[str, Any] = {"metadrive": rc.versions(), "forces": FORCES, "preset": "cat", "policies": {}}
    started = time.perf_counter()
    for name, act in policies.items():
        episodes = []
        for label, path in files:
            tmp = Path(tempfile.mkdtemp(prefix="md_transfer_"))
            _, failures = rc.prepare([(label, path)], tmp, True)
            if failures:
                episodes.append({"file": path.name, "error": str(failures)})
                continue
            env = ScenarioEnv(dict(data_directory=str(tmp), num_scenarios=1, use_render=False, log_level=logging.ERROR,
                                   vehicle_config=PRESETS["cat"]))  # fmt: skip
            try:
                ep = episode(env, act)
            finally:
                env.close()
            ep["file"] = path.name
            episodes.append(ep)
            print(f"transfer_md: {name} {path.name}: {ep['end']} after {ep['steps']} steps", file=sys.stderr)
        out["policies"][name] = episodes
    out["seconds"] = round(time.perf_counter() - started, 1)
    (args.work / "md.json").write_text(json.dumps(out, separators=(",", ":")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
