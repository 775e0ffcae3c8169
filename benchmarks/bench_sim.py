"""Simulator throughput vs MetaDrive ScenarioEnv and highway-env, measured in one run (ratios reported).

Ours, on the real ScenarioNet files (the synthesised set if they are absent), uniform random
actions in [-1, 1]^2, episodes truncated at the end of the log as in the MetaDrive reference runs:
* single env (`AlignADVScenarioEnv`, full 161-d observation): env.step steps/s and resets/s;
* the native vector env (`AlignADVVectorEnv`, one batched simulator) at B = 1 ... 1024 with the full
  observation: scenario-steps/s, plus memory (static bytes per scenario of the pool, bytes per env);
* observation off: the vector env with observation=None and the bare `core.step` (expert/generator path);
* batched resets (`reset_rows` of the vector env).
Peers, run as subprocesses from their own venvs in this same run (never a hard-coded number):
MetaDrive 0.4.3 ScenarioEnv (`benchmarks/metadrive/bench_metadrive.py`, same files) and highway-env
`highway-v0` (`benchmarks/highway/bench_highway.py`). A missing venv is reported as "peer unavailable".
Targets (issue 4): single >= 5x MetaDrive, B=256 >= 100x, observation off >= 1000x, resets >= 100x.
Issue 10 (the raycast vehicle and the contact response): the same single / B = 256 / observation-off figures
with the model before it (`dynamics="kinematic"`, `contact_response=False`) in this same run, and the ratio
raycast / kinematic (target >= 0.8 each).
"""

from __future__ import annotations

import cProfile
import json
import pstats
import subprocess
import time
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.scenario.types import Scenario
from alignadv.settings import REPO_ROOT, get_settings
from alignadv.sim import core
from alignadv.sim.config import SimConfig
from alignadv.sim.envs import AlignADVScenarioEnv, AlignADVVectorEnv

SIZES = (1, 4, 16, 64, 256, 1024)
TARGETS = {"single": 5.0, "vector_256": 100.0, "obs_off": 1000.0, "resets": 100.0}
BEFORE = SimConfig(dynamics="kinematic", contact_response=False)
"""The simulator before issue 10, measured in the same run as the reference for "no regression"."""
KEEP = 0.8
"""Issue 10: the current model keeps >= 80 % of the earlier model's throughput."""
MD_PY = REPO_ROOT / "benchmarks" / ".venv-metadrive" / "bin" / "python"
HW_PY = REPO_ROOT / "benchmarks" / ".venv-highway" / "bin" / "python"


def _scenarios(quick: bool) -> tuple[list[Scenario], str, Path | None]:
    real = get_settings().real_data_dir()
    if real is not None:
        from alignadv.scenario.scenarionet import read_scenarionet_file

        files = sorted(real.rglob("*.pkl"))
        return [read_scenarionet_file(f) for f in files], f"real ScenarioNet files ({len(files)})", real
    from alignadv.sim.env_pool import default_scenarios

    return list(default_scenarios()), "synthesised default set (16)", None


def _actions(rng: np.random.Generator, b: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=(b, 2)).astype(np.float32)


def _single(scenarios: list[Scenario], steps: int, sim_config: SimConfig | None = None) -> dict[str, float]:
    env = AlignADVScenarioEnv(scenarios=scenarios, sim_config=sim_config)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    step_s = reset_s = 0.0
    done_steps = resets = 0
    while done_steps < steps:
        t0 = time.perf_counter()
        env.reset()
        reset_s += time.perf_counter() - t0
        resets += 1
        done = False
        while not done and done_steps < steps:
            a = _actions(rng, 1)[0]
            t1 = time.perf_counter()
            _, _, term, trunc, _ = env.step(a)
            step_s += time.perf_counter() - t1
            done_steps += 1
            done = term or trunc
    return {"steps_per_s": done_steps / step_s, "resets_per_s": resets / reset_s, "episodes": resets}


