"""Compare replay_check.py results: against the reference note, or two runs against each other.

Plain standard library; any Python 3.11 runs it (no MetaDrive needed).

    python benchmarks/metadrive/compare.py reference RESULTS.json [--write]
    python benchmarks/metadrive/compare.py runs ORIGINAL.json OTHER.json [--out REPORT.json]
    python benchmarks/metadrive/compare.py export-report ORIGINAL.json EXPORTED.json --out REPORT.json

``reference`` checks the rows against the tables of ``shared/reference/METADRIVE_SCENARIOENV.md``
(Waymo with layout-C sizes split, and the nuScenes statements), encoded below. ``--write`` stores
the comparison in RESULTS.json under ``reference_comparison``.

``runs`` matches episodes by scenario id and reports, per mode, whether the verdicts
(steps, end reason, crash, out-of-road, and rc / d_end within a tolerance) are equal.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

# ---- METADRIVE_SCENARIOENV.md, "Reference episode metrics (Waymo, layout-C sizes split)" ----
# replay: steps, end, rc, crash, oor, d_end      const [0, 0.5]: steps, end, rc, crash, oor
WAYMO = {
    "2a1e44d405a6833f": ((81, "arrive", 0.955, "no", False, 3.8), (46, "arrive", 0.953, "no", False)),
    "c403d5992cab9e0": ((87, "arrive", 0.958, "no", False, 3.7), (77, "arrive", 0.958, "veh", False)),
    "250011f460de6135": ((192, "arrive", 0.955, "no", False, 4.6), (37, "out_of_road", 0.359, "no", True)),
    "4d320edc9cb801a3": ((188, "arrive", 0.952, "no", False, 12.3), (168, "arrive", 0.954, "veh", False)),
    "6f85f27e0243fc10": ((193, "arrive", 0.959, "no", False, 5.5), (80, "out_of_road", 0.202, "veh", True)),
    "dd0c8c27fdd6ef59": ((191, "arrive", 0.956, "no", False, 9.5), (20, "out_of_road", 0.029, "no", True)),
    "eb4b91b10ca94ff2": ((195, "arrive", 0.958, "no", False, 2.5), (180, "arrive", 0.956, "veh", False)),
}
# ---- the nuScenes paragraph: only what the note states ----
NUSCENES_IDS = [
    "scene-0061",
    "scene-0103",
    "scene-0553",
    "scene-0655",
    "scene-0757",
    "scene-0796",
    "scene-0916",
    "scene-1077",
    "scene-1094",
    "scene-1100",
]
NUS_REPLAY_STEPS = {"scene-0553": 1, "scene-1100": 1, "scene-0757": 71}
NUS_CONST_OOR = {"scene-0061", "scene-0103", "scene-0796", "scene-0916", "scene-1077", "scene-1094"}
NUS_CONST_VEH = {"scene-0103", "scene-1094"}
NUS_CONST_ARRIVE_RC = {"scene-0655": 0.957, "scene-0757": 0.984}
NUS_CONST_STEP1 = {"scene-0553", "scene-1100"}

RC_TOL = 0.0015  # the note rounds to 3 decimals
D_TOL = 0.051  # the note rounds to 0.1 m


def crash_label(r: dict) -> str:
    return "veh" if r.get("crash_vehicle") else ("obj" if r.get("crash_object") else "no")


def episodes(results: dict, mode: str) -> dict[str, dict]:
    """First-pass episodes (repeat 0) of `mode`, keyed by scenario id, over all datasets."""
    out: dict[str, dict] = {}
    for ds in results.get("datasets", []):
        for r in ds.get("modes", {}).get(mode, {}).get("episodes", []):
            if r.get("repeat", 0) == 0:
                out[str(r.get("id"))] = r
        for f in ds.get("load_failures", []):
            out.setdefault(str(f.get("file")), {"ok": False, "error": f.get("error"), "file": f.get("file")})
    return out


def _check(diffs: list[str], name: str, got: Any, want: Any, tol: float | None = None) -> None:
    if tol is None:
        if got != want:
            diffs.append(f"{name}: got {got!r}, reference {want!r}")
    elif not isinstance(got, (int, float)) or abs(got - want) > tol:
        diffs.append(f"{name}: got {got!r}, reference {want!r} (tol {tol})")


def compare_reference(results: dict) -> dict:
    rows: list[dict] = []
    for mode in ("replay", "const"):
        eps = episodes(results, mode)
        if not eps:
            continue
        for sid, (rep, con) in WAYMO.items():
            r = eps.get(sid)
            diffs: list[str] = []
            if r is None or not r.get("ok"):
                diffs.append("missing or failed: " + str(r.get("error") if r else "not run"))
            else:
                ref = rep if mode == "replay" else con
                _check(diffs, "steps", r["steps"], ref[0])
                _check(diffs, "end", r["end"], ref[1])
                _check(diffs, "rc", r["route_completion"], ref[2], RC_TOL)
                _check(diffs, "crash", crash_label(r), ref[3])
                _check(diffs, "oor", r["out_of_road"], ref[4])
                if mode == "replay":
                    _check(diffs, "d_end", r["d_end"], ref[5], D_TOL)
            rows.append(
                {"dataset": "waymo", "mode": mode, "id": sid, "agree": not diffs, "diffs": diffs, "got": _brief(r)}
            )
        for sid in NUSCENES_IDS:
            r = eps.get(sid)
            diffs = []
            if r is None or not r.get("ok"):
                diffs.append("missing or failed: " + str(r.get("error") if r else "not run"))
            elif mode == "replay":
                _check(diffs, "end", r["end"], "arrive")
                if sid in NUS_REPLAY_STEPS:
                    _check(diffs, "steps", r["steps"], NUS_REPLAY_STEPS[sid])
                else:
                    _check(diffs, "rc", r["route_completion"], 0.95, 0.0105)  # "rc ~ 0.95"
                    _check(diffs, "crash", crash_label(r), "no")
            else:
                if sid in NUS_CONST_OOR:
                    _check(diffs, "end", r["end"], "out_of_road")
                    _check(diffs, "crash", crash_label(r), "veh" if sid in NUS_CONST_VEH else "no")
                else:
                    _check(diffs, "end", r["end"], "arrive")
                    if sid in NUS_CONST_ARRIVE_RC:
                        _check(diffs, "rc", r["route_completion"], NUS_CONST_ARRIVE_RC[sid], RC_TOL)
                    if sid in NUS_CONST_STEP1:
                        _check(diffs, "steps", r["steps"], 1)
                    if sid == "scene-0553":
                        _check(diffs, "rc", r["route_completion"], -33.0, 0.5)
                        _check(diffs, "oor", r["out_of_road"], True)
            rows.append(
                {"dataset": "nuscenes", "mode": mode, "id": sid, "agree": not diffs, "diffs": diffs, "got": _brief(r)}
            )
    return {
        "reference": "shared/reference/METADRIVE_SCENARIOENV.md",
        "tolerances": {"rc": RC_TOL, "d_end_m": D_TOL},
        "rows_compared": len(rows),
        "rows_agree": sum(r["agree"] for r in rows),
        "all_agree": all(r["agree"] for r in rows) and bool(rows),
        "rows": rows,
    }


def _brief(r: dict | None) -> dict | None:
    if not r or not r.get("ok"):
        return None
    return {
        "steps": r["steps"],
        "end": r["end"],
        "rc": round(float(r["route_completion"]), 4),
        "crash": crash_label(r),
        "oor": r["out_of_road"],
        "d_end": round(float(r["d_end"]), 2),
    }


def _content_diffs(ra: dict | None, rb: dict | None) -> list[str]:
    """Differences in what MetaDrive built at reset (track types, spawned objects, lanes, lights)."""
    if not ra or not rb or not ra.get("ok") or not rb.get("ok"):
        return []
    if "content" not in ra or "content" not in rb:
        return ["content not recorded (rerun replay_check.py)"]
    ca, cb = ra["content"], rb["content"]
    out = []
    for key in ("track_types", "spawned_at_reset", "lanes_built", "lights_at_reset", "n_dynamic_map_states"):
        if ca.get(key) != cb.get(key):
            out.append(f"{key}: original {ca.get(key)}, other {cb.get(key)}")
    return out


def compare_runs(a: dict, b: dict, rc_tol: float, d_tol: float) -> dict:
    report: dict[str, Any] = {"modes": {}}
    all_equal = True
    for mode in ("replay", "const", "random"):
        ea, eb = episodes(a, mode), episodes(b, mode)
        if not ea and not eb:
            continue
        rows = []
        for sid in sorted(set(ea) | set(eb)):
            ra, rb = ea.get(sid), eb.get(sid)
            diffs: list[str] = []
            if ra is None or rb is None:
                diffs.append("only in " + ("original" if rb is None else "other"))
            elif not ra.get("ok") or not rb.get("ok"):
                if ra.get("ok") != rb.get("ok"):
                    diffs.append(
                        f"ok: original {ra.get('ok')} ({ra.get('error')}), other {rb.get('ok')} ({rb.get('error')})"
                    )
            else:
                for k in ("T", "steps", "end", "out_of_road"):
                    _check(diffs, k, rb[k], ra[k])
                _check(diffs, "crash", crash_label(rb), crash_label(ra))
                _check(diffs, "rc", rb["route_completion"], ra["route_completion"], rc_tol)
                _check(diffs, "d_end", rb["d_end"], ra["d_end"], d_tol)
            content = _content_diffs(ra, rb)
            rows.append(
                {
                    "id": sid,
                    "equal": not diffs,
                    "diffs": diffs,
                    "content_equal": not content,
                    "content_diffs": content,
                    "original": _brief(ra),
                    "other": _brief(rb),
                }
            )
        eq = all(r["equal"] for r in rows)
        all_equal &= eq
        report["modes"][mode] = {
            "rows": rows,
            "n": len(rows),
            "n_equal": sum(r["equal"] for r in rows),
            "all_equal": eq,
            "n_content_equal": sum(r["content_equal"] for r in rows),
        }
    report["all_equal"] = all_equal and bool(report["modes"])
    report["tolerances"] = {"rc": rc_tol, "d_end_m": d_tol}
    return report


def load_and_run(exported: dict) -> tuple[list[dict], list[dict], bool]:
    """Per exported file: loads (restricted), MetaDrive sanity check, and each mode's run status."""
    files: list[dict] = []
    ds_info = []
    for ds in exported.get("datasets", []):
        ds_info.append(
            {
                "dir_layout": ds.get("layout"),
                "metadrive_read_dataset_summary": ds.get("metadrive_read_dataset_summary"),
                "n_files": ds.get("n_files"),
            }
        )
        runs: dict[str, dict[str, Any]] = {}
        for mode, m in ds.get("modes", {}).items():
            for r in m["episodes"]:
                runs.setdefault(Path(r["file"]).name, {})[mode] = "ok" if r.get("ok") else r.get("error")
        for f in ds.get("files", []):
            name = Path(f["file"]).name
            files.append(
                {
                    "file": name,
                    "id": f.get("id_file"),
                    "loads": True,
                    "md_sanity_check": f.get("md_sanity_check"),
                    "runs": runs.get(name, {}),
                }
            )
        for f in ds.get("load_failures", []):
            files.append({"file": Path(f["file"]).name, "loads": False, "error": f.get("error"), "runs": {}})
    all_run = bool(files) and all(
        f["loads"] and f["runs"] and all(v == "ok" for v in f["runs"].values()) for f in files
    )
    return files, ds_info, all_run


