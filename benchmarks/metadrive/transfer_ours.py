"""The transfer check's project side: export policies, drive them in our simulator, compare with MetaDrive.

Run with the project venv (``.venv/bin/python -m benchmarks.metadrive.transfer_ours ...``); ``transfer_check.sh``
calls the three steps in order, with ``transfer_md.py`` (MetaDrive venv) in between:

    export BUNDLE... --work DIR           policy_<name>.npz per bundle (actor layers for NumPy) + policies.json
    run --work DIR --data DIR...          our closed loop for the same policies and constant actions -> ours.json,
                                          and their action sequences -> sequences.json (for the open-loop replay)
    compare --work DIR --out JSON         per-scenario and aggregate agreement -> benchmarks/results/transfer.json

Both simulators run the same NumPy actor (float64) on their own observation ("cat" preset), ScenarioEnv's
episode rules (success and out-of-road terminate, crashes do not, at most T − 1 steps) and the same engine /
brake forces (800 N / 130 N·s). Our side uses `SimConfig()` (the raycast vehicle and the contact response;
``--dynamics kinematic`` / ``--no-contact-response`` measure the earlier model in the same run).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.rl.bundle import PolicyBundle
from alignadv.scenario.scenarionet import read_scenarionet_file
from alignadv.sim import core
from alignadv.sim.config import SimConfig
from alignadv.sim.env_pool import ScenarioPool, resolve_observation

STEPS_AT = (10, 20, 30)
"""Steps after which the two trajectories' position gap is reported."""


def export(bundles: list[Path], work: Path) -> list[str]:
    """Write policy_<name>.npz (actor layers w0, b0, ...) for each bundle; their names."""
    work.mkdir(parents=True, exist_ok=True)
    names = []
    for path in bundles:
        bundle = PolicyBundle.load(path / "bundle" if (path / "bundle").is_dir() else path)
        layers = [m for m in bundle.actor.net if hasattr(m, "weight")]
        arrays = {}
        for i, layer in enumerate(layers):
            arrays[f"w{i}"] = layer.weight.detach().numpy().astype(np.float32)
            arrays[f"b{i}"] = layer.bias.detach().numpy().astype(np.float32)
        name = _name(path, names)
        np.savez(work / f"policy_{name}.npz", **arrays)
        names.append(name)
    (work / "policies.json").write_text(json.dumps({"policies": names, "bundles": [str(p) for p in bundles]}))
    return names


def _name(path: Path, taken: list[str]) -> str:
    """A short unique name for a bundle path: its first folder name that is not "bundle" / "results" / "run"."""
    parts = [p for p in reversed(path.resolve().parts) if p not in ("bundle", "results", "run")]
    name = parts[0] if parts else "policy"
    k, unique = 2, name
    while unique in taken:
        unique, k = f"{name}_{k}", k + 1
    return unique


def numpy_actor(path: Path) -> Any:
    """The same tanh(ReLU-MLP) as transfer_md.NumpyActor (float64), for batches [B, D]."""
    data = np.load(path)
    layers = [(data[f"w{i}"].astype(np.float64), data[f"b{i}"].astype(np.float64))
              for i in range(len([k for k in data.files if k.startswith("w")]))]  # fmt: skip

    def act(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float64)
        for i, (w, b) in enumerate(layers):
            x = x @ w.T + b
            if i < len(layers) - 1:
                x = np.maximum(x, 0.0)
        return np.tanh(x).astype(np.float32)

    return act


