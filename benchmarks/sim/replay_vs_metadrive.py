"""Compare the simulator with MetaDrive 0.4.3 ScenarioEnv on the real ScenarioNet files.

    .venv/bin/python -m benchmarks.sim.replay_vs_metadrive     # writes results/sim/replay_vs_metadrive.json

Sources of MetaDrive numbers (any missing one is skipped and said so in the JSON):
  * the reference note `shared/reference/METADRIVE_SCENARIOENV.md` (Waymo replay table, nuScenes statements);
  * `benchmarks/results/metadrive_replay_real.json` (the benchmark engineer's ScenarioEnv runs: replay
    and constant [0, 0.5], with each episode's sampled engine and brake forces);
  * `results/sim/metadrive_probe/trace.json.gz` (recorded by benchmarks/metadrive/probe.py: per-step
    ScenarioEnv values on every file).

Sections: `replay` (our verdicts per scenario vs both MetaDrive sources), `same_pose` (our reward,
route completion, lateral offset and contact flags evaluated at MetaDrive's own replayed poses,
step by step), `constant_action` (closed loop with [0, 0.5]: verdicts and how far our ego drifts
from MetaDrive's), `overlaps` (recorded boxes that overlap in the data), `tracking` (the log-
following controller's error) and `synthetic` (replay of synthesised scenarios).
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import math
import platform
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from alignadv.geometry import pairwise_overlaps  # noqa: E402
from alignadv.scenario.scenarionet import read_scenarionet_file  # noqa: E402
from alignadv.scenario.types import AgentType, Scenario  # noqa: E402
from alignadv.settings import get_settings  # noqa: E402
from alignadv.sim.batch import ScenarioBatch  # noqa: E402
from alignadv.sim.config import SimConfig, VehicleLimits, replay_config  # noqa: E402
from alignadv.sim.core import rollout  # noqa: E402
from alignadv.sim.log_tracking import TrackingController, tracking_errors  # noqa: E402
from alignadv.sim.metrics import episode_metrics  # noqa: E402

OUT = ROOT / "results" / "sim" / "replay_vs_metadrive.json"
BENCH = ROOT / "benchmarks" / "results" / "metadrive_replay_real.json"
TRACE = ROOT / "results" / "sim" / "metadrive_probe" / "trace.json.gz"
# METADRIVE_SCENARIOENV.md, "Reference episode metrics (Waymo, layout-C sizes split)": replay steps, rc, d_end
NOTE_WAYMO = {
    "2a1e44d405a6833f": (81, 0.955, 3.8),
    "c403d5992cab9e0": (87, 0.958, 3.7),
    "250011f460de6135": (192, 0.955, 4.6),
    "4d320edc9cb801a3": (188, 0.952, 12.3),
    "6f85f27e0243fc10": (193, 0.959, 5.5),
    "dd0c8c27fdd6ef59": (191, 0.956, 9.5),
    "eb4b91b10ca94ff2": (195, 0.958, 2.5),
}
NOTE_NUSCENES_STEPS = {"scene-0553": 1, "scene-1100": 1, "scene-0757": 71}
RC_TOL = 0.0015  # the note rounds to 3 decimals


def _f(x: Any) -> Any:
    """JSON-friendly value (inf as the string "inf")."""
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else str(v)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _end(success: bool, oor: bool) -> str:
    return "arrive" if success else "out_of_road" if oor else "max"


def _episodes(bench: dict[str, Any], mode: str) -> dict[str, dict[str, Any]]:
    out = {}
    for ds in bench.get("datasets", []):
        for e in ds.get("modes", {}).get(mode, {}).get("episodes", []):
            if e.get("repeat", 0) == 0 and e.get("ok", True):
                out[str(e["id"])] = e
    return out


def _last_xy(s: Scenario) -> np.ndarray:
    valid = np.flatnonzero(s.agents.valid[s.sdc_index])
    return s.agents.position[s.sdc_index, valid[-1]]


def replay_section(scs: list[Scenario], bench: dict[str, Any] | None) -> list[dict[str, Any]]:
    b = ScenarioBatch.from_scenarios(scs, include_lanes=False)
    final, _ = rollout(b, None, replay_config(SimConfig()))
    m = episode_metrics(final)
    md = _episodes(bench, "replay") if bench else {}
    rows = []
    for i, s in enumerate(scs):
        ours = {
            "steps": int(m.length[i]),
            "end": _end(bool(m.success[i]), bool(m.out_of_road[i])),
            "route_completion_raw": float(m.route_completion_raw[i]),
            "crash": bool(m.crash[i]),
            "out_of_road": bool(m.out_of_road[i]),
            "reward": float(m.reward[i]),
            "cost": float(m.cost[i]),
            "d_end": float(np.linalg.norm(final.ego_xy[i] - _last_xy(s))),
            "on_line_steps": int(m.on_line_steps[i]),
            "min_ttc_s": _f(m.min_ttc[i]),
            "reference_length_m": float(b.route.length[i]),
        }
        row: dict[str, Any] = {"id": s.id, "source": s.source, "T": s.num_frames, "ours": ours}
        if s.id in NOTE_WAYMO:
            steps, rc, d_end = NOTE_WAYMO[s.id]
            row["note"] = {
                "steps": steps,
                "end": "arrive",
                "route_completion": rc,
                "crash": False,
                "out_of_road": False,
                "d_end": d_end,
            }
            row["agrees_with_note"] = (
                steps == ours["steps"]
                and abs(rc - ours["route_completion_raw"]) <= RC_TOL
                and ours["end"] == "arrive"
                and not ours["crash"]
                and not ours["out_of_road"]
                and abs(d_end - ours["d_end"]) <= 0.051
            )
        elif s.source == "nuscenes":
            row["note"] = {
                "end": "arrive",
                **({"steps": NOTE_NUSCENES_STEPS[s.id]} if s.id in NOTE_NUSCENES_STEPS else {}),
            }
            row["agrees_with_note"] = (
                ours["end"] == "arrive" and row["note"].get("steps", ours["steps"]) == ours["steps"]
            )
        if s.id in md:
            e = md[s.id]
            row["metadrive_run"] = {
                k: _f(e.get(k))
                for k in (
                    "steps",
                    "end",
                    "route_completion",
                    "crash",
                    "out_of_road",
                    "reward_sum",
                    "cost_sum",
                    "d_end",
                    "reference_length_m",
                )
            }
            row["agrees_with_run"] = {
                "steps": e["steps"] == ours["steps"],
                "end": e["end"] == ours["end"],
                "route_completion": abs(e["route_completion"] - ours["route_completion_raw"]) < 1e-4,
                "crash": bool(e["crash"]) == ours["crash"],
                "out_of_road": bool(e["out_of_road"]) == ours["out_of_road"],
                "reward_abs_diff": abs(e["reward_sum"] - ours["reward"]),
                "cost": e["cost_sum"] == ours["cost"],
                "reference_length_abs_diff_m": abs(e["reference_length_m"] - ours["reference_length_m"]),
            }
        rows.append(row)
    return rows


def same_pose_section(scs: list[Scenario], trace: dict[str, Any]) -> list[dict[str, Any]]:
    """Our step values at MetaDrive's replayed poses (identical: replay sets the log pose in both)."""
    by_id = {s.id: s for s in scs}
    eps = [e for e in trace["modes"]["replay"] if e["id"] in by_id]
    b = ScenarioBatch.from_scenarios([by_id[e["id"]] for e in eps], include_lanes=False)
    cfg = dataclasses.replace(replay_config(SimConfig()), success_done=False, out_of_road_done=False)
    _, infos = rollout(b, None, cfg, keep_infos=True)
    out = []
    for i, e in enumerate(eps):
        md = e["rows"][1:]
        n = len(md)

        def ours(name: str, i: int = i, n: int = n) -> np.ndarray:
            return np.array([getattr(x, name)[i] for x in infos[:n]])

        def theirs(key: str, md: list[dict[str, Any]] = md) -> np.ndarray:
            return np.array([r[key] for r in md])

        heading = np.array([x.reward_terms["heading"][i] for x in infos[:n]])
        reward = ours("reward")
        md_crash = theirs("crash_vehicle") | theirs("crash_object") | theirs("crash_human")
        out.append(
            {
                "id": e["id"],
                "steps": n,
                "reference_length_m": {"ours": float(b.route.length[i]), "metadrive": e["length"]},
                "max_abs_diff_rc_raw": float(np.abs(ours("rc_raw") - theirs("rc")).max()),
                "max_abs_diff_lateral_m": float(np.abs(ours("lateral") - theirs("lat")).max()),
                "max_abs_diff_heading_term": float(np.abs(heading - theirs("step_reward_heading")).max()),
                "steps_reward_diff_gt_1e-3": int((np.abs(reward - theirs("reward")) > 1e-3).sum()),
                "max_abs_diff_reward": float(np.abs(reward - theirs("reward")).max()),
                "on_white_steps": {
                    "ours": int(ours("on_white_line").sum()),
                    "metadrive": int(theirs("on_white").sum()),
                    "disagree": int((ours("on_white_line") != theirs("on_white")).sum()),
                },
                "on_yellow_steps": {
                    "ours": int(ours("on_yellow_line").sum()),
                    "metadrive": int(theirs("on_yellow").sum()),
                    "disagree": int((ours("on_yellow_line") != theirs("on_yellow")).sum()),
                },
                "crash_steps": {"ours": int(ours("crash").sum()), "metadrive": int(md_crash.sum())},
                "cost_abs_diff_sum": float(np.abs(ours("cost") - theirs("cost")).sum()),
            }
        )
    return out


