"""Observation fidelity: our observation vs MetaDrive 0.4.3's at the same ego poses, per field.

MetaDrive's side is `benchmarks/metadrive/obs_dump.py`, run here with the MetaDrive venv
(`benchmarks/.venv-metadrive`, made by `benchmarks/metadrive/setup.sh`) over the real ScenarioNet
files: the ego replays its log and every step's 161-d observation and ego pose are saved. We then
compute our observation (`alignadv.sim.observation`, preset "scenarioenv") at exactly those poses
and log frames and report the absolute error per field (mean, quantiles, max, and the share of
values within the documented tolerance `TOLERANCE`). Results: `results/sim/obs_fidelity.json`.

    python -m benchmarks.bench_obs_fidelity [--dump DIR]   # or: python -m benchmarks.run --only obs_fidelity

Without the MetaDrive venv (or the real data) the benchmark reports why and measures nothing.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.scenario.types import Scenario
from alignadv.settings import REPO_ROOT, get_settings
from alignadv.sim.batch import ScenarioBatch, agents_at
from alignadv.sim.config import SimConfig
from alignadv.sim.core import eligible_agents
from alignadv.sim.observation import Observer, observe
from alignadv.sim.observation.config import ObservationConfig, layout, observation_preset
from alignadv.sim.observation.context import EgoInput, gather_agents
from alignadv.sim.observation.raycast import cast_agents
from alignadv.sim.route import localize

MD_PYTHON = REPO_ROOT / "benchmarks" / ".venv-metadrive" / "bin" / "python"
DUMP_SCRIPT = REPO_ROOT / "benchmarks" / "metadrive" / "obs_dump.py"
OUT = REPO_ROOT / "results" / "sim" / "obs_fidelity.json"
TOLERANCE = 0.01
"""A value agrees when |ours - MetaDrive| <= 0.01 (0.5 m at a 50 m range; 0.3 m of way-point offset)."""
POSE_FIELDS = (
    "side_detector",
    "lane_line",
    "lidar",
    "others",
    "waypoints",
    "nav_lateral",
    "nav_heading",
    "heading_diff",
)


def _dump(data: Path, out: Path, preset: str, policy: Path | None = None) -> str | None:
    """Run obs_dump.py with the MetaDrive venv (replaying the log, or driving `policy`); an error message or None."""
    if not MD_PYTHON.exists():
        return f"MetaDrive venv missing ({MD_PYTHON}); run bash benchmarks/metadrive/setup.sh"
    cmd = [str(MD_PYTHON), str(DUMP_SCRIPT), "--split-size", "--preset", preset, "--out", str(out)]
    if policy is not None:
        cmd += ["--policy", str(policy)]
    for sub in sorted(p for p in data.iterdir() if p.is_dir()):
        cmd += ["--data", str(sub)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        return f"obs_dump.py failed (rc {proc.returncode}): {proc.stderr.strip().splitlines()[-1:]}"
    return None


def our_observations(s: Scenario, dump: dict[str, np.ndarray], cfg: ObservationConfig) -> np.ndarray:
    """Our observation at MetaDrive's ego poses and frames, float32[S, D] (the log replayed, no spawn filter)."""
    batch = ScenarioBatch.from_scenarios([s])
    observer = Observer(cfg, batch, [s])
    steps = len(dump["t"])
    rows = np.zeros(steps, dtype=np.int64)
    t = dump["t"].astype(np.int64)
    xy = (dump["ego_xy"] - s.origin).astype(np.float32)
    heading = dump["ego_heading"].astype(np.float32)
    loc = localize(batch.route, xy, rows)
    frame = agents_at(batch, rows, t)
    shown = frame.valid & eligible_agents(batch, rows, SimConfig())
    agents = gather_agents(observer.shapes.take(rows), np.stack([frame.x, frame.y], -1), frame.heading,
                           np.stack([frame.vx, frame.vy], -1), shown, t)  # fmt: skip
    ego = EgoInput(
        xy=xy,
        heading=heading,
        speed=dump["ego_speed"].astype(np.float32),
        velocity=(
            dump["ego_velocity"].astype(np.float32)
            if "ego_velocity" in dump
            else dump["ego_speed"].astype(np.float32)[:, None] * np.stack([np.cos(heading), np.sin(heading)], -1)
        ),
        last_action=dump["last_action"].astype(np.float32)
        if "last_action" in dump
        else np.zeros((steps, 2), np.float32),
        prev_heading=dump["prev_heading"].astype(np.float32) if bool(dump.get("driven", False)) else heading,
        long=loc.long,
        lat=loc.lat,
    )
    return observe(cfg, batch.route, observer.ctx, rows, ego, agents)


