"""Run the benchmarks: `python -m benchmarks.run [--quick] [--only NAME ...]` (what `make bench` calls).

Each `benchmarks/bench_<name>.py` defines `run(quick: bool = False) -> dict`. Every figure is
measured against a peer in the same run, reported as a ratio (this machine is shared and noisy);
no benchmark asserts a time. Results go to `benchmarks/results/<name>.json` with the machine,
the git revision and the command, and a table to `benchmarks/results/SUMMARY.md`.
"""

from __future__ import annotations

import argparse
import datetime as dt
import importlib
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def _git_rev() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE)
        return out.stdout.strip() or "unknown"
    except OSError:
        return "unknown"


def _machine() -> dict[str, Any]:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (0.0, 0.0, 0.0)
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_avg_1m": round(load[0], 2),
    }


def discover() -> list[str]:
    return sorted(p.stem.removeprefix("bench_") for p in HERE.glob("bench_*.py"))


def run_one(name: str, quick: bool) -> dict[str, Any]:
    module = importlib.import_module(f"benchmarks.bench_{name}")
    started = time.perf_counter()
    try:
        figures = module.run(quick=quick)
        status = "skipped" if "skipped" in figures else "ok"
    except Exception as exc:  # a failing benchmark is reported, the others still run
        figures, status = {"error": f"{type(exc).__name__}: {exc}", "traceback": traceback.format_exc()}, "error"
    return {
        "benchmark": name,
        "status": status,
        "command": f"make bench  # python -m benchmarks.run --only {name}{' --quick' if quick else ''}",
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "git_rev": _git_rev(),
        "machine": _machine(),
        "wall_s": round(time.perf_counter() - started, 2),
        "results": figures,
    }


def _summary_line(doc: dict[str, Any]) -> str:
    res = doc["results"]
    headline = str(res.get("headline") or res.get("error") or res.get("skipped") or "").replace("|", "\\|")
    return f"| {doc['benchmark']} | {doc['status']} | {headline} | {doc['date']} | {doc['git_rev']} |"


def write_summary() -> Path:
    rows = []
    for path in sorted(RESULTS.glob("*.json")):
        doc = json.loads(path.read_text())
        if "benchmark" in doc and "results" in doc:
            rows.append(_summary_line(doc))
    text = "| benchmark | status | headline | date | rev |\n|---|---|---|---|---|\n" + "\n".join(rows) + "\n"
    out = RESULTS / "SUMMARY.md"
    out.write_text(text)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="smaller workloads (smoke run)")
    parser.add_argument("--only", nargs="*", default=None, help=f"benchmarks to run (of: {', '.join(discover())})")
    args = parser.parse_args(argv)
    names = args.only or discover()
    unknown = sorted(set(names) - set(discover()))
    if unknown:
        print(f"error: unknown benchmark(s): {', '.join(unknown)}", file=sys.stderr)
        return 2
    RESULTS.mkdir(parents=True, exist_ok=True)
    failed = 0
    for name in names:
        print(f"== {name}", file=sys.stderr, flush=True)
        doc = run_one(name, args.quick)
        (RESULTS / f"{name}.json").write_text(json.dumps(doc, indent=2, default=str) + "\n")
        print(_summary_line(doc), file=sys.stderr)
        failed += doc["status"] == "error"
    print(f"summary: {write_summary()}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
