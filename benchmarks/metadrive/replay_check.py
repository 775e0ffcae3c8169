"""Run ScenarioNet pickles through MetaDrive 0.4.3's ScenarioEnv and record per-scenario verdicts.

Reference tool only: run it with the separate venv's interpreter
(``benchmarks/.venv-metadrive/bin/python``, created by ``benchmarks/metadrive/setup.sh``). The
``alignadv`` package never imports MetaDrive.

Example::

    benchmarks/.venv-metadrive/bin/python benchmarks/metadrive/replay_check.py \
        --data /work/shared/data/scenarionet/waymo --split-size --mode both --out /tmp/waymo.json

``--data`` may be given several times. Each DIR is either a folder of ``*.pkl`` scenario files or
a ScenarioNet dataset (``dataset_summary.pkl`` + ``dataset_mapping.pkl``). Every scenario is run
in ScenarioEnv with the defaults except ``data_directory``, ``num_scenarios``, ``use_render=False``,
``log_level=ERROR`` and, in replay mode, ``agent_policy=ReplayEgoCarPolicy``. An episode runs
until MetaDrive reports done or until the step cap (default: T-1 steps, the last logged frame).

Safety: every pickle (scenario, summary, mapping) is read with a restricted unpickler (an
allow-list of numpy/collections/builtins globals); MetaDrive's own ``pickle.load`` calls are
redirected to it. The asset download is disabled before any env exists, and ``urllib`` downloads
are made to fail, so the run is offline.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import io
import json
import logging
import math
import os
import pickle
import platform
import shutil
import sys
import tempfile
import time
import traceback
import types
from pathlib import Path
from typing import Any

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np

SUMMARY_FILE = "dataset_summary.pkl"
MAPPING_FILE = "dataset_mapping.pkl"

# --------------------------------------------------------------------------------------------
# Restricted unpickling
# --------------------------------------------------------------------------------------------

_NUMPY_MULTIARRAY = ("numpy.core.multiarray", "numpy._core.multiarray")
_NUMPY_NUMERIC = ("numpy.core.numeric", "numpy._core.numeric")


def _allowed_global(module: str, name: str) -> Any:
    """Map an allowed pickle global to the object to use, or raise UnpicklingError."""
    if module in _NUMPY_MULTIARRAY and name in ("_reconstruct", "scalar"):
        return getattr(np._core.multiarray, name)
    if module in _NUMPY_NUMERIC and name == "_frombuffer":
        return np._core.numeric._frombuffer
    if module == "numpy" and name in ("ndarray", "dtype"):
        return getattr(np, name)
    if module == "collections" and name in ("defaultdict", "OrderedDict"):
        return getattr(collections, name)
    if module == "builtins" and name in (
        "int",
        "float",
        "str",
        "bool",
        "list",
        "dict",
        "set",
        "tuple",
        "frozenset",
        "complex",
        "bytes",
    ):
        return getattr(__import__("builtins"), name)
    if module == "metadrive.scenario.scenario_description" and name == "ScenarioDescription":
        return dict
    raise pickle.UnpicklingError(f"global {module}.{name} is not allowed")


class RestrictedUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        return _allowed_global(module, name)


def restricted_load(f: io.BufferedIOBase) -> Any:
    return RestrictedUnpickler(f).load()


def restricted_load_path(path: str | os.PathLike[str]) -> Any:
    with open(path, "rb") as f:
        return restricted_load(f)


# --------------------------------------------------------------------------------------------
# Offline / safety patches (must run before any MetaDrive env is created)
# --------------------------------------------------------------------------------------------


def _no_download(*_a: Any, **_k: Any) -> Any:
    raise RuntimeError("network download attempted inside replay_check (disabled; run offline)")


def patch_metadrive() -> dict[str, Any]:
    """Disable asset pulling and route MetaDrive's pickle loads through the restricted unpickler."""
    import urllib.request

    urllib.request.urlretrieve = _no_download  # type: ignore[assignment]

    import metadrive.engine.base_engine as base_engine
    import metadrive.pull_asset as pull_asset_mod
    import metadrive.scenario.utils as sc_utils

    # 0.4.3: BaseEngine.__init__ calls try_pull_asset(), which calls pull_asset() when the assets
    # folder is missing or its version.txt differs. It is the only caller of pull_asset.
    base_engine.BaseEngine.try_pull_asset = staticmethod(lambda: None)
    base_engine.pull_asset = _no_download
    pull_asset_mod.pull_asset = _no_download

    # metadrive.scenario.utils does `import pickle` and calls pickle.load in read_scenario_data and
    # read_dataset_summary (the only readers ScenarioEnv uses). Give that module a restricted one.
    sc_utils.pickle = types.SimpleNamespace(
        load=restricted_load, dump=pickle.dump, dumps=pickle.dumps, HIGHEST_PROTOCOL=pickle.HIGHEST_PROTOCOL
    )

    import metadrive

    assets = Path(metadrive.__file__).parent / "assets"
    return {"metadrive_assets_present": assets.exists()}