def constant_section(scs: list[Scenario], bench: dict[str, Any] | None, trace: dict[str, Any] | None) -> dict[str, Any]:
    """Closed loop with the constant action [0, 0.5], each scenario with MetaDrive's sampled engine / brake forces."""
    md = _episodes(bench, "const") if bench else {}
    md_trace = {e["id"]: e["rows"] for e in trace["modes"]["const"]} if trace else {}
    rows = []
    for s in scs:
        e = md.get(s.id, {})
        engine, brake = e.get("ego_max_engine_force", 800.0), e.get("ego_max_brake_force", 130.0)
        limits = VehicleLimits(max_acceleration=4 * engine / 1100.0, brake_gain=4 * brake / (1100.0 * 0.02))
        b = ScenarioBatch.from_scenarios([s], include_lanes=False)
        policy = lambda st: np.array([[0.0, 0.5]], np.float32)  # noqa: E731
        final, _ = rollout(b, policy, SimConfig(vehicle=limits), record_trace=True)
        m = episode_metrics(final)
        row: dict[str, Any] = {
            "id": s.id,
            "ours": {
                "steps": int(m.length[0]),
                "end": _end(bool(m.success[0]), bool(m.out_of_road[0])),
                "route_completion_raw": float(m.route_completion_raw[0]),
                "crash_vehicle": bool(m.crash_vehicle[0]),
                "crash_human": bool(m.crash_human[0]),
                "crash_object": bool(m.crash_object[0]),
                "out_of_road": bool(m.out_of_road[0]),
            },
        }
        if e:
            row["metadrive_run"] = {
                k: _f(e.get(k))
                for k in (
                    "steps",
                    "end",
                    "route_completion",
                    "crash_vehicle",
                    "crash_object",
                    "crash_human",
                    "out_of_road",
                )
            }
            row["same_end"] = e["end"] == row["ours"]["end"]
            row["steps_diff"] = int(row["ours"]["steps"]) - int(e["steps"])
        if s.id in md_trace:
            pts = np.array([[r["x"], r["y"]] for r in md_trace[s.id]])
            ours_xy = final.trace[0, : len(pts), :2] - s.agents.position[s.sdc_index, 0]  # MetaDrive's origin
            err = np.linalg.norm(ours_xy - pts, axis=1)
            upto = min(int(m.length[0]) + 1, len(pts))
            row["position_gap_m"] = {f"step_{k}": _f(err[k]) for k in (10, 20, 40) if k < upto}
            row["position_gap_m"]["max_until_done"] = float(np.nanmax(err[:upto]))
        rows.append(row)
    same = [r["same_end"] for r in rows if "same_end" in r]
    return {"episodes": rows, "same_end_fraction": float(np.mean(same)) if same else None}