def export_report(
    original: dict, exported: dict, commands: list[str], logs: list[str], windowed: dict | None = None
) -> dict:
    """The export check: every exported file loads and runs, and its verdicts equal the original's."""
    cmp = compare_runs(original, exported, rc_tol=1e-3, d_tol=0.05)
    files, ds_info, all_run = load_and_run(exported)
    orig_ids = {i for m in ("replay", "const") for i in episodes(original, m)}
    exp_ids = {i for m in ("replay", "const") for i in episodes(exported, m)}
    numeric: dict[str, dict[str, float]] = {}
    for mode in ("replay", "const"):
        ea, eb = episodes(original, mode), episodes(exported, mode)
        both = [(ea[k], eb[k]) for k in ea if k in eb and ea[k].get("ok") and eb[k].get("ok")]
        if both:
            numeric[mode] = {
                f"max_abs_diff_{key}": max(abs(float(a[key]) - float(b[key])) for a, b in both)
                for key in ("route_completion", "d_end", "reward_sum", "cost_sum", "reference_length_m")
            }
    return {
        "check": "benchmarks/metadrive/export_check.sh",
        "commands": commands,
        "logs_tail": {Path(p).name: Path(p).read_text()[-3000:] for p in logs if Path(p).is_file()},
        "versions": exported.get("versions"),
        "exported_datasets": ds_info,
        "exported_files": files,
        "every_exported_file_loads_and_runs": all_run,
        "originals_missing_from_export": sorted(orig_ids - exp_ids),
        "exported_not_in_originals": sorted(exp_ids - orig_ids),
        "verdicts_equal": cmp["all_equal"] and not (orig_ids - exp_ids),
        "verdict_comparison": cmp,
        "content_equal": all(r["content_equal"] for m in cmp["modes"].values() for r in m["rows"]),
        "content_differences": sorted(
            {f"{r['id']}: {d}" for m in cmp["modes"].values() for r in m["rows"] for d in r["content_diffs"]}
        ),
        "numeric_differences": numeric,
        "windowed_export": _windowed(windowed) if windowed is not None else None,
        "original_run": {"argv": original.get("argv"), "versions": original.get("versions")},
        "exported_run": {"argv": exported.get("argv")},
    }


