"""Quick throughput of the simulator core (observation off): `core.step` per-step wall times.

    .venv/bin/python -m benchmarks.sim.step_speed

Real rows: the 17 ScenarioNet files tiled to B; synthetic rows: `synthesize(32, seed=2)` tiled.
Random actions (steering ±0.1, throttle 0–0.6), finished environments autoreset with `reset_rows`
as the vector env does. Reports the 25th percentile and the median of 150 per-step times: the
machine is shared, the 25th percentile is the less disturbed figure. The benchmark of record is
`make bench` (benchmarks/); this is the core engineer's quick check.
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from alignadv.scenario.scenarionet import read_scenarionet_file
from alignadv.scenario.synth.generate import synthesize
from alignadv.settings import get_settings
from alignadv.sim.batch import RowCache, ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import reset, reset_rows, step


def measure(pool: list, batch_size: int, cfg: SimConfig, cache: RowCache) -> tuple[float, float, float]:
    """(p25 env-steps/s, median env-steps/s, batch bytes per row)."""
    b = ScenarioBatch.from_scenarios([pool[i % len(pool)] for i in range(batch_size)], cache=cache, include_lanes=False)
    rng = np.random.default_rng(0)
    state, times = reset(b, cfg), []
    for _ in range(150):
        action = np.stack([rng.uniform(-0.1, 0.1, batch_size), rng.uniform(0.0, 0.6, batch_size)], 1).astype(np.float32)
        t0 = time.perf_counter()
        state, _ = step(b, state, action, cfg)
        if state.done.any():
            state = reset_rows(b, state, state.done, None, cfg)
        times.append(time.perf_counter() - t0)
    q25, q50 = np.percentile(times, [25, 50])
    return batch_size / q25, batch_size / q50, b.nbytes / batch_size


def main() -> None:
    data = get_settings().real_data_dir()
    pools = {"synth": synthesize(32, seed=2)}
    if data is not None:
        pools["real"] = [read_scenarionet_file(p) for p in sorted(Path(data).rglob("*.pkl"))]
    cache = RowCache()
    print("load average", [round(x, 2) for x in os.getloadavg()])
    for name, pool in pools.items():
        for ttc in (False, True):
            cfg = dataclasses.replace(SimConfig(), compute_ttc=ttc)
            for batch_size in (1, 32, 256, 1024):
                p25, med, per_row = measure(pool, batch_size, cfg, cache)
                print(
                    f"{name:5s} ttc={ttc!s:5s} B={batch_size:5d} {p25:9.0f} env-steps/s (p25) {med:9.0f} (median) "
                    f"{per_row / 1e6:.2f} MB/row",
                    flush=True,
                )
    print("load average", [round(x, 2) for x in os.getloadavg()])


if __name__ == "__main__":
    main()
