"""Map and route statistics of scenario sets, and how far the synthesised maps are from the real ones.

What a driving policy meets on a map, per scenario (all from the map polylines and the SDC's log):

* lane_spacing (m): distance from each lane's midpoint to the nearest parallel lane centre line (heading
  within 20°, 2–6 m away): the lane width as the lanes themselves lay it out (sources leave `lane_width` 0).
* lane_count: lanes running the SDC's way (heading within 30°) that cross a 24 m line through its start,
  perpendicular to its heading, within 3 m of that line (its own lane included).
* curvature (1/m): |κ| of every lane centre line, resampled every 2 m, over 6 m chords.
* junction_turn (deg): total heading change of each connector lane (a lane with both a predecessor and a
  successor, shorter than 60 m, turning at least 10°): the turns a junction offers.
* route_turn_30m (deg): |net heading change| of the SDC's route over its first 30 m.
* route_min_radius_30m (m): the tightest radius of the route's first 30 m (heading change over 5 m chords,
  capped at 500 m): sharp turns right at the start.
* sdc_initial_speed (m/s): the SDC's speed at the episode start (frame 0).

`compare_maps` pools each statistic over both sets and reports, as the realism report does
(`realism.trimmed_w1` / `robust_sd` / `grade`), the trimmed Wasserstein distance relative to the real
spread; `per_scenario` gives each scenario's own values (the per-file diagnosis). Pure computation.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import wasserstein_distance

from alignadv.scenario.realism import grade, robust_sd, trimmed_w1
from alignadv.scenario.types import Scenario, wrap_angle

F = NDArray[np.float64]
STATS: dict[str, tuple[str, tuple[float, float]]] = {
    "lane_spacing": ("m", (2.0, 6.0)),
    "lane_count": ("lanes", (0.0, 8.0)),
    "curvature": ("1/m", (0.0, 0.2)),
    "junction_turn": ("deg", (0.0, 180.0)),
    "route_turn_30m": ("deg", (0.0, 120.0)),
    "route_min_radius_30m": ("m", (0.0, 500.0)),
    "sdc_initial_speed": ("m/s", (0.0, 25.0)),
}
"""Statistic -> (unit, plot range)."""
RESAMPLE_M = 2.0
CHORD_M = 6.0
MAX_RADIUS_M = 500.0


def _resample(points: F, step: float) -> F:
    """A polyline resampled every `step` metres (the first point kept; at least the two ends)."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 1e-6:
        return points[:1]
    grid = np.arange(0.0, s[-1] + 1e-9, step)
    return np.stack([np.interp(grid, s, points[:, 0]), np.interp(grid, s, points[:, 1])], axis=1)


def _headings(points: F) -> F:
    d = np.diff(points, axis=0)
    return np.arctan2(d[:, 1], d[:, 0])


def _lanes(s: Scenario) -> list[F]:
    pl = s.map.lanes
    return [np.asarray(pl.points[pl.offsets[i] : pl.offsets[i + 1]], np.float64) for i in range(len(pl))]


def lane_curvatures(lanes: list[F]) -> F:
    """|κ| samples (1/m) of every lane: heading change over CHORD_M chords of the 2 m resampled line."""
    k = round(CHORD_M / RESAMPLE_M)
    out = []
    for pts in lanes:
        r = _resample(pts, RESAMPLE_M)
        if len(r) < k + 2:
            continue
        h = _headings(r)
        out.append(np.abs(wrap_angle(h[k:] - h[:-k])) / CHORD_M)
    return np.concatenate(out) if out else np.zeros(0)


def lane_spacing(lanes: list[F]) -> F:
    """Distance from each lane's midpoint to the nearest parallel lane centre line (module docstring)."""
    from scipy.spatial import cKDTree

    pts, owner, heads = [], [], []
    mids: list[tuple[int, F, float]] = []
    for i, lane in enumerate(lanes):
        r = _resample(lane, 1.0)
        if len(r) < 3:
            continue
        h = _headings(r)
        pts.append(r[:-1])
        heads.append(h)
        owner.append(np.full(len(h), i))
        m = len(h) // 2
        mids.append((i, r[m], float(h[m])))
    if len(mids) < 2:
        return np.zeros(0)
    tree = cKDTree(np.concatenate(pts))
    all_owner, all_head = np.concatenate(owner), np.concatenate(heads)
    out = []
    for i, mid, hd in mids:
        near = np.asarray(tree.query_ball_point(mid, 6.0), np.intp)
        if not len(near):
            continue
        near = near[all_owner[near] != i]
        d = np.linalg.norm(tree.data[near] - mid, axis=1)
        dh = np.abs(wrap_angle(all_head[near] - hd))
        parallel = (np.minimum(dh, np.pi - dh) < np.radians(20)) & (d >= 2.0)
        if parallel.any():
            out.append(float(d[parallel].min()))
    return np.asarray(out)


