"""Vehicle response vs MetaDrive 0.4.3: our raycast vehicle and the kinematic bicycle on MetaDrive's probes.

The probes are recorded once in the MetaDrive venv and committed (`benchmarks/metadrive/vehicle_probe.py grid`
→ `benchmarks/metadrive/probe_data/vehicle_grid.json.gz`: 189 step inputs over speeds 0–25 m/s × steering
−1…1 × throttle −0.3 / 0 / 0.5, steering ramps, late steering steps, a throttle ramp and 24 random action
sequences; no traffic, engine / brake forces pinned to 800 N / 130 N·s). This benchmark replays every run in
our simulator's dynamics with the probe's own protocol (spawn at z = 0, 10 settling steps of [0, 0],
velocity set to v0 along the heading, then the actions; positions compared relative to the start of the
actions) and reports, per model:

- open-loop position error at 10 / 20 / 30 steps (p50, p90, max over runs);
- the yaw-rate response: mean heading rate over steps 5–30 of the step inputs with |steering| >= 0.05,
  v0 >= 3 m/s and MetaDrive's ego still moving (> 0.5 m/s) over the window, ours / MetaDrive's (the target
  is within 10 % everywhere);
- speed after 3 s with steering and no throttle (MetaDrive loses speed in turns), sideslip angle, and the
  yaw-rate build-up (steps to 63 % of the final heading rate after a steering step).

`run()` also renders `benchmarks/results/vehicle_yaw_rate.png`. With `--record` nothing changes here: the
probe data are inputs, not outputs. Standard library + NumPy + matplotlib; no MetaDrive needed.
"""

from __future__ import annotations

import dataclasses
import gzip
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.sim import vehicle
from alignadv.sim.config import SimConfig
from alignadv.sim.dynamics import apply_action

HERE = Path(__file__).resolve().parent
PROBE = HERE / "metadrive" / "probe_data" / "vehicle_grid.json.gz"
PLOT = HERE / "results" / "vehicle_yaw_rate.png"
F32 = np.float32


def load_probe(path: Path = PROBE) -> dict[str, Any]:
    with gzip.open(path, "rt") as f:
        data: dict[str, Any] = json.load(f)
    return data


def replay_raycast(runs: list[dict[str, Any]], settle_steps: int, config: SimConfig | None = None) -> list[np.ndarray]:
    """Every run through `sim.vehicle` in one batch: float64[steps, 7] per run, rows as the probe's
    (x, y, heading, vx, vy, yaw rate, speed), x / y relative to the pose at the start of the actions."""
    p = (config or SimConfig()).raycast
    b = len(runs)
    heading = np.array([r["start"][2] for r in runs])
    chassis = vehicle.spawn_chassis(np.zeros((b, 2), F32), heading.astype(F32), np.zeros((b, 2), F32), p)
    for _ in range(settle_steps):
        chassis, *_ = vehicle.step(chassis, np.zeros((b, 2), F32), p)
    # MetaDrive's set_velocity: v0 along the reported heading, vertical velocity kept
    _, _, h_rep, _, _ = _reported(chassis)
    v0 = np.array([r["v0"] for r in runs])
    moving = v0 > 0
    chassis[moving, 7] = v0[moving] * np.cos(h_rep[moving])
    chassis[moving, 8] = v0[moving] * np.sin(h_rep[moving])
    steps = max(len(r["actions"]) for r in runs)
    actions = np.zeros((steps, b, 2), F32)
    for i, r in enumerate(runs):
        actions[: len(r["actions"]), i] = r["actions"]
    start_xy = None
    out = np.zeros((steps, b, 7))
    for k in range(steps):
        before = chassis
        chassis, xy, h, speed, vel = vehicle.step(chassis, actions[k], p)
        if start_xy is None:  # the reported pose before the first action: the body before its last sub-step
            start_xy = _reported(before)[0]
        out[k, :, 0:2] = xy - start_xy
        out[k, :, 2] = h
        out[k, :, 3:5] = vel
        out[k, :, 5] = chassis[:, 12]
        out[k, :, 6] = speed
    return [out[: len(r["actions"]), i] for i, r in enumerate(runs)]


def _reported(chassis: np.ndarray) -> tuple[np.ndarray, ...]:
    """(xy, ·, heading, ·, ·) of the body itself (the probe's start pose is the body's after settling)."""
    q = chassis[:, 3:7].astype(np.float64)
    heading = np.arctan2(1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 3] ** 2), 2.0 * (q[:, 1] * q[:, 2] - q[:, 3] * q[:, 0]))
    return chassis[:, 0:2].astype(np.float64), None, heading, None, None