# --------------------------------------------------------------------------------------------
# Data preparation
# --------------------------------------------------------------------------------------------


def is_md_scenario_name(name: str) -> bool:
    """Mirror of ScenarioDescription.is_scenario_file (0.4.3): 'sd_*.pkl' or '<digits>.pkl'."""
    if not name.endswith(".pkl"):
        return False
    stem = name.replace(".pkl", "")
    return stem[:3] == "sd_" or all(c.isdigit() for c in stem)


def split_size(scenario: dict) -> int:
    """Layout-C fix: tracks with state['size'] (T,3) but no length/width/height get those keys.

    Returns the number of tracks changed. Nothing else is modified (``size`` is kept).
    """
    n = 0
    for track in scenario.get("tracks", {}).values():
        st = track.get("state", {})
        if "size" in st and not all(k in st for k in ("length", "width", "height")):
            size = np.asarray(st["size"])
            for i, key in enumerate(("length", "width", "height")):
                st.setdefault(key, size[..., i].copy())
            n += 1
    return n


def discover(data_dir: Path) -> tuple[list[tuple[str, Path]], dict[str, Any]]:
    """Return [(file_name, path)] in dataset order plus a note on how DIR was read."""
    info: dict[str, Any] = {"dir": str(data_dir)}
    summary_path = data_dir / SUMMARY_FILE
    if summary_path.is_file():
        info["layout"] = "scenarionet_dataset"
        try:
            # MetaDrive's own reader (restricted pickle patched in), with its existence checks.
            from metadrive.scenario.utils import read_dataset_summary

            _summary, names, mapping = read_dataset_summary(str(data_dir), check_file_existence=True)
            info["metadrive_read_dataset_summary"] = "ok"
        except Exception as exc:  # recorded, then fall back to our own reading
            info["metadrive_read_dataset_summary"] = f"{type(exc).__name__}: {exc}"
            summary = restricted_load_path(summary_path)
            mp = data_dir / MAPPING_FILE
            mapping = restricted_load_path(mp) if mp.is_file() else {}
            names = list(summary.keys())
            mapping = {k: mapping.get(k, "") for k in names}
        files = [(n, data_dir / mapping.get(n, "") / n) for n in names]
    else:
        info["layout"] = "pkl_folder"
        files = [(p.name, p) for p in sorted(data_dir.glob("*.pkl")) if p.name not in (SUMMARY_FILE, MAPPING_FILE)]
    info["n_files"] = len(files)
    return files, info