MD_SHAPES = {
    "Pedestrian": (0.35, 0.35, True),
    "TrafficCone": (0.2, 0.2, True),
    "Cyclist": (0.2, 0.875, False),
    "TrafficBarrier": (0.15, 1.0, False),
}
"""MetaDrive object classes that are not sized by LENGTH/WIDTH: (half along, half across, disc)."""


def metadrive_objects_lidar(s: Scenario, dump: dict[str, np.ndarray], beams: int) -> np.ndarray:
    """An ideal 2-D lidar against MetaDrive's *own* objects (its poses and boxes from the dump), float32[S, beams].

    Where this disagrees with MetaDrive's reading, the difference is MetaDrive's physics (object
    heights against the 1.2 m ray plane, spawn transients, broad-phase staleness), not our shapes.
    """
    steps = len(dump["t"])
    n = max(1, int(np.bincount(dump["obj_step"], minlength=steps).max()) if len(dump["obj_step"]) else 1)
    xy = np.zeros((steps, n, 2), np.float32)
    yaw, hl, hw = (np.zeros((steps, n), np.float32) for _ in range(3))
    disc, mask = np.zeros((steps, n), bool), np.zeros((steps, n), bool)
    slot = np.zeros(steps, int)
    for st, oxy, h, length, width, cls in zip(dump["obj_step"], dump["obj_xy"], dump["obj_heading"], dump["obj_length"],
                                              dump["obj_width"], dump["obj_class"], strict=True):  # fmt: skip
        k = slot[st]
        slot[st] += 1
        along, across, is_disc = MD_SHAPES.get(str(cls), (length / 2, width / 2, False))
        xy[st, k], yaw[st, k], hl[st, k], hw[st, k], disc[st, k], mask[st, k] = (
            oxy - s.origin,
            h,
            along,
            across,
            is_disc,
            True,
        )
    ego = (dump["ego_xy"] - s.origin).astype(np.float32)
    return cast_agents(ego, dump["ego_heading"].astype(np.float32), beams, 50.0, xy, yaw, hl, hw, disc, mask)


def _stats(err: np.ndarray) -> dict[str, float]:
    q = np.percentile(err, [50, 95, 99]) if err.size else [np.nan] * 3
    return {
        "n": int(err.size),
        "mean": float(err.mean()),
        "p50": float(q[0]),
        "p95": float(q[1]),
        "p99": float(q[2]),
        "max": float(err.max()),
        "within_tol": float((err <= TOLERANCE).mean()),
    }