def overlap_section(scs: list[Scenario]) -> list[dict[str, Any]]:
    """Pairs of recorded boxes (any two tracks, SDC included) that overlap at some frame, per scenario."""
    out = []
    for s in scs:
        a = s.agents
        size = a.size[:, :2]
        pairs: set[tuple[int, int]] = set()
        frames = 0
        for t in range(s.num_frames):
            over = pairwise_overlaps(a.position[:, t], a.heading[:, t], size, a.valid[:, t])
            hit = np.argwhere(np.triu(over, 1))
            frames += bool(len(hit))
            pairs.update((int(i), int(j)) for i, j in hit)
        kinds: dict[str, int] = {}
        for i, j in pairs:
            key = "-".join(sorted((AgentType(int(a.type[i])).name, AgentType(int(a.type[j])).name)))
            kinds[key] = kinds.get(key, 0) + 1
        with_sdc = sum(s.sdc_index in p for p in pairs)
        out.append(
            {
                "id": s.id,
                "overlapping_pairs": len(pairs),
                "with_sdc": with_sdc,
                "frames_with_overlap": frames,
                "by_type_pair": kinds,
            }
        )
    return out


def tracking_section(scs: list[Scenario]) -> list[dict[str, Any]]:
    b = ScenarioBatch.from_scenarios(scs, include_lanes=False)
    ctl = TrackingController()
    cfg = dataclasses.replace(SimConfig(), success_done=False, out_of_road_done=False)
    final, _ = rollout(b, lambda st: ctl(b, st), cfg, record_trace=True)
    mean, worst = tracking_errors(b, final)
    return [{"id": s.id, "mean_m": float(mean[i]), "max_m": float(worst[i])} for i, s in enumerate(scs)]