def prepare(files: list[tuple[str, Path]], tmp: Path, do_split: bool) -> tuple[list[dict], list[dict]]:
    """Pre-load every file (restricted), optionally split sizes, and lay out a MetaDrive dataset.

    Returns (runnable entries, load failures). Entries keep the original path and the name used
    in the temporary dataset (MetaDrive needs 'sd_*.pkl' names).
    """
    entries, failures = [], []
    used: set[str] = set()
    for name, path in files:
        rec: dict[str, Any] = {"file": str(path)}
        try:
            sc = restricted_load_path(path)
            if not isinstance(sc, dict):
                raise TypeError(f"top level is {type(sc).__name__}, not dict")
        except Exception as exc:
            rec["error"] = f"load: {type(exc).__name__}: {exc}"
            failures.append(rec)
            continue
        md_name = name if is_md_scenario_name(name) else f"sd_{Path(name).stem}.pkl"
        while md_name in used:
            md_name = md_name[:-4] + "_dup.pkl"
        used.add(md_name)
        n_split = split_size(sc) if do_split else 0
        try:
            from metadrive.scenario.scenario_description import ScenarioDescription as SD

            SD.sanity_check(sc)
            rec["md_sanity_check"] = "ok"
        except Exception as exc:  # informative only; ScenarioEnv itself does not call it
            rec["md_sanity_check"] = f"{type(exc).__name__}: {exc}"[:500]
        dst = tmp / md_name
        if n_split:
            with open(dst, "wb") as f:
                pickle.dump(sc, f, protocol=4)
        else:
            os.symlink(os.path.abspath(path), dst)
        rec.update(
            md_name=md_name, split_size_tracks=n_split, T_file=int(sc.get("length", -1)), id_file=str(sc.get("id", ""))
        )
        entries.append(rec)
    summary = {e["md_name"]: {} for e in entries}
    mapping = {e["md_name"]: "" for e in entries}
    with open(tmp / SUMMARY_FILE, "wb") as f:
        pickle.dump(summary, f, protocol=4)
    with open(tmp / MAPPING_FILE, "wb") as f:
        pickle.dump(mapping, f, protocol=4)
    return entries, failures


# --------------------------------------------------------------------------------------------
# Episodes
# --------------------------------------------------------------------------------------------


def make_env(data_directory: str, num_scenarios: int, mode: str):
    from metadrive.envs.scenario_env import ScenarioEnv

    cfg: dict[str, Any] = dict(
        data_directory=data_directory, num_scenarios=num_scenarios, use_render=False, log_level=logging.ERROR
    )
    if mode == "replay":
        from metadrive.policy.replay_policy import ReplayEgoCarPolicy

        cfg["agent_policy"] = ReplayEgoCarPolicy
    return ScenarioEnv(cfg)


def _f(x: Any) -> Any:
    """JSON-friendly scalar."""
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        v = float(x)
        return v if math.isfinite(v) else str(v)
    return x


class WarningCounter(logging.Handler):
    """Counts MetaDrive's log records (e.g. traffic-light warnings) instead of printing them."""

    def __init__(self) -> None:
        super().__init__(level=logging.WARNING)
        self.counts: collections.Counter[str] = collections.Counter()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            msg = record.getMessage()
        except Exception:
            msg = str(record.msg)
        self.counts[f"{record.levelname}: {msg}"[:200]] += 1

    def take(self) -> dict[str, int]:
        out = dict(self.counts)
        self.counts.clear()
        return out


WARNINGS = WarningCounter()


def install_warning_counter(verbose: bool) -> None:
    root = logging.getLogger()
    if not verbose:
        for h in list(root.handlers):
            root.removeHandler(h)
    root.addHandler(WARNINGS)
    logging.lastResort = None  # type: ignore[assignment]


def scenario_content(env: Any, sc: dict) -> dict[str, Any]:
    """What MetaDrive made of the scenario at reset: track types, objects spawned, lanes and lights built."""
    out: dict[str, Any] = {
        "track_types": dict(sorted(collections.Counter(str(t.get("type")) for t in sc["tracks"].values()).items())),
        "n_dynamic_map_states": len(sc.get("dynamic_map_states", {})),
        "map_feature_types": dict(
            sorted(collections.Counter(str(f.get("type")) for f in sc["map_features"].values()).items())
        ),
    }
    tm = env.engine.managers.get("traffic_manager")
    if tm is not None:
        spawned = collections.Counter(type(o).__name__ for o in tm.spawned_objects.values())
        out["spawned_at_reset"] = dict(sorted(spawned.items()))
    lm = env.engine.managers.get("light_manager")
    if lm is not None:
        out["lights_at_reset"] = len(lm.spawned_objects)
    with contextlib.suppress(Exception):
        out["lanes_built"] = len(env.engine.current_map.road_network.graph)
    return out


