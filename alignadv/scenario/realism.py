"""Realism of synthesised logs against real ones: per-feature distributions and Wasserstein distances.

Features (vehicles only, `AgentType.VEHICLE`, the SDC included; every valid frame of every scenario):

* speed (m/s): |velocity|, all valid frames (parked cars included).
* long_accel (m/s^2): central difference (v[t+1] - v[t-1]) / 2 dt projected on the heading at t, for
  frames with t-1, t, t+1 valid and speed >= MOVING_MPS.
* yaw_rate (rad/s): wrapped (heading[t+1] - heading[t-1]) / 2 dt, same frames.
* time_headway (s): bumper gap to the leader / own speed, for moving followers (>= MOVING_MPS). The
  leader is the nearest valid vehicle ahead (longitudinal offset > 0 in the follower's heading frame)
  within LANE_HALF_WIDTH_M laterally and LEADER_HEADING_TOL_RAD in heading; kept if <= HEADWAY_MAX_S.
* nn_distance (m): centre distance to the nearest other valid vehicle in the same frame (<= NN_MAX_M).
* ttc (s): constant-velocity time to collision with that leader, gap / (v - v_leader projected on
  the follower's heading), where closing faster than 0.1 m/s; kept if <= TTC_MAX_S.
* sdc_speed, sdc_long_accel, sdc_yaw_rate: the same three for the SDC alone - real SDC tracks come
  from the car's own localisation, free of the perception noise of other agents' tracks.

`compare` computes them for two scenario sets and, per feature, scipy's 1-Wasserstein distance W1 on
all samples and a trimmed W1 on the central 98 % of the real values (both sets clipped to the real
[p1, p99] range, so a few tracking glitches - heading flips, velocity spikes - do not dominate). The
grade uses `w1_rel` = trimmed W1 / the real robust spread (`robust_sd`). `write_report` saves
realism.json, realism.md and side-by-side histograms (PNG). Vectorised over agents and frame
blocks; reads no files and writes only where told.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import wasserstein_distance

from alignadv.scenario.types import AgentType, Scenario, wrap_angle

F = NDArray[np.float64]

MOVING_MPS: float = 1.0
"""m/s: vehicles slower than this are 'standing' for acceleration, yaw rate and headway."""
LANE_HALF_WIDTH_M: float = 1.8
"""Metres: lateral offset within which a vehicle ahead counts as the leader (half a lane)."""
LEADER_HEADING_TOL_RAD: float = np.pi / 4
"""Radians: a leader drives roughly the same way (within 45 degrees)."""
HEADWAY_MAX_S: float = 10.0
"""Seconds: headways above this are free driving, not following, and are dropped."""
TTC_MAX_S: float = 10.0
"""Seconds: longer constant-velocity TTCs carry no risk information and are dropped."""
NN_MAX_M: float = 100.0
"""Metres: nearest-neighbour distances beyond this (isolated vehicles) are dropped."""
TRIM_PERCENTILES: tuple[float, float] = (1.0, 99.0)
"""Real-value percentiles bounding the trimmed W1."""
_BLOCK = 24
"""Frames per block in the pairwise features (bounds the [frames, V, V] arrays)."""

FEATURES: dict[str, tuple[str, tuple[float, float]]] = {
    "speed": ("m/s", (0.0, 35.0)),
    "long_accel": ("m/s^2", (-5.0, 5.0)),
    "yaw_rate": ("rad/s", (-0.8, 0.8)),
    "time_headway": ("s", (0.0, 10.0)),
    "nn_distance": ("m", (0.0, 60.0)),
    "ttc": ("s", (0.0, 10.0)),
    "sdc_speed": ("m/s", (0.0, 35.0)),
    "sdc_long_accel": ("m/s^2", (-5.0, 5.0)),
    "sdc_yaw_rate": ("rad/s", (-0.8, 0.8)),
}
"""Feature name -> (unit, histogram range)."""


def _motion(vel: F, hd: F, valid: NDArray[np.bool_], dt: float) -> dict[str, F]:
    """speed, long_accel, yaw_rate of V vehicles over T frames (vel [V, T, 2], hd / valid [V, T])."""
    speed = np.linalg.norm(vel, axis=-1)
    mid = valid[:, :-2] & valid[:, 1:-1] & valid[:, 2:] & (speed[:, 1:-1] >= MOVING_MPS)
    dv = (vel[:, 2:] - vel[:, :-2]) / (2.0 * dt)  # [V, T-2, 2]
    h = hd[:, 1:-1]
    lon = dv[..., 0] * np.cos(h) + dv[..., 1] * np.sin(h)
    yaw = wrap_angle(hd[:, 2:] - hd[:, :-2]) / (2.0 * dt)
    return {"speed": speed[valid], "long_accel": lon[mid], "yaw_rate": yaw[mid]}


def _leaders(p: F, h: F, both: NDArray[np.bool_], half: F) -> tuple[NDArray[np.int64], NDArray[np.bool_], F]:
    """Leader index [b, V], whether there is one, and the bumper gap (m), for one block of frames."""
    rel = p[:, None, :, :] - p[:, :, None, :]  # [b, i, j, 2]: j relative to i
    c, s = np.cos(h)[:, :, None], np.sin(h)[:, :, None]
    lon = rel[..., 0] * c + rel[..., 1] * s
    lat = -rel[..., 0] * s + rel[..., 1] * c
    aligned = np.abs(wrap_angle(h[:, None, :] - h[:, :, None])) < LEADER_HEADING_TOL_RAD
    lon_c = np.where(both & (lon > 0.0) & (np.abs(lat) < LANE_HALF_WIDTH_M) & aligned, lon, np.inf)
    j = lon_c.argmin(axis=2)  # [b, i]
    ahead = np.take_along_axis(lon_c, j[..., None], axis=2)[..., 0]
    return j, np.isfinite(ahead), ahead - half[np.arange(half.shape[0])[None, :], j]


def _pairwise(pos: F, vel: F, hd: F, size: F, valid: NDArray[np.bool_]) -> dict[str, F]:
    """time_headway, nn_distance, ttc of V vehicles (inputs [V, T, ...], size [V, 2])."""
    out: dict[str, list[F]] = {"time_headway": [], "nn_distance": [], "ttc": []}
    eye = np.eye(pos.shape[0], dtype=bool)[None]
    half = 0.5 * (size[:, None, 0] + size[None, :, 0])  # [V, V]
    for t0 in range(0, pos.shape[1], _BLOCK):
        p, v = (np.swapaxes(x[:, t0 : t0 + _BLOCK], 0, 1) for x in (pos, vel))  # [b, V, 2]
        h = np.swapaxes(hd[:, t0 : t0 + _BLOCK], 0, 1)  # [b, V]
        ok = np.swapaxes(valid[:, t0 : t0 + _BLOCK], 0, 1)
        both = ok[:, :, None] & ok[:, None, :] & ~eye
        dist = np.where(both, np.linalg.norm(p[:, None] - p[:, :, None], axis=-1), np.inf)
        nn = dist.min(axis=2)
        out["nn_distance"].append(nn[ok & (nn <= NN_MAX_M)])
        j, has, gap = _leaders(p, h, both, half)
        speed = np.linalg.norm(v, axis=-1)
        v_lead = np.take_along_axis(v, np.repeat(j[..., None], 2, axis=-1), axis=1)  # [b, V, 2]
        closing = (v[..., 0] - v_lead[..., 0]) * np.cos(h) + (v[..., 1] - v_lead[..., 1]) * np.sin(h)
        follow = ok & has & (gap > 0.0) & (speed >= MOVING_MPS)
        thw = np.where(follow, gap / np.maximum(speed, 1e-6), np.inf)
        out["time_headway"].append(thw[follow & (thw <= HEADWAY_MAX_S)])
        ttc = np.where(follow & (closing > 0.1), gap / np.maximum(closing, 1e-6), np.inf)
        out["ttc"].append(ttc[np.isfinite(ttc) & (ttc <= TTC_MAX_S)])
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in out.items()}


def scenario_features(s: Scenario) -> dict[str, F]:
    """The features of one scenario: name -> float64[samples]."""
    a = s.agents
    veh = np.flatnonzero((a.type == AgentType.VEHICLE) & a.valid.any(axis=1))
    pos, vel = a.position[veh].astype(np.float64), a.velocity[veh].astype(np.float64)
    hd, valid = a.heading[veh].astype(np.float64), a.valid[veh]
    feats = _motion(vel, hd, valid, s.dt)
    feats.update(_pairwise(pos, vel, hd, a.size[veh, :2].astype(np.float64), valid))
    i = [s.sdc_index]
    sdc = _motion(a.velocity[i].astype(np.float64), a.heading[i].astype(np.float64), a.valid[i], s.dt)
    feats.update({f"sdc_{k}": v for k, v in sdc.items()})
    return feats


def set_features(scenarios: Iterable[Scenario]) -> tuple[dict[str, F], int]:
    """Features pooled over a set (name -> float64[samples]) and the number of scenarios."""
    pooled: dict[str, list[F]] = {k: [] for k in FEATURES}
    count = 0
    for s in scenarios:
        for k, v in scenario_features(s).items():
            pooled[k].append(v)
        count += 1
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in pooled.items()}, count


def _describe(x: F) -> dict[str, float | int | None]:
    if len(x) == 0:
        return {"n": 0, "mean": None, "std": None, "p10": None, "p50": None, "p90": None}
    p10, p50, p90 = np.percentile(x, [10, 50, 90])
    return {
        "n": len(x),
        "mean": float(x.mean()),
        "std": float(x.std()),
        "p10": float(p10),
        "p50": float(p50),
        "p90": float(p90),
    }


def robust_sd(x: F) -> float:
    """(p90 - p10) / 2.563: the standard deviation for a normal distribution, but blind to the few
    extreme values real tracks carry (heading flips, velocity spikes) that dominate their std."""
    if len(x) == 0:
        return 0.0
    p10, p90 = np.percentile(x, [10, 90])
    return float(p90 - p10) / 2.563


def trimmed_w1(synth: F, real: F) -> float:
    """W1 between both sets restricted to the real [p1, p99] range (the central 98 % of real values)."""
    lo, hi = np.percentile(real, TRIM_PERCENTILES)
    a, b = synth[(synth >= lo) & (synth <= hi)], real[(real >= lo) & (real <= hi)]
    return float(wasserstein_distance(a, b)) if len(a) and len(b) else float("nan")


def grade(w1_rel: float | None) -> str:
    """Verbal grade of a relative W1: close (< 0.15), fair (< 0.35), different (< 0.7), else off."""
    if w1_rel is None:
        return "n/a"
    return "close" if w1_rel < 0.15 else "fair" if w1_rel < 0.35 else "different" if w1_rel < 0.7 else "off"


def feature_row(name: str, synth: F, real: F) -> dict[str, Any]:
    """Summaries, W1, trimmed W1, relative W1 and grade of one feature."""
    row: dict[str, Any] = {"unit": FEATURES[name][0], "synthetic": _describe(synth), "real": _describe(real)}
    if len(synth) == 0 or len(real) == 0:
        return row | {"w1": None, "w1_trimmed": None, "w1_rel": None, "grade": "n/a"}
    spread = robust_sd(real)
    trimmed = trimmed_w1(synth, real)
    rel = trimmed / spread if spread > 0 and np.isfinite(trimmed) else None
    return row | {
        "w1": float(wasserstein_distance(synth, real)),
        "w1_trimmed": trimmed,
        "w1_rel": rel,
        "grade": grade(rel),
    }


@dataclass(frozen=True)
class RealismReport:
    """Per-feature statistics of both sets and their Wasserstein distances (JSON-ready in `rows`)."""

    synth_label: str
    real_label: str
    synth_scenarios: int
    real_scenarios: int
    rows: dict[str, dict[str, Any]]
    synth: dict[str, F]
    real: dict[str, F]

    def to_json(self) -> dict[str, Any]:
        return {
            "synth": self.synth_label,
            "real": self.real_label,
            "synth_scenarios": self.synth_scenarios,
            "real_scenarios": self.real_scenarios,
            "features": self.rows,
            "units": {k: FEATURES[k][0] for k in FEATURES},
            "trim_percentiles": list(TRIM_PERCENTILES),
        }


def compare(
    synth: Iterable[Scenario], real: Iterable[Scenario], synth_label: str = "synthetic", real_label: str = "real"
) -> RealismReport:
    """Features of both sets, their summaries and W1 distances (module docstring)."""
    fs, ns = set_features(synth)
    fr, nr = set_features(real)
    rows = {k: feature_row(k, fs[k], fr[k]) for k in FEATURES}
    return RealismReport(synth_label, real_label, ns, nr, rows, fs, fr)


def histogram_figure(report: RealismReport, path: Path) -> Path:
    """Side-by-side density histograms (synthetic vs real) of every feature, one panel each (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 10), dpi=100)
    FigureCanvasAgg(fig)
    sets = ((-0.5, report.synth, report.synth_label, "#3b7dd8"), (0.5, report.real, report.real_label, "#e8833a"))
    for k, (name, (unit, (lo, hi))) in enumerate(FEATURES.items()):
        ax = fig.add_subplot(3, 3, k + 1)
        edges = np.linspace(lo, hi, 26)
        width = (edges[1] - edges[0]) * 0.42
        for off, data, label, color in sets:
            if len(data[name]):
                dens, _ = np.histogram(np.clip(data[name], lo, hi), bins=edges, density=True)
                centres = 0.5 * (edges[:-1] + edges[1:]) + off * width
                ax.bar(centres, dens, width=width, color=color, label=f"{label} (n={len(data[name])})")
        row = report.rows[name]
        w = "n/a" if row["w1_rel"] is None else f"W1 = {row['w1']:.3g}, trimmed {row['w1_trimmed']:.3g} {unit}"
        ax.set_title(f"{name} [{unit}]\n{w} ({row['grade']})", fontsize=9)
        ax.tick_params(labelsize=8)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    title = (
        f"{report.synth_label} ({report.synth_scenarios} scenarios) vs {report.real_label} ({report.real_scenarios})"
    )
    fig.suptitle(f"Realism: {title}; values outside the axes are drawn in the end bins", fontsize=11)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def markdown_table(report: RealismReport) -> str:
    """The Wasserstein table as Markdown."""

    def num(x: float | None, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    def mp(d: dict[str, Any]) -> str:
        return "-" if d["mean"] is None else f"{d['mean']:.3g} / {d['p50']:.3g}"

    head = (
        "| feature | unit | synthetic mean / p50 | real mean / p50 | synthetic n | real n | W1 | trimmed W1 "
        "| trimmed W1 / real spread | grade |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    lines = [
        f"| {k} | {r['unit']} | {mp(r['synthetic'])} | {mp(r['real'])} | {r['synthetic']['n']} | {r['real']['n']} "
        f"| {num(r['w1'], '.3g')} | {num(r['w1_trimmed'], '.3g')} | {num(r['w1_rel'], '.2f')} | {r['grade']} |"
        for k, r in report.rows.items()
    ]
    return head + "\n".join(lines) + "\n"


def write_report(report: RealismReport, out_dir: Path | str, extra: dict[str, Any] | None = None) -> dict[str, Path]:
    """Write realism.json, realism.md and realism_histograms.png under out_dir; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = report.to_json() | (extra or {})
    paths = {"json": out / "realism.json", "md": out / "realism.md", "png": out / "realism_histograms.png"}
    paths["json"].write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    intro = (
        f"# Realism: {report.synth_label} vs {report.real_label}\n\n"
        f"{report.synth_scenarios} vs {report.real_scenarios} scenarios; "
        "definitions in `alignadv/scenario/realism.py`; "
        "grades: close < 0.15 <= fair < 0.35 <= different < 0.7 <= off (trimmed W1 / real robust spread).\n\n"
    )
    paths["md"].write_text(intro + markdown_table(report))
    histogram_figure(report, paths["png"])
    return paths
