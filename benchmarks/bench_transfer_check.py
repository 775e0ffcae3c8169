"""The MetaDrive transfer check inside `make bench` (results: this benchmark's `transfer_check.json`, the check's own
report `transfer.json`): `benchmarks/metadrive/transfer_check.sh` on the expert bundles.

Drives `results/experts/e1` and `e2` and two constant actions in our simulator and in MetaDrive 0.4.3 on the
real files and replays our action sequences open loop in MetaDrive (the script's docstring says how);
`benchmarks/results/transfer.json` holds the per-scenario and aggregate agreement. Without the MetaDrive venv
or the real files it reports why and measures nothing. Targets (issue 10): open-loop position error at 30
steps <= 1.0 m p90; closed loop, per policy bundle: per-scenario crash agreement >= 95 %, |Δ crash rate| <= 5 pp,
mean |ΔRC| <= 0.03, mean speed within 5 %. The same MetaDrive episodes are also compared with our earlier
model (the kinematic bicycle without contact response) in this run: `benchmarks/results/transfer_kinematic.json`.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from alignadv.settings import REPO_ROOT, get_settings

SCRIPT = REPO_ROOT / "benchmarks" / "metadrive" / "transfer_check.sh"
MD_PY = REPO_ROOT / "benchmarks" / ".venv-metadrive" / "bin" / "python"
OUT = REPO_ROOT / "benchmarks" / "results" / "transfer.json"
OUT_BEFORE = REPO_ROOT / "benchmarks" / "results" / "transfer_kinematic.json"
BUNDLES = (REPO_ROOT / "results" / "experts" / "e1", REPO_ROOT / "results" / "experts" / "e2")
TARGETS = {"open_loop_gap_30_p90_m": 1.0, "crash_agreement": 0.95, "crash_rate_diff": 0.05, "mean_abs_rc_diff": 0.03,
           "speed_rel_diff": 0.05}  # fmt: skip


def verdicts(report: dict[str, Any]) -> dict[str, Any]:
    """Each target, per policy bundle, as {"value", "target", "met"}."""
    out: dict[str, Any] = {}
    ol = report.get("open_loop", {}).get("gap_30_m")
    if ol:
        v = ol["p90"]
        out["open_loop_gap_30_p90_m"] = {"value": v, "target": TARGETS["open_loop_gap_30_p90_m"],
                                         "met": v <= TARGETS["open_loop_gap_30_p90_m"]}  # fmt: skip
    for name, p in report["policies"].items():
        if name.startswith("const_"):
            continue
        a = p["aggregate"]
        crash_diff = abs(a["crash_rate"]["ours"] - a["crash_rate"]["metadrive"])
        speed = abs(a["mean_speed"]["ours"] / a["mean_speed"]["metadrive"] - 1.0)
        rows = {
            "crash_agreement": (a["agreement"]["crash"], a["agreement"]["crash"] >= TARGETS["crash_agreement"]),
            "crash_rate_diff": (round(crash_diff, 4), crash_diff <= TARGETS["crash_rate_diff"] + 1e-9),
            "mean_abs_rc_diff": (a["mean_abs_rc_diff"], a["mean_abs_rc_diff"] <= TARGETS["mean_abs_rc_diff"]),
            "speed_rel_diff": (round(speed, 4), speed <= TARGETS["speed_rel_diff"]),
        }
        out[name] = {k: {"value": v, "target": TARGETS[k], "met": bool(m)} for k, (v, m) in rows.items()}
    return out


def _before(work: Path, data: list[Path]) -> dict[str, Any]:
    """The same MetaDrive episodes against our earlier model (kinematic bicycle, no contact response), in this run:
    our side re-driven in a copy of the work folder and compared -> benchmarks/results/transfer_kinematic.json."""
    kin = work.parent / "kinematic"
    shutil.copytree(work, kin)
    py = str(REPO_ROOT / ".venv" / "bin" / "python")
    args = [a for d in data for a in ("--data", str(d))] + ["--const", "0,0.5", "--const", "0.05,0.3"]
    subprocess.run([py, "-m", "benchmarks.metadrive.transfer_ours", "run", "--work", str(kin), *args, "--dynamics",
                    "kinematic", "--no-contact-response"], check=True, capture_output=True, cwd=REPO_ROOT)  # fmt: skip
    shutil.copy(work / "sequences.json", kin / "sequences.json")  # the open-loop replay keeps the current inputs
    subprocess.run([py, "-m", "benchmarks.metadrive.transfer_ours", "compare", "--work", str(kin), "--out",
                    str(OUT_BEFORE), "--replay", str(work / "replay.json.gz")], check=True, capture_output=True,
                   cwd=REPO_ROOT)  # fmt: skip
    rep = json.loads(OUT_BEFORE.read_text())
    return {
        "report": str(OUT_BEFORE.relative_to(REPO_ROOT)),
        "targets": verdicts(rep),
        "aggregate": {n: p["aggregate"] for n, p in rep["policies"].items()},
        "open_loop": rep.get("open_loop"),
    }


def run(quick: bool = False) -> dict[str, Any]:
    if not MD_PY.exists():
        setup = "bash benchmarks/metadrive/setup.sh"
        return {"skipped": f"peer unavailable: MetaDrive venv missing ({MD_PY}); run {setup}"}
    real = get_settings().real_data_dir()
    if real is None:
        return {"skipped": "real ScenarioNet data not found (ALIGNADV_SCENARIONET_DIR)"}
    data = [p for p in sorted(real.iterdir()) if p.is_dir()]
    with tempfile.TemporaryDirectory(prefix="alignadv_transfer_") as tmp:
        work = Path(tmp) / "work"
        env = {**os.environ, "OUT": str(OUT), "WORK": str(work), "DATA": " ".join(map(str, data))}
        proc = subprocess.run(["bash", str(SCRIPT), *map(str, BUNDLES)], capture_output=True, text=True, env=env,
                              timeout=3600, cwd=REPO_ROOT)  # fmt: skip
        if proc.returncode != 0:
            tail = proc.stderr.strip().splitlines()[-1:] if proc.stderr.strip() else []
            return {"error": f"transfer_check.sh exit code {proc.returncode}: {' '.join(tail)}"}
        before = _before(work, data)
    report = json.loads(Path(OUT).read_text())
    checks = verdicts(report)
    met = sum(1 for v in checks.values() for c in (v.values() if "value" not in v else [v]) if c["met"])
    total = sum(1 for v in checks.values() for _ in (v.values() if "value" not in v else [v]))
    heads = []
    for name, p in report["policies"].items():
        a = p["aggregate"]
        heads.append(f"{name}: crash {a['crash_rate']['ours']:.2f}/{a['crash_rate']['metadrive']:.2f} "
                     f"agree {a['agreement']['crash']:.0%}, |ΔRC| {a['mean_abs_rc_diff']:.3f}")  # fmt: skip
    ol = report.get("open_loop", {}).get("gap_30_m", {})
    return {
        "before": before,
        "headline": f"{met}/{total} targets met; open loop p90 @30 {ol.get('p90')} m; " + "; ".join(heads),
        "report": str(OUT.relative_to(REPO_ROOT)),
        "targets": checks,
        "aggregate": {n: p["aggregate"] for n, p in report["policies"].items()},
        "open_loop": report.get("open_loop"),
    }