def replay_kinematic(runs: list[dict[str, Any]], config: SimConfig | None = None) -> list[np.ndarray]:
    """Every run through the kinematic bicycle from the probe's start pose and speed (no suspension to settle)."""
    cfg = config or SimConfig()
    out = []
    for r in runs:
        xy = np.zeros((1, 2), F32)
        h = np.array([r["start"][2]], F32)
        v = np.array([r["v0"]], F32)
        rows = []
        for a in r["actions"]:
            xy, h, v, _ = apply_action(xy, h, v, np.array([a], F32), cfg.dt, cfg.vehicle)
            vel = v[0] * np.array([math.cos(h[0]), math.sin(h[0])])
            rows.append([xy[0, 0], xy[0, 1], h[0], vel[0], vel[1], math.nan, v[0]])
        out.append(np.array(rows))
    return out


def replay_sequences(runs: list[dict[str, Any]], config: SimConfig) -> list[np.ndarray]:
    """`vehicle_probe.py sequences` runs in our dynamics: each from its real file's spawn (the SDC's first pose
    and logged velocity, as ScenarioEnv's reset), no traffic; float64[steps, 3] (x, y in the file frame, heading)."""
    from alignadv.scenario.scenarionet import read_scenarionet_file
    from alignadv.sim.batch import ScenarioBatch
    from alignadv.sim.core import reset
    from alignadv.sim.dynamics import advance

    out = []
    for r in runs:
        s = read_scenarionet_file(r["file"])
        state = reset(ScenarioBatch.from_scenarios([s]), config)  # the ego's spawn exactly as an episode's
        rows = []
        for a in r["actions"]:
            m = advance(state, np.array([a], F32), config)
            state = _Ego(m.xy, m.heading, m.speed, m.velocity, m.chassis)  # type: ignore[assignment]
            rows.append([m.xy[0, 0] + s.origin[0], m.xy[0, 1] + s.origin[1], m.heading[0]])
        out.append(np.array(rows, np.float64))
    return out


@dataclasses.dataclass(frozen=True)
class _Ego:
    """The fields `dynamics.advance` reads."""

    ego_xy: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    velocity: np.ndarray
    chassis: np.ndarray


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def _heading_rate(rows: np.ndarray, start_heading: float) -> np.ndarray:
    h = np.concatenate([[start_heading], rows[:, 2]])
    return _wrap(np.diff(h)) / 0.1


def compare(probe: dict[str, Any], ours: list[np.ndarray]) -> dict[str, Any]:
    """The model's agreement with MetaDrive on every probe run (module docstring)."""
    runs = probe["runs"]
    err: dict[int, list[float]] = {10: [], 20: [], 30: []}
    yaw_ratio, yaw_cells, speed_loss, slip, buildup = [], [], [], [], []
    for r, mine in zip(runs, ours, strict=True):
        md = np.array(r["rows"])
        md_xy = md[:, 0:2] - np.array(r["start"][0:2])
        gap = np.hypot(*(mine[:, 0:2] - md_xy).T)
        for k in err:
            if len(gap) >= k:
                err[k].append(float(gap[k - 1]))
        if r["kind"] == "step":
            steer, throttle = r["actions"][0]
            rate_md = _heading_rate(md, r["start"][2])[5:].mean()
            rate_ours = _heading_rate(mine, r["start"][2])[5:].mean()
            if abs(steer) >= 0.05 and r["v0"] >= 3.0 and md[5:, 6].min() > 0.5:  # still moving over the window
                ratio = rate_ours / rate_md if abs(rate_md) > 1e-6 else math.nan
                yaw_ratio.append(ratio)
                yaw_cells.append(
                    {"v0": r["v0"], "steer": steer, "throttle": throttle, "md": round(float(rate_md), 4),
                     "ours": round(float(rate_ours), 4), "ratio": round(float(ratio), 4)}
                )  # fmt: skip
                if throttle == 0.0:
                    speed_loss.append((r["v0"] - md[-1, 6], r["v0"] - mine[-1, 6]))
                beta_md = _wrap(np.arctan2(md[5:, 4], md[5:, 3]) - md[5:, 2])
                beta_ours = _wrap(np.arctan2(mine[5:, 4], mine[5:, 3]) - mine[5:, 2])
                slip.append((float(np.degrees(np.abs(beta_md)).mean()), float(np.degrees(np.abs(beta_ours)).mean())))
        if r["name"].startswith("steer_step_late"):
            for series, key in ((md, "md"), (mine, "ours")):
                rate = _heading_rate(series, r["start"][2])
                final = rate[-5:].mean()
                reached = np.flatnonzero(np.abs(rate[5:]) >= 0.63 * abs(final))
                buildup.append((r["v0"], key, int(reached[0]) + 1 if len(reached) else -1))
    ratios = np.array(yaw_ratio)
    loss = np.array(speed_loss)
    slips = np.array(slip)

    def pct(values: list[float]) -> dict[str, float]:
        a = np.array(values)
        return {
            "p50": round(float(np.percentile(a, 50)), 4),
            "p90": round(float(np.percentile(a, 90)), 4),
            "max": round(float(a.max()), 4),
            "n": len(a),
        }

    return {
        "position_error_m": {f"step_{k}": pct(v) for k, v in err.items()},
        "yaw_rate_ratio": {
            "median": round(float(np.nanmedian(ratios)), 4),
            "min": round(float(np.nanmin(ratios)), 4),
            "max": round(float(np.nanmax(ratios)), 4),
            "within_10pct": round(float(np.mean(np.abs(ratios - 1.0) <= 0.10)), 4),
            "cells": len(ratios),
        },
        "speed_loss_3s_mps": {
            "metadrive_mean": round(float(loss[:, 0].mean()), 3),
            "ours_mean": round(float(loss[:, 1].mean()), 3),
            "mean_abs_diff": round(float(np.abs(loss[:, 0] - loss[:, 1]).mean()), 3),
        },
        "sideslip_deg": {
            "metadrive_mean": round(float(slips[:, 0].mean()), 3),
            "ours_mean": round(float(slips[:, 1].mean()), 3),
            "mean_abs_diff": round(float(np.abs(slips[:, 0] - slips[:, 1]).mean()), 3),
        },
        "yaw_buildup_steps": buildup,
        "yaw_cells": yaw_cells,
    }