def run_episode(env, seed: int, mode: str, action: list[float], cap: str | int, rng: np.random.Generator) -> dict:
    WARNINGS.take()
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    reset_s = time.perf_counter() - t0
    dm = env.engine.data_manager
    sc = dm.current_scenario
    T = int(dm.current_scenario_length)
    content = scenario_content(env, sc)
    sdc = sc["metadata"]["sdc_id"]
    st = sc["tracks"][sdc]["state"]
    valid = np.asarray(st["valid"]).astype(bool).reshape(-1)
    pos = np.asarray(st["position"])[..., :2]
    last_xy = pos[np.nonzero(valid)[0][-1]] if valid.any() else pos[-1]
    if cap == "log":
        max_steps = T - 1
    elif cap == "none":
        max_steps = None
    else:
        max_steps = int(cap)

    agg = collections.Counter()
    rew = cost = 0.0
    steps = 0
    step_s = 0.0
    info: dict[str, Any] = {}
    terminated = truncated = False
    while True:
        a = rng.uniform(-1, 1, size=2) if mode == "random" else action
        t1 = time.perf_counter()
        obs, r, terminated, truncated, info = env.step(a)
        step_s += time.perf_counter() - t1
        steps += 1
        rew += float(r)
        cost += float(info.get("cost", 0.0))
        for k in (
            "crash_vehicle",
            "crash_object",
            "crash_human",
            "crash_building",
            "crash_sidewalk",
            "crash",
            "out_of_road",
            "arrive_dest",
        ):
            agg[k] += int(bool(info.get(k, False)))
        if terminated or truncated:
            break
        if max_steps is not None and steps >= max_steps:
            break
        if steps >= 100000:  # safety net when --steps-cap none and done never comes
            break
    if info.get("arrive_dest"):
        end = "arrive"
    elif info.get("out_of_road"):
        end = "out_of_road"
    elif terminated or truncated:
        end = "done_other"
    else:
        end = "max"
    ego_xy = np.asarray(env.agent.position)[:2]
    nav = env.agent.navigation
    return {
        "id": str(dm.current_scenario_id),
        "md_file": str(dm.current_scenario_file_name),
        "T": T,
        "steps": steps,
        "end": end,
        "terminated": bool(terminated),
        "truncated": bool(truncated),
        "route_completion": _f(info.get("route_completion", nav.route_completion)),
        "crash": bool(agg["crash_vehicle"] or agg["crash_object"]),
        "crash_vehicle": bool(agg["crash_vehicle"]),
        "crash_object": bool(agg["crash_object"]),
        "crash_human": bool(agg["crash_human"]),
        "crash_any_info": bool(agg["crash"]),
        "crash_steps": {
            k: int(agg[k]) for k in ("crash_vehicle", "crash_object", "crash_human", "crash_building", "crash_sidewalk")
        },
        "out_of_road": bool(info.get("out_of_road", False)),
        "out_of_road_any": bool(agg["out_of_road"]),
        "arrive_dest": bool(info.get("arrive_dest", False)),
        "d_end": _f(float(np.linalg.norm(ego_xy - last_xy))),
        "reference_length_m": _f(nav.reference_trajectory.length),
        "reward_sum": _f(rew),
        "cost_sum": _f(cost),
        "reset_s": _f(reset_s),
        "step_s": _f(step_s),
        "obs_dim": int(np.asarray(obs).reshape(-1).shape[0]),
        # The ego's engine / brake forces are sampled per episode seed (VehicleParameterSpace.BASE_VEHICLE:
        # max_engine_force in [750, 850], max_brake_force in [80, 180]); they matter when the ego is driven.
        "seed": int(seed),
        "ego_max_engine_force": _f(env.agent.config["max_engine_force"]),
        "ego_max_brake_force": _f(env.agent.config["max_brake_force"]),
        "log_warnings": WARNINGS.take(),
        "content": content,
    }


def isolated_dataset(entry: dict, root: Path) -> str:
    """A one-scenario dataset for --isolate: a link to the prepared file in root's parent (the temp dataset)."""
    d = root / f"iso_{entry['md_name'][:-4]}"
    if not d.exists():
        d.mkdir(parents=True)
        src = root.parent / entry["md_name"]
        os.symlink(os.path.realpath(src), d / entry["md_name"])
        with open(d / SUMMARY_FILE, "wb") as f:
            pickle.dump({entry["md_name"]: {}}, f, protocol=4)
        with open(d / MAPPING_FILE, "wb") as f:
            pickle.dump({entry["md_name"]: ""}, f, protocol=4)
    return str(d)


