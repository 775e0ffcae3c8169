"""Procedural synthesis throughput: scenarios/s for the default 480-scenario set, with its peers.

Measured in one run on the same machine: (1) the default path of `alignadv data synth` (batched
simulation, 2 worker processes) for n scenarios, wall time and scenarios/s; (2) the same batched
path in one process; (3) the single-scenario path (`batch_size=1`: one simulation per scenario, the
obvious implementation) in one process on the first `peer_n` scenarios, checked to give bit-identical
scenarios. The headline ratio batched / single compares (2) with (3) on equal footing (one
process each). Nothing is asserted about time: this machine is shared and noisy.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from alignadv.scenario.synth.config import SynthConfig
from alignadv.scenario.synth.generate import family_schedule, iter_synthesize, synthesize_indices
from alignadv.scenario.types import scenario_arrays_equal


def _timed(run_it: Callable[[], list[Any]]) -> tuple[list[Any], float, float]:
    """(rows, wall seconds, CPU seconds of this process) of one synthesis run."""
    cpu, wall = time.process_time(), time.perf_counter()
    rows = run_it()
    return rows, time.perf_counter() - wall, time.process_time() - cpu


def run(quick: bool = False) -> dict[str, Any]:
    n, peer_n = (64, 32) if quick else (480, 96)
    workers = min(2, os.cpu_count() or 1)
    cfg = SynthConfig(n=n)
    default, wall_default, _ = _timed(lambda: list(iter_synthesize(cfg, workers)))
    batched, wall_batched, cpu_batched = _timed(lambda: list(iter_synthesize(cfg, 1)))
    # the peer: the same first peer_n scenarios (same families), one simulation per scenario
    tasks = list(enumerate(family_schedule(n, dict(cfg.family_weights), cfg.seed)))[:peer_n]
    single, wall_single, cpu_single = _timed(lambda: synthesize_indices(tasks, replace(cfg, batch_size=1)))
    # equal scenarios on every path: batching and processes change speed, never data
    same = all(
        scenario_arrays_equal(a.scenario, b.scenario) == [] and scenario_arrays_equal(a.scenario, c.scenario) == []
        for a, b, c in zip(default[:peer_n], batched[:peer_n], single, strict=True)
    )
    rate_default, rate_batched, rate_single = n / wall_default, n / wall_batched, peer_n / wall_single
    attempts = sum(int(r.scenario.metadata["attempt"]) for r in default)
    return {
        "scenarios": n,
        "workers": workers,
        "default_wall_s": round(wall_default, 2),
        "default_scenarios_per_s": round(rate_default, 2),
        "batched_one_process_wall_s": round(wall_batched, 2),
        "batched_one_process_scenarios_per_s": round(rate_batched, 2),
        "batched_cpu_ms_per_scenario": round(1000 * cpu_batched / n, 1),
        "peer_single_scenario_path_n": peer_n,
        "peer_single_scenario_path_scenarios_per_s": round(rate_single, 2),
        "peer_single_cpu_ms_per_scenario": round(1000 * cpu_single / peer_n, 1),
        "batched_vs_single_ratio": round(rate_batched / rate_single, 2),
        "identical_scenarios_on_all_paths": same,
        "redrawn_scenarios": attempts,
        "cpu_count": os.cpu_count(),
        "headline": (
            f"{n} scenarios in {wall_default:.1f} s ({rate_default:.1f}/s, {workers} workers); one process: "
            f"batched {rate_batched:.1f}/s vs one-at-a-time {rate_single:.1f}/s ({rate_batched / rate_single:.2f}x)"
        ),
    }