def drive(act: Any, files: list[Path], config: SimConfig) -> list[dict[str, Any]]:
    """Closed-loop episodes of `act` on every file in one batch; per-step rows as transfer_md records them."""
    scenarios = [read_scenarionet_file(p) for p in files]
    pool = ScenarioPool(scenarios, config, resolve_observation("cat"))
    assert pool.observer is not None
    state = core.reset(pool.batch, config, rows=np.arange(len(files), dtype=np.int32))
    rows: list[list[list[float]]] = [[] for _ in files]
    flags: list[dict[str, list[bool]]] = [
        {k: [] for k in ("crash_vehicle", "crash_object", "crash_human", "out_of_road")} for _ in files
    ]
    while not state.done.all():
        action = np.clip(np.asarray(act(pool.observer(pool.batch, state)), np.float32).reshape(-1, 2), -1.0, 1.0)
        state, info = core.step(pool.batch, state, action, config)
        for i in np.flatnonzero(info.active):
            origin = scenarios[i].origin
            rows[i].append([float(state.ego_xy[i, 0] + origin[0]), float(state.ego_xy[i, 1] + origin[1]),
                            float(state.heading[i]), float(state.velocity[i, 0]), float(state.velocity[i, 1]),
                            float(state.speed[i]), float(action[i, 0]), float(action[i, 1]),
                            float(state.rc_raw[i])])  # fmt: skip
            for k in flags[i]:
                flags[i][k].append(bool(getattr(info, k)[i]))
    out = []
    for i, path in enumerate(files):
        end = "arrive" if state.success[i] else ("out_of_road" if state.out_of_road[i] else "max")
        out.append({"file": path.name, "id": scenarios[i].id, "end": end, "steps": len(rows[i]), "rows": rows[i],
                    "flags": flags[i], "arrive": bool(state.success[i])})  # fmt: skip
    return out


def run(work: Path, data: list[Path], consts: list[str], config: SimConfig) -> None:
    files = sorted(p for d in data for p in d.glob("*.pkl"))
    names = json.loads((work / "policies.json").read_text())["policies"]
    policies: dict[str, Any] = {n: numpy_actor(work / f"policy_{n}.npz") for n in names}
    for c in consts:
        s, t = (float(x) for x in c.split(","))
        policies[f"const_{s:g}_{t:g}"] = lambda obs, a=np.array([s, t], np.float32): np.tile(a, (len(obs), 1))
    out: dict[str, Any] = {"config": {"dynamics": config.dynamics, "contact_response": config.contact_response},
                           "policies": {}}  # fmt: skip
    seqs = []
    for name, act in policies.items():
        out["policies"][name] = drive(act, files, config)
        if name in names:
            for path, ep in zip(files, out["policies"][name], strict=True):
                acts = [r[6:8] for r in ep["rows"][: max(STEPS_AT)]]
                seqs.append({"name": f"{name}:{path.name}", "file": str(path), "actions": acts})
        print(f"transfer_ours: {name} driven on {len(files)} files", file=sys.stderr)
    (work / "ours.json").write_text(json.dumps(out, separators=(",", ":")))
    (work / "sequences.json").write_text(json.dumps({"runs": seqs}))


def _episode_metrics(ep: dict[str, Any]) -> dict[str, Any]:
    rows = np.array(ep["rows"]) if ep["rows"] else np.zeros((0, 9))
    crash = any(any(ep["flags"][k]) for k in ("crash_vehicle", "crash_object", "crash_human"))
    steer = rows[:, 6] if len(rows) else np.zeros(0)
    return {
        "crash": bool(crash),
        "success": bool(ep["arrive"]),
        "out_of_road": bool(any(ep["flags"]["out_of_road"])),
        "rc": float(np.clip(rows[-1, 8], 0.0, 1.0)) if len(rows) else 0.0,
        "speed": float(rows[:, 5].mean()) if len(rows) else 0.0,
        "dsteer": float(np.abs(np.diff(steer)).mean()) if len(steer) > 1 else 0.0,
        "steps": int(ep["steps"]),
    }


def compare(work: Path, out: Path, replay: Path | None) -> dict[str, Any]:
    """Per-scenario and aggregate agreement between ours.json and md.json (and the open-loop replay)."""
    ours, md = json.loads((work / "ours.json").read_text()), json.loads((work / "md.json").read_text())
    report: dict[str, Any] = {"config": ours["config"], "metadrive": md["metadrive"], "policies": {}}
    for name, eps in ours["policies"].items():
        md_eps = {e["file"]: e for e in md["policies"].get(name, []) if "error" not in e}
        per = []
        for e in eps:
            m = md_eps.get(e["file"])
            if m is None:
                continue
            a, b = _episode_metrics(e), _episode_metrics(m)
            gaps = {}
            for k in STEPS_AT:
                if len(e["rows"]) >= k and len(m["rows"]) >= k:
                    gaps[f"gap_{k}"] = round(math.dist(e["rows"][k - 1][:2], m["rows"][k - 1][:2]), 3)
            per.append({"file": e["file"], "ours": a, "metadrive": b, **gaps})
        report["policies"][name] = {"aggregate": _aggregate(per), "scenarios": per}
    if replay is not None and replay.exists():
        report["open_loop"] = _open_loop(replay, work, ours["config"])
    out.write_text(json.dumps(report, indent=1) + "\n")
    return report