def run_mode(
    data_dir: str,
    entries: list[dict],
    mode: str,
    action: list[float],
    cap: str | int,
    seed: int,
    repeat: int = 1,
    isolate_root: Path | None = None,
) -> tuple[list[dict], dict]:
    """Run every entry once per repeat. Scenario i is env.reset(seed=i) in one shared env, or, with
    isolate_root, reset(seed=0) in its own one-scenario env (order- and composition-independent)."""
    rng = np.random.default_rng(seed)
    results: list[dict] = []
    env = None
    total_steps, total_step_s, total_reset_s = 0, 0.0, 0.0
    t_env0 = time.perf_counter()
    for rep, (i, e) in ((r, ie) for r in range(repeat) for ie in enumerate(entries)):
        if isolate_root is not None and env is not None:
            env.close()
            env = None
        if env is None:
            if isolate_root is not None:
                env = make_env(isolated_dataset(e, isolate_root), 1, mode)
            else:
                env = make_env(data_dir, len(entries), mode)
        try:
            rec = run_episode(env, 0 if isolate_root is not None else i, mode, action, cap, rng)
            rec["file"] = e["file"]
            rec["repeat"] = rep
            rec["ok"] = True
            total_steps += rec["steps"]
            total_step_s += rec["step_s"]
            total_reset_s += rec["reset_s"]
        except Exception as exc:
            tb = traceback.extract_tb(exc.__traceback__)
            where = [f"{Path(fr.filename).name}:{fr.lineno} {fr.name}" for fr in tb[-4:]]
            rec = {
                "file": e["file"],
                "ok": False,
                "error": f"{type(exc).__name__}: {exc}",
                "where": where,
                "id": e.get("id_file", ""),
                "T": e.get("T_file"),
                "repeat": rep,
                "log_warnings": WARNINGS.take(),
            }
            with contextlib.suppress(Exception):
                env.close()
            env = None  # a failed reset can leave the engine half-built: start a fresh env
        results.append(rec)
    if env is not None:
        env.close()
    agg = {
        "episodes_ok": sum(r["ok"] for r in results),
        "episodes_failed": sum(not r["ok"] for r in results),
        "total_steps": total_steps,
        "total_step_s": total_step_s,
        "total_reset_s": total_reset_s,
        "steps_per_s_env_step": (total_steps / total_step_s) if total_step_s else None,
        "steps_per_s_incl_reset": (total_steps / (total_step_s + total_reset_s)) if total_step_s else None,
        "wall_s_incl_env_create": time.perf_counter() - t_env0,
        "mean_episode_len": (total_steps / max(1, sum(r["ok"] for r in results))),
        "mean_reset_s": (total_reset_s / max(1, sum(r["ok"] for r in results))),
        "repeat": repeat,
    }
    return results, agg