def compare(dump_dir: Path, real_dir: Path, cfg: ObservationConfig) -> dict[str, Any]:
    """Per-field error statistics of preset `cfg` against the dumps in `dump_dir` (module docstring)."""
    from alignadv.scenario.scenarionet import read_scenarionet_file

    fields = layout(cfg)
    errors: dict[str, list[np.ndarray]] = {k: [] for k in fields}
    per_scenario: dict[str, Any] = {}
    diagnosis = {"beams_off": 0, "metadrive_physics": 0, "our_shapes_or_objects": 0}
    for path in sorted(real_dir.rglob("*.pkl")):
        s = read_scenarionet_file(path)
        npz = dump_dir / f"{s.id}.npz"
        if not npz.exists():
            per_scenario[s.id] = {"skipped": "no MetaDrive dump"}
            continue
        dump = dict(np.load(npz))
        ours, theirs = our_observations(s, dump, cfg), dump["obs"]
        row: dict[str, Any] = {"steps": len(ours)}
        for name, sl in fields.items():
            err = np.abs(ours[:, sl] - theirs[:, sl]).ravel()
            errors[name].append(err)
            if name in ("side_detector", "lane_line", "lidar"):
                row[f"{name}_within_tol"] = round(float((err <= TOLERANCE).mean()), 4)
        md_lidar = metadrive_objects_lidar(s, dump, cfg.lidar_beams)
        off = np.abs(ours[:, fields["lidar"]] - theirs[:, fields["lidar"]]) > TOLERANCE
        physics = np.abs(md_lidar - theirs[:, fields["lidar"]]) > TOLERANCE
        diagnosis["beams_off"] += int(off.sum())
        diagnosis["metadrive_physics"] += int((off & physics).sum())
        diagnosis["our_shapes_or_objects"] += int((off & ~physics).sum())
        per_scenario[s.id] = row
    return {
        "preset": cfg.preset,
        "dim": cfg.dim,
        "tolerance": TOLERANCE,
        "fields": {k: _stats(np.concatenate(v)) for k, v in errors.items() if v},
        "lidar_diagnosis": diagnosis,
        "per_scenario": per_scenario,
    }


DIAGNOSIS_NOTE = (
    "lidar beams off tolerance, split by whether an ideal 2-D lidar on MetaDrive's own objects (its poses and boxes) "
    "also disagrees with MetaDrive (metadrive_physics: object heights vs the 1.2 m ray plane, spawn transients) or not "
    "(our_shapes_or_objects: e.g. the vehicle class from the median logged length vs MetaDrive's spawn-frame length)"
)


DRIVEN = {"cat_driven_e1": ("cat", REPO_ROOT / "results" / "experts" / "e1")}
"""Extra comparisons at policy-driven states (sideslip, real steering): name -> (preset, bundle driven in MetaDrive)."""


def run(
    quick: bool = False, dump_dir: Path | None = None, presets: tuple[str, ...] = ("scenarioenv", "cat")
) -> dict[str, Any]:
    """Dump (unless `dump_dir/<preset>` exists) and compare each preset, then the same at states a policy drives
    MetaDrive through (`DRIVEN`); writes results/sim/obs_fidelity.json."""
    real = get_settings().real_data_dir()
    if real is None:
        return {"skipped": "real ScenarioNet data not found (ALIGNADV_SCENARIONET_DIR)"}
    out: dict[str, Any] = {"tolerance": TOLERANCE, "note": DIAGNOSIS_NOTE, "presets": {}}
    jobs = [(p, p, None) for p in presets] + [(name, p, bundle) for name, (p, bundle) in DRIVEN.items()]
    with tempfile.TemporaryDirectory(prefix="obs_fidelity_") as tmp:
        for name, preset, bundle in jobs:
            folder = (dump_dir or Path(tmp)) / name
            if not folder.exists():
                policy = None
                if bundle is not None:
                    from benchmarks.metadrive.transfer_ours import export

                    policy = Path(tmp) / f"policy_{export([bundle], Path(tmp))[0]}.npz"
                err = _dump(real, folder, preset, policy)
                if err:
                    return {"skipped": f"peer unavailable: {err}"}
            out["presets"][name] = compare(folder, real, observation_preset(preset))
    heads = []
    for preset, res in out["presets"].items():
        names = res["fields"] if preset in DRIVEN else POSE_FIELDS  # driven states: the ego fields count too
        share = {k: res["fields"][k]["within_tol"] for k in names if k in res["fields"]}
        heads.append(f"{preset}: " + ", ".join(f"{k} {v:.1%}" for k, v in share.items()))
    out["headline"] = "within ±0.01 of MetaDrive — " + "; ".join(heads)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(out, indent=2) + "\n")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--dump", type=Path, help="folder with obs_dump.py outputs in <preset>/ subfolders (made if missing)"
    )
    args = ap.parse_args(argv)
    res = run(dump_dir=args.dump)
    brief = {p: {k: v for k, v in r.items() if k != "per_scenario"} for p, r in res.get("presets", {}).items()}
    print(json.dumps({"headline": res.get("headline", res.get("skipped")), "presets": brief}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