def _aggregate(per: list[dict[str, Any]]) -> dict[str, Any]:
    def both(key: str, nd: int = 4) -> dict[str, float]:
        return {side: round(float(np.mean([p[side][key] for p in per])), nd) for side in ("ours", "metadrive")}

    def agree(key: str) -> float:
        return round(float(np.mean([p["ours"][key] == p["metadrive"][key] for p in per])), 4)

    gaps = {}
    for k in STEPS_AT:
        vals = [p[f"gap_{k}"] for p in per if f"gap_{k}" in p]
        if vals:
            q50, q90 = np.percentile(vals, [50, 90])
            gaps[f"gap_{k}_m"] = {"p50": round(float(q50), 3), "p90": round(float(q90), 3), "n": len(vals)}
    return {
        "scenarios": len(per),
        "crash_rate": both("crash"),
        "success_rate": both("success"),
        "out_of_road_rate": both("out_of_road"),
        "agreement": {k: agree(k) for k in ("crash", "success", "out_of_road")},
        "mean_abs_rc_diff": round(float(np.mean([abs(p["ours"]["rc"] - p["metadrive"]["rc"]) for p in per])), 4),
        "mean_speed": both("speed", 3),
        "mean_abs_dsteer": both("dsteer", 3),
        **gaps,
    }


def _open_loop(replay: Path, work: Path, config: dict[str, Any]) -> dict[str, Any]:
    """Our simulator replays the same recorded action sequences open loop (no traffic) as MetaDrive did."""
    import gzip

    from benchmarks.bench_vehicle import replay_sequences

    with gzip.open(replay, "rt") as f:
        md = json.load(f)
    cfg = dataclasses.replace(SimConfig(), dynamics=config["dynamics"])
    mine = replay_sequences(md["runs"], cfg)
    gaps: dict[int, list[float]] = {k: [] for k in STEPS_AT}
    for run, rows in zip(md["runs"], mine, strict=True):
        for k in STEPS_AT:
            if len(run["rows"]) >= k:
                md_xy = np.array(run["rows"][k - 1][:2]) - np.array(run["offset_xy"])
                gaps[k].append(float(np.hypot(*(rows[k - 1][:2] - md_xy))))
    out = {}
    for k, v in gaps.items():
        if v:
            q50, q90 = np.percentile(v, [50, 90])
            out[f"gap_{k}_m"] = {"p50": round(float(q50), 3), "p90": round(float(q90), 3),
                                 "max": round(float(np.max(v)), 3), "n": len(v)}  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    e = sub.add_parser("export")
    e.add_argument("bundles", nargs="+", type=Path)
    e.add_argument("--work", type=Path, required=True)
    r = sub.add_parser("run")
    r.add_argument("--work", type=Path, required=True)
    r.add_argument("--data", type=Path, action="append", required=True)
    r.add_argument("--const", action="append", default=[])
    r.add_argument("--dynamics", choices=["raycast", "kinematic"], default="raycast")
    r.add_argument("--no-contact-response", action="store_true")
    c = sub.add_parser("compare")
    c.add_argument("--work", type=Path, required=True)
    c.add_argument("--out", type=Path, required=True)
    c.add_argument("--replay", type=Path, default=None, help="vehicle_probe.py sequences output")
    args = ap.parse_args(argv)
    if args.cmd == "export":
        print(",".join(export(args.bundles, args.work)))
    elif args.cmd == "run":
        cfg = dataclasses.replace(SimConfig(), dynamics=args.dynamics, contact_response=not args.no_contact_response)
        run(args.work, args.data, args.const, cfg)
    else:
        rep = compare(args.work, args.out, args.replay)
        for name, p in rep["policies"].items():
            print(name, json.dumps(p["aggregate"]))
        if "open_loop" in rep:
            print("open loop", json.dumps(rep["open_loop"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