def _crash_label(r: dict) -> str:
    return "veh" if r["crash_vehicle"] else ("obj" if r["crash_object"] else "no")


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("metadrive-simulator", "panda3d", "numpy", "gymnasium", "shapely", "scipy"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "absent"
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--data",
        action="append",
        required=True,
        type=Path,
        help="folder of ScenarioNet *.pkl, or a ScenarioNet dataset (repeatable)",
    )
    ap.add_argument("--out", required=True, type=Path, help="results JSON")
    ap.add_argument(
        "--mode",
        choices=("replay", "const", "random", "both"),
        default="replay",
        help="replay: ReplayEgoCarPolicy; const: constant action; random: uniform actions; both: replay then const",
    )
    ap.add_argument("--const-action", nargs=2, type=float, default=[0.0, 0.5], metavar=("STEER", "THROTTLE"))
    ap.add_argument(
        "--steps-cap",
        default="log",
        help="'log' (default): stop at T-1 steps (last logged frame) if not done; 'none': run until "
        "MetaDrive's done only; or an integer step cap",
    )
    ap.add_argument(
        "--split-size",
        action="store_true",
        help="layout-C fix: add length/width/height from state['size'] (written to a temp copy)",
    )
    ap.add_argument(
        "--repeat",
        type=int,
        default=1,
        help="run the whole list this many times (throughput runs; rows carry 'repeat')",
    )
    ap.add_argument("--seed", type=int, default=0, help="RNG seed for --mode random")
    ap.add_argument(
        "--isolate",
        action="store_true",
        help="run each scenario alone (its own env, num_scenarios=1, seed 0) so results do not depend on the "
        "other files or their order; the default shares one env with seed = index, as the reference note did",
    )
    ap.add_argument("--verbose", action="store_true", help="print MetaDrive's log warnings (default: count them)")
    ap.add_argument("--keep-temp", action="store_true", help="keep the temporary dataset folder")
    args = ap.parse_args(argv)
    cap: str | int = args.steps_cap if args.steps_cap in ("log", "none") else int(args.steps_cap)

    patch_info = patch_metadrive()
    install_warning_counter(args.verbose)
    modes = ["replay", "const"] if args.mode == "both" else [args.mode]
    out: dict[str, Any] = {
        "tool": "benchmarks/metadrive/replay_check.py",
        "argv": sys.argv[1:],
        "versions": versions(),
        "cpu_count": os.cpu_count(),
        "loadavg_start": list(os.getloadavg()),
        "config": {
            "overrides": [
                "data_directory",
                "num_scenarios",
                "use_render=False",
                "log_level=ERROR",
                "agent_policy=ReplayEgoCarPolicy (replay mode only)",
            ],
            "const_action": args.const_action,
            "steps_cap": cap,
            "split_size": args.split_size,
            "repeat": args.repeat,
            "seed": args.seed,
            "isolate": args.isolate,
        },
        **patch_info,
        "datasets": [],
    }
    for data_dir in args.data:
        files, dinfo = discover(data_dir)
        tmp = Path(tempfile.mkdtemp(prefix="md_replay_"))
        try:
            entries, failures = prepare(files, tmp, args.split_size)
            dinfo["load_failures"] = failures
            dinfo["files"] = entries
            dinfo["modes"] = {}
            # A ScenarioNet dataset that MetaDrive's reader accepts, where every file loads and nothing
            # was rewritten, is run in place (so its own summary and mapping are what ScenarioEnv uses);
            # anything else runs from the temporary folder of links / rewritten copies.
            direct = (
                dinfo["layout"] == "scenarionet_dataset"
                and dinfo.get("metadrive_read_dataset_summary") == "ok"
                and not failures
                and not any(e["split_size_tracks"] for e in entries)
                and [e["md_name"] for e in entries] == [n for n, _ in files]
            )
            run_dir = str(data_dir) if direct else str(tmp)
            dinfo["data_directory_used"] = "in place" if direct else "temporary dataset (links / rewritten copies)"
            for mode in modes:
                if not entries:
                    break
                res, agg = run_mode(
                    run_dir,
                    entries,
                    mode,
                    args.const_action,
                    cap,
                    args.seed,
                    args.repeat,
                    isolate_root=(tmp / "isolated") if args.isolate else None,
                )
                dinfo["modes"][mode] = {"episodes": res, "aggregate": agg}
                print(
                    f"[{data_dir.name}] {mode}: {agg['episodes_ok']} ok, {agg['episodes_failed']} failed, "
                    f"{agg['steps_per_s_env_step'] or 0:.1f} steps/s (env.step), "
                    f"{agg['steps_per_s_incl_reset'] or 0:.1f} incl. resets",
                    file=sys.stderr,
                )
                for r in res:
                    if r.get("repeat", 0) > 0:
                        continue
                    if r["ok"]:
                        print(
                            f"  {r['id']:>20} T={r['T']:3d} steps={r['steps']:3d} {r['end']:>11} "
                            f"rc={r['route_completion']:.3f} crash={_crash_label(r)} "
                            f"oor={'yes' if r['out_of_road'] else 'no'} d_end={r['d_end']:.1f}",
                            file=sys.stderr,
                        )
                    else:
                        print(f"  {Path(r['file']).name}: FAILED {r['error']}", file=sys.stderr)
        finally:
            if args.keep_temp:
                dinfo["temp_dataset"] = str(tmp)
            else:
                shutil.rmtree(tmp, ignore_errors=True)
        out["datasets"].append(dinfo)
    out["loadavg_end"] = list(os.getloadavg())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=_f) + "\n")
    n_fail = sum(
        len(d["load_failures"]) + sum(m["aggregate"]["episodes_failed"] for m in d["modes"].values())
        for d in out["datasets"]
    )
    print(f"wrote {args.out} ({n_fail} failures)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