def lane_count(s: Scenario, lanes: list[F]) -> float:
    """Lanes running the SDC's way across its start (module docstring)."""
    a = s.agents
    start = np.asarray(a.position[s.sdc_index, 0], np.float64)
    hd = float(a.heading[s.sdc_index, 0])
    fwd, left = np.array([np.cos(hd), np.sin(hd)]), np.array([-np.sin(hd), np.cos(hd)])
    n = 0
    for pts in lanes:
        r = _resample(pts, 1.0)
        if len(r) < 2:
            continue
        rel = r - start
        along, across = rel @ fwd, rel @ left
        near = (np.abs(along) <= 3.0) & (np.abs(across) <= 12.0)
        if not near.any():
            continue
        q = int(np.flatnonzero(near)[0])
        b = r[min(q + 1, len(r) - 1)] - r[max(q - 1, 0)]
        if abs(wrap_angle(np.arctan2(b[1], b[0]) - hd)) < np.radians(30):
            n += 1
    return float(n)


def junction_turns(s: Scenario, lanes: list[F]) -> F:
    """Total heading change (deg) of every connector lane turning >= 10° (module docstring)."""
    succ = np.asarray(s.map.lane_successors).reshape(-1, 2)
    has_in, has_out = set(succ[:, 1].tolist()), set(succ[:, 0].tolist())
    out = []
    for i, pts in enumerate(lanes):
        if i not in has_in or i not in has_out or len(pts) < 2:
            continue
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        r = _resample(pts, 1.0)
        if length >= 60.0 or len(r) < 3:
            continue
        turn = abs(float(np.degrees(np.sum(wrap_angle(np.diff(_headings(r)))))))
        if turn >= 10.0:
            out.append(turn)
    return np.asarray(out)


def route_shape(s: Scenario, within: float = 30.0) -> tuple[float, float]:
    """(|net heading change| deg, tightest radius m) of the route's first `within` metres."""
    r = _resample(np.asarray(s.route, np.float64), 1.0)
    if len(r) < 3:
        return 0.0, MAX_RADIUS_M
    r = r[: int(within) + 1]
    h = _headings(r)
    turn = abs(float(np.degrees(np.sum(wrap_angle(np.diff(h))))))
    k = 5
    if len(h) <= k:
        return turn, MAX_RADIUS_M
    dh = np.abs(wrap_angle(h[k:] - h[:-k]))
    radius = float(np.min(np.where(dh > 1e-6, k / np.maximum(dh, 1e-9), np.inf)))
    return turn, min(radius, MAX_RADIUS_M)


def scenario_map_stats(s: Scenario) -> dict[str, F]:
    """Every statistic of one scenario, as sample arrays (one value for the per-scenario ones)."""
    lanes = _lanes(s)
    turn, radius = route_shape(s)
    v0 = float(np.hypot(*np.asarray(s.agents.velocity[s.sdc_index, 0], np.float64)))
    return {
        "lane_spacing": lane_spacing(lanes),
        "lane_count": np.array([lane_count(s, lanes)]),
        "curvature": lane_curvatures(lanes),
        "junction_turn": junction_turns(s, lanes),
        "route_turn_30m": np.array([turn]),
        "route_min_radius_30m": np.array([radius]),
        "sdc_initial_speed": np.array([v0]),
    }


def _row(unit: str, synth: F, real: F) -> dict[str, Any]:
    def describe(x: F) -> dict[str, Any]:
        if not len(x):
            return {"n": 0, "mean": None, "p10": None, "p50": None, "p90": None}
        p10, p50, p90 = np.percentile(x, [10, 50, 90])
        return {"n": len(x), "mean": float(x.mean()), "p10": float(p10), "p50": float(p50), "p90": float(p90)}

    row: dict[str, Any] = {"unit": unit, "synthetic": describe(synth), "real": describe(real)}
    if not len(synth) or not len(real):
        return row | {"w1": None, "w1_trimmed": None, "w1_rel": None, "grade": "n/a"}
    spread = robust_sd(real)
    trimmed = trimmed_w1(synth, real)
    rel = trimmed / spread if spread > 0 and np.isfinite(trimmed) else None
    return row | {"w1": float(wasserstein_distance(synth, real)), "w1_trimmed": trimmed, "w1_rel": rel,
                  "grade": grade(rel)}  # fmt: skip