def synthetic_section(n: int = 64) -> dict[str, Any]:
    try:
        from alignadv.scenario.synth.generate import synthesize

        scs = synthesize(n, seed=1)
    except Exception as exc:  # another module's work in progress: report, do not fail
        return {"skipped": f"{type(exc).__name__}: {exc}"}
    b = ScenarioBatch.from_scenarios(scs)
    cfg = dataclasses.replace(replay_config(SimConfig()), success_done=False)
    final, _ = rollout(b, None, cfg)
    m = episode_metrics(final)
    return {
        "scenarios": n,
        "seed": 1,
        "crashes": int(m.crash.sum()),
        "out_of_road": int(m.out_of_road.sum()),
        "route_completion_min": float(m.route_completion.min()),
        "run_to_log_end": bool(final.truncated.all()),
    }


def main() -> None:
    data = get_settings().real_data_dir()
    if data is None:
        raise SystemExit("real ScenarioNet data not found (set ALIGNADV_SCENARIONET_DIR)")
    scs = [read_scenarionet_file(p) for p in sorted(data.rglob("*.pkl"))]
    bench = json.loads(BENCH.read_text()) if BENCH.exists() else None
    trace = None
    if TRACE.exists():
        with gzip.open(TRACE, "rt") as f:
            trace = json.load(f)
    t0 = time.perf_counter()
    replay = replay_section(scs, bench)
    result = {
        "generated": time.strftime("%Y-%m-%d %H:%M:%S"),
        "command": "python -m benchmarks.sim.replay_vs_metadrive",
        "python": platform.python_version(),
        "numpy": np.__version__,
        "sources": {
            "note": "shared/reference/METADRIVE_SCENARIOENV.md",
            "metadrive_run": str(BENCH.relative_to(ROOT)) if bench else None,
            "metadrive_trace": str(TRACE.relative_to(ROOT)) if trace else None,
        },
        "config": "SimConfig() defaults (ScenarioEnv's); replay uses replay_config (no spawn filter), as ScenarioEnv",
        "replay": replay,
        "replay_summary": {
            "agree_with_note": sum(bool(r.get("agrees_with_note")) for r in replay),
            "compared_with_note": sum("note" in r for r in replay),
            "agree_with_run_all_flags": sum(
                all(v for k, v in r["agrees_with_run"].items() if isinstance(v, bool))
                for r in replay
                if "agrees_with_run" in r
            ),
            "compared_with_run": sum("agrees_with_run" in r for r in replay),
        },
        "same_pose": same_pose_section(scs, trace) if trace else "skipped: no trace",
        "constant_action": constant_section(scs, bench, trace),
        "overlaps": overlap_section(scs),
        "tracking": tracking_section(scs),
        "synthetic": synthetic_section(),
        "seconds": time.perf_counter() - t0,
    }
    OUT.write_text(json.dumps(result, indent=1, default=_f) + "\n")
    print(json.dumps(result["replay_summary"]), "constant same end:", result["constant_action"]["same_end_fraction"])


if __name__ == "__main__":
    main()