def _windowed(res: dict) -> dict:
    files, ds_info, all_run = load_and_run(res)
    ends: dict[str, dict[str, int]] = {}
    for mode in ("replay", "const"):
        for r in episodes(res, mode).values():
            key = r.get("end", "failed") if r.get("ok") else "failed"
            ends.setdefault(mode, {}).setdefault(key, 0)
            ends[mode][key] += 1
    return {
        "what": "import --window (91-frame windows) -> export -> replay_check; no originals to compare with",
        "n_files": len(files),
        "every_exported_file_loads_and_runs": all_run,
        "end_reasons": ends,
        "exported_datasets": ds_info,
        "failures": [f for f in files if not (f["loads"] and all(v == "ok" for v in f["runs"].values()))],
        "episodes": {
            mode: [_brief(r) | {"id": i} for i, r in episodes(res, mode).items() if r.get("ok")]
            for mode in ("replay", "const")
        },
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("reference")
    r.add_argument("results", type=Path)
    r.add_argument("--write", action="store_true")
    c = sub.add_parser("runs")
    c.add_argument("original", type=Path)
    c.add_argument("other", type=Path)
    c.add_argument("--rc-tol", type=float, default=1e-3)
    c.add_argument("--d-tol", type=float, default=0.05)
    c.add_argument("--out", type=Path)
    e = sub.add_parser("export-report")
    e.add_argument("original", type=Path)
    e.add_argument("exported", type=Path)
    e.add_argument("--out", type=Path, required=True)
    e.add_argument("--command", action="append", default=[])
    e.add_argument("--log", action="append", default=[])
    e.add_argument("--windowed", type=Path, help="replay_check results of a windowed export (load-and-run only)")
    args = ap.parse_args(argv)
    if args.cmd == "export-report":
        rep = export_report(
            json.loads(args.original.read_text()),
            json.loads(args.exported.read_text()),
            args.command,
            args.log,
            json.loads(args.windowed.read_text()) if args.windowed else None,
        )
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rep, indent=1) + "\n")
        for mode, m in rep["verdict_comparison"]["modes"].items():
            for row in m["rows"]:
                if not row["equal"]:
                    print(f"DIFFER {mode:6} {row['id']:18} {'; '.join(row['diffs'])}")
                if not row["content_equal"] and mode == "replay":
                    print(f"CONTENT {row['id']:18} {'; '.join(row['content_diffs'])}")
            print(f"{mode}: {m['n_equal']}/{m['n']} verdicts equal")
        if rep["windowed_export"] is not None:
            w = rep["windowed_export"]
            print(f"windowed export: {w['n_files']} files, all load and run: {w['every_exported_file_loads_and_runs']}")
        print("same content built (track types, spawned objects, lanes, lights):", rep["content_equal"])
        print(
            f"every exported file loads and runs: {rep['every_exported_file_loads_and_runs']}; "
            f"verdicts equal: {rep['verdicts_equal']}; wrote {args.out}"
        )
        ok = rep["every_exported_file_loads_and_runs"] and rep["verdicts_equal"]
        if rep["windowed_export"] is not None:
            ok = ok and rep["windowed_export"]["every_exported_file_loads_and_runs"]
        return 0 if ok else 1
    if args.cmd == "reference":
        res = json.loads(args.results.read_text())
        rep = compare_reference(res)
        for row in rep["rows"]:
            mark = "agree " if row["agree"] else "DIFFER"
            print(f"{mark} {row['dataset']:8} {row['mode']:6} {row['id']:18} {row['got']} {'; '.join(row['diffs'])}")
        print(f"{rep['rows_agree']}/{rep['rows_compared']} rows agree with the reference")
        if args.write:
            res["reference_comparison"] = rep
            args.results.write_text(json.dumps(res, indent=1) + "\n")
        return 0 if rep["all_agree"] else 1
    a, b = json.loads(args.original.read_text()), json.loads(args.other.read_text())
    rep = compare_runs(a, b, args.rc_tol, args.d_tol)
    for mode, m in rep["modes"].items():
        for row in m["rows"]:
            print(f"{'equal ' if row['equal'] else 'DIFFER'} {mode:6} {row['id']:18} {'; '.join(row['diffs'])}")
        print(f"{mode}: {m['n_equal']}/{m['n']} equal")
    if args.out:
        args.out.write_text(json.dumps(rep, indent=1) + "\n")
    return 0 if rep["all_equal"] else 1


if __name__ == "__main__":
    sys.exit(main())