def plot(probe: dict[str, Any], raycast: dict[str, Any], kinematic: dict[str, Any], path: Path = PLOT) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, throttle in zip(axes, (0.0, 0.5), strict=True):
        for steer, color in ((0.2, "tab:blue"), (0.5, "tab:orange"), (1.0, "tab:red")):
            pick = [c for c in raycast["yaw_cells"] if c["steer"] == steer and c["throttle"] == throttle]
            kin = [c for c in kinematic["yaw_cells"] if c["steer"] == steer and c["throttle"] == throttle]
            v = [c["v0"] for c in pick]
            ax.plot(v, [c["md"] for c in pick], "o", color=color, label=f"MetaDrive, steer {steer}")
            ax.plot(v, [c["ours"] for c in pick], "-", color=color, label="raycast (ours)")
            ax.plot([c["v0"] for c in kin], [c["ours"] for c in kin], ":", color=color, label="kinematic (before)")
        ax.set_xlabel("speed at the step, m/s")
        ax.set_ylabel("mean heading rate, steps 5–30, rad/s")
        ax.set_title(f"steering step, throttle {throttle}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=1)
    fig.suptitle("Yaw-rate response: MetaDrive 0.4.3 vs our vehicle models (benchmarks/bench_vehicle.py)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run(quick: bool = False) -> dict[str, Any]:
    if not PROBE.exists():
        return {"skipped": f"no probe data at {PROBE} (bash benchmarks/metadrive/setup.sh, then vehicle_probe.py grid)"}
    probe = load_probe()
    runs = probe["runs"]
    raycast = compare(probe, replay_raycast(runs, probe["settle_steps"]))
    kinematic = compare(probe, replay_kinematic(runs))
    plot(probe, raycast, kinematic)
    r30, k30 = raycast["position_error_m"]["step_30"], kinematic["position_error_m"]["step_30"]
    yr = raycast["yaw_rate_ratio"]
    return {
        "headline": (
            f"probe grid ({len(runs)} runs): position error at 30 steps p90 {r30['p90']} m raycast vs "
            f"{k30['p90']} m kinematic; yaw-rate ratio {yr['min']}–{yr['max']} ({yr['within_10pct']:.0%} within 10 %)"
        ),
        "probe": {
            "file": str(PROBE.relative_to(HERE.parent)),
            "metadrive": probe["metadrive"],
            "forces": probe["forces"],
            "runs": len(runs),
        },
        "targets": {"yaw_rate_within": 0.10},
        "raycast": raycast,
        "kinematic": kinematic,
        "plot": str(PLOT.relative_to(HERE.parent)),
    }


if __name__ == "__main__":
    print(json.dumps(run(), indent=1)[:4000])