def _nbytes(obj: Any, seen: set[int] | None = None) -> int:
    """Bytes of every NumPy array reachable through dataclass fields / attributes of `obj`."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return int(obj.nbytes) if obj.base is None or id(obj.base) not in seen else 0
    if is_dataclass(obj) and not isinstance(obj, type):
        return sum(_nbytes(getattr(obj, f.name), seen) for f in fields(obj))
    if hasattr(obj, "__dict__"):
        return sum(_nbytes(v, seen) for v in vars(obj).values())
    return 0


def _vector(
    scenarios: list[Scenario],
    b: int,
    steps: int,
    observation: str | None = "scenarioenv",
    sim_config: SimConfig | None = None,
) -> dict[str, Any]:
    env = AlignADVVectorEnv(b, scenarios=scenarios, observation=observation, sim_config=sim_config)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    acts = [_actions(rng, b) for _ in range(steps)]
    for a in acts[:3]:
        env.step(a)
    t0 = time.perf_counter()
    for a in acts:
        env.step(a)
    dt = time.perf_counter() - t0
    pool = _nbytes(env.pool.batch) + (_nbytes(env.pool.observer) if env.pool.observer is not None else 0)
    per_env = _nbytes(env.state) / b + 4 * env.pool.obs_dim
    return {"B": b, "scenario_steps_per_s": b * steps / dt, "ms_per_step": 1e3 * dt / steps,
            "pool_bytes_per_scenario": pool / len(scenarios), "bytes_per_env": per_env}  # fmt: skip


def _core_only(scenarios: list[Scenario], b: int, steps: int, sim_config: SimConfig | None = None) -> dict[str, Any]:
    """The bare batched step (no gymnasium, no observation): what expert and generator rollouts run.

    Active steps (rows not yet done) are the figure of record; scenario_steps_per_s also counts finished rows."""
    env = AlignADVVectorEnv(1, scenarios=scenarios, observation=None, sim_config=sim_config)
    batch, cfg = env.pool.batch, env.sim_config
    rng = np.random.default_rng(0)
    state = core.reset(batch, cfg, rows=rng.integers(0, batch.size, size=b))
    acts = [_actions(rng, b) for _ in range(steps)]
    t0 = time.perf_counter()
    n = 0
    for a in acts:
        state, _ = core.step(batch, state, a, cfg)
        n += int((~state.done).sum())
        if state.done.all():
            state = core.reset(batch, cfg, rows=state.row)
    dt = time.perf_counter() - t0
    return {"B": b, "scenario_steps_per_s": b * steps / dt, "active_steps_per_s": n / dt}


def _vs_before(scenarios: list[Scenario], quick: bool, repeats: int = 3) -> dict[str, Any]:
    """Throughput kept against the earlier model (BEFORE) on single env, B = 256 and observation off (B = 1024):
    the two models are measured alternately, `repeats` times each, and each keeps its best run, so a burst of
    load on this shared machine cannot fall on one model only."""
    steps, vsteps = (300, 20) if quick else (1000, 60)
    cases = {
        "single": (lambda cfg: _single(scenarios, steps, cfg), "steps_per_s"),
        "vector_256": (
            lambda cfg: _vector(scenarios, 256, 20 if quick else 60, sim_config=cfg),
            "scenario_steps_per_s",
        ),
        "obs_off_core": (lambda cfg: _core_only(scenarios, 1024, vsteps, cfg), "active_steps_per_s"),
    }
    best: dict[str, dict[str, float]] = {"now": {}, "before": {}}
    for _ in range(repeats):
        for name, (measure, key) in cases.items():
            for label, cfg in (("now", SimConfig()), ("before", BEFORE)):
                value = float(measure(cfg)[key])
                best[label][name] = max(best[label].get(name, 0.0), value)
    kept = {k: best["now"][k] / best["before"][k] for k in cases}
    return {
        "before_config": {"dynamics": BEFORE.dynamics, "contact_response": BEFORE.contact_response},
        "best_of": repeats,
        "now": {k: round(v, 1) for k, v in best["now"].items()},
        "before": {k: round(v, 1) for k, v in best["before"].items()},
        "kept": {k: {"ratio": round(v, 3), "target": KEEP, "met": v >= KEEP} for k, v in kept.items()},
    }


def _batched_resets(scenarios: list[Scenario], b: int, repeats: int) -> float:
    env = AlignADVVectorEnv(b, scenarios=scenarios)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(repeats):
        env.reset(options={"reset_mask": np.ones(b, dtype=bool)})
    return b * repeats / (time.perf_counter() - t0)


def _profile(scenarios: list[Scenario], b: int, steps: int) -> list[dict[str, Any]]:
    env = AlignADVVectorEnv(b, scenarios=scenarios)
    rng = np.random.default_rng(1)
    env.reset(seed=1)
    acts = [_actions(rng, b) for _ in range(steps)]
    prof = cProfile.Profile()
    prof.enable()
    for a in acts:
        env.step(a)
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    total = sum(v[2] for v in stats.values())
    rows = sorted(stats.items(), key=lambda kv: -kv[1][2])[:10]
    return [{"function": f"{Path(k[0]).name}:{k[2]}", "tottime_share": round(v[2] / total, 3)} for k, v in rows]


def _split(scenarios: list[Scenario], b: int, repeats: int) -> dict[str, float]:
    """Where a vector-env step goes at batch size b: ms in core.step vs in the observation."""
    env = AlignADVVectorEnv(b, scenarios=scenarios)
    rng = np.random.default_rng(2)
    env.reset(seed=2)
    for _ in range(10):
        env.step(_actions(rng, b))
    state, batch, cfg, observer = env.state, env.pool.batch, env.sim_config, env.pool.observer
    assert state is not None and observer is not None
    act = _actions(rng, b)
    t0 = time.perf_counter()
    for _ in range(repeats):
        core.step(batch, state, act, cfg)
    t1 = time.perf_counter()
    for _ in range(repeats):
        observer(batch, state)
    t2 = time.perf_counter()
    return {"B": b, "core_step_ms": 1e3 * (t1 - t0) / repeats, "observation_ms": 1e3 * (t2 - t1) / repeats}


def _peer(cmd: list[str], python: Path, setup: str, timeout: int) -> dict[str, Any]:
    if not python.exists():
        return {"unavailable": f"venv missing ({python}); run bash {setup}"}
    try:
        proc = subprocess.run([str(python), *cmd], capture_output=True, text=True, timeout=timeout, cwd=REPO_ROOT)
    except subprocess.TimeoutExpired:
        return {"unavailable": f"timed out after {timeout} s"}
    if proc.returncode != 0:
        tail = proc.stderr.strip().splitlines()[-1:] if proc.stderr.strip() else []
        return {"unavailable": f"exit code {proc.returncode}: {' '.join(tail)}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _ratios(ours: dict[str, Any], md: dict[str, Any]) -> dict[str, Any]:
    if "steps_per_s" not in md:
        return {"unavailable": md.get("unavailable", "MetaDrive figures missing")}
    v256 = next((v for v in ours["vector"] if v["B"] == 256), ours["vector"][-1])
    got = {
        "single": ours["single"]["steps_per_s"] / md["steps_per_s"],
        "vector_256": v256["scenario_steps_per_s"] / md["steps_per_s"],
        "obs_off": ours["obs_off_core"]["scenario_steps_per_s"] / md["steps_per_s"],
        "resets": ours["single"]["resets_per_s"] / md["resets_per_s"],
        "resets_batched": ours["resets_batched_per_s"] / md["resets_per_s"],
    }
    return {k: {"ratio": round(v, 1), "target": TARGETS.get(k), "met": v >= TARGETS[k] if k in TARGETS else None}
            for k, v in got.items()}  # fmt: skip


def run(quick: bool = False) -> dict[str, Any]:
    scenarios, label, real = _scenarios(quick)
    steps = 300 if quick else 2000
    sizes = SIZES[:5] if quick else SIZES
    ours: dict[str, Any] = {"single": _single(scenarios, steps)}
    ours["vector"] = [_vector(scenarios, b, max(20, min(200, 20000 // b)) if not quick else 20) for b in sizes]
    ours["obs_off_vector"] = _vector(scenarios, 256, 20 if quick else 100, observation=None)
    ours["obs_off_core"] = _core_only(scenarios, 1024, 20 if quick else 100)
    ours["resets_batched_per_s"] = _batched_resets(scenarios, 256, 3 if quick else 10)
    ours["profile_B256"] = _profile(scenarios, 256, 10 if quick else 30)
    ours["time_split"] = [_split(scenarios, b, 20 if quick else 100) for b in (1, 256)]
    data_args = [
        a for d in sorted(p for p in (real.iterdir() if real else []) if p.is_dir()) for a in ("--data", str(d))
    ]
    md_cmd = ["benchmarks/metadrive/bench_metadrive.py", *data_args, "--split-size", "--steps", str(steps)]
    md = _peer(md_cmd, MD_PY, "benchmarks/metadrive/setup.sh", 1800) if real else {"unavailable": "real data absent"}
    hw = _peer(
        ["benchmarks/highway/bench_highway.py", "--steps", str(steps // 2)], HW_PY, "benchmarks/highway/setup.sh", 900
    )
    ours["vs_before"] = _vs_before(scenarios, quick)
    ratios = _ratios(ours, md)
    v256 = next((v for v in ours["vector"] if v["B"] == 256), ours["vector"][-1])
    head = f"single {ours['single']['steps_per_s']:.0f}/s, B=256 {v256['scenario_steps_per_s']:.0f}/s"
    if "unavailable" not in ratios:
        head += " | x MetaDrive: " + ", ".join(f"{k} {v['ratio']}x" for k, v in ratios.items())
    head += " | kept vs kinematic: " + ", ".join(f"{k} {v['ratio']:.0%}" for k, v in ours["vs_before"]["kept"].items())
    hw_ratio = ours["single"]["steps_per_s"] / hw["steps_per_s"] if "steps_per_s" in hw else None
    return {"data": label, "ours": ours, "metadrive": md, "highway_env": hw, "ratios_vs_metadrive": ratios,
            "highway_ratio_single": hw_ratio, "headline": head}  # fmt: skip