def compare_maps(synth: Iterable[Scenario], real: Iterable[Scenario]) -> dict[str, Any]:
    """Pooled statistics of both sets, their W1 distances, and the real scenarios' own values."""
    pooled: dict[str, dict[str, list[F]]] = {"synthetic": {k: [] for k in STATS}, "real": {k: [] for k in STATS}}
    per_real: dict[str, dict[str, float | None]] = {}
    counts = {"synthetic": 0, "real": 0}
    for label, scenarios in (("synthetic", synth), ("real", real)):
        for s in scenarios:
            st = scenario_map_stats(s)
            counts[label] += 1
            for k, v in st.items():
                pooled[label][k].append(v)
            if label == "real":
                per_real[s.id] = {k: (float(v[0]) if len(v) == 1 else (float(np.median(v)) if len(v) else None))
                                  for k, v in st.items()}  # fmt: skip
    flat = {lab: {k: np.concatenate(v) if v else np.zeros(0) for k, v in d.items()} for lab, d in pooled.items()}
    rows = {k: _row(unit, flat["synthetic"][k], flat["real"][k]) for k, (unit, _) in STATS.items()}
    return {"scenarios": counts, "statistics": rows, "real_per_scenario": per_real, "_samples": flat}


def markdown(report: dict[str, Any], synth_label: str, real_label: str) -> str:
    def num(x: float | None, fmt: str = ".3g") -> str:
        return "-" if x is None else format(x, fmt)

    lines = [
        f"# Map statistics: {synth_label} vs {real_label}",
        "",
        f"{report['scenarios']['synthetic']} vs {report['scenarios']['real']} scenarios; definitions in "
        "`alignadv/scenario/map_stats.py`; grades as the realism report (trimmed W1 / real robust spread: "
        "close < 0.15 <= fair < 0.35 <= different < 0.7 <= off).",
        "",
        "| statistic | unit | synthetic p10 / p50 / p90 | real p10 / p50 / p90 | synthetic n | real n | trimmed W1 "
        "| / real spread | grade |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, r in report["statistics"].items():
        sy, re_ = r["synthetic"], r["real"]
        lines.append(
            f"| {k} | {r['unit']} | {num(sy['p10'])} / {num(sy['p50'])} / {num(sy['p90'])} | {num(re_['p10'])} / "
            f"{num(re_['p50'])} / {num(re_['p90'])} | {sy['n']} | {re_['n']} | {num(r['w1_trimmed'])} "
            f"| {num(r['w1_rel'], '.2f')} | {r['grade']} |"
        )
    lines += ["", "Per real scenario (medians of the per-lane statistics):", ""]
    keys = list(STATS)
    lines.append("| scenario | " + " | ".join(keys) + " |")
    lines.append("|---|" + "---|" * len(keys))
    for sid, vals in report["real_per_scenario"].items():
        lines.append(f"| {sid} | " + " | ".join(num(vals[k]) for k in keys) + " |")
    return "\n".join(lines) + "\n"


def write_map_report(report: dict[str, Any], out_dir: Path | str, synth_label: str, real_label: str) -> dict[str, Path]:
    """map_stats.json, map_stats.md and map_stats.png (histograms) under out_dir."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "map_stats.json", "md": out / "map_stats.md", "png": out / "map_stats.png"}
    doc = {k: v for k, v in report.items() if not k.startswith("_")} | {"synth": synth_label, "real": real_label}
    paths["json"].write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    paths["md"].write_text(markdown(report, synth_label, real_label))
    fig = Figure(figsize=(14, 7), dpi=100)
    FigureCanvasAgg(fig)
    for i, (k, (unit, (lo, hi))) in enumerate(STATS.items()):
        ax = fig.add_subplot(2, 4, i + 1)
        edges = np.linspace(lo, hi, 21)
        for label, color in (("synthetic", "#3b7dd8"), ("real", "#e8833a")):
            x = report["_samples"][label][k]
            if len(x):
                label_n = f"{label} ({len(x)})"
                ax.hist(np.clip(x, lo, hi), bins=edges.tolist(), density=True, alpha=0.55, color=color, label=label_n)
        ax.set_title(f"{k} [{unit}] ({report['statistics'][k]['grade']})", fontsize=9)
        ax.tick_params(labelsize=8)
        ax.legend(fontsize=7)
    fig.suptitle(f"Map statistics: {synth_label} vs {real_label}", fontsize=11)
    fig.tight_layout()
    fig.savefig(paths["png"])
    return paths
