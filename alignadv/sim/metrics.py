"""Per-episode metrics: ONE definition used by training, evaluation and the expert.

`episode_metrics(state)` reads the accumulators of a `SimState` (normally after the episode has
ended) and returns an `EpisodeMetrics` of [B] arrays: crash (any of vehicle / human / object, as
ScenarioEnv's `crash`), out_of_road, success, route_completion (the clipped η_rc value at the last
step, the paper's I_rc), route_completion_raw (ScenarioEnv's `route_completion` at the last
step), min_ttc (s, inf when nothing came within the TTC horizon), reward and cost (episode sums),
length (steps). Each metric is a small named function in `METRICS` (waymax style), so a new one
is one more entry. `to_verdicts` turns metrics into the expert's `Verdict`s (I_col, I_rc,
I_solvable with threshold η_rc). This module never steps the simulator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import Verdict
from alignadv.sim.state import SimState

METRICS: dict[str, Callable[[SimState], NDArray[Any]]] = {
    "crash": lambda s: s.crash,
    "crash_vehicle": lambda s: s.crash_vehicle,
    "crash_human": lambda s: s.crash_human,
    "crash_object": lambda s: s.crash_object,
    "out_of_road": lambda s: s.out_of_road,
    "success": lambda s: s.success,
    "route_completion": lambda s: s.rc,
    "route_completion_raw": lambda s: s.rc_raw,
    "min_ttc": lambda s: s.min_ttc,
    "reward": lambda s: s.reward_sum,
    "cost": lambda s: s.cost_sum,
    "length": lambda s: s.steps,
    "on_line_steps": lambda s: s.on_line_steps,
}
"""name -> function(SimState) -> [B] array."""


@dataclass(frozen=True, eq=False)
class EpisodeMetrics:
    """[B] arrays, one per METRICS entry (see the module docstring for units)."""

    crash: NDArray[np.bool_]
    crash_vehicle: NDArray[np.bool_]
    crash_human: NDArray[np.bool_]
    crash_object: NDArray[np.bool_]
    out_of_road: NDArray[np.bool_]
    success: NDArray[np.bool_]
    route_completion: NDArray[np.float32]
    route_completion_raw: NDArray[np.float32]
    min_ttc: NDArray[np.float32]
    reward: NDArray[np.float32]
    cost: NDArray[np.float32]
    length: NDArray[np.int32]
    on_line_steps: NDArray[np.int32]

    def records(self, ids: tuple[str, ...] | None = None) -> list[dict[str, Any]]:
        """One plain dict per environment (JSON-ready; inf stays float('inf'))."""
        out = []
        for i in range(len(self.crash)):
            rec: dict[str, Any] = {} if ids is None else {"id": ids[i]}
            rec.update({f.name: getattr(self, f.name)[i].item() for f in fields(self)})
            out.append(rec)
        return out

    def mean(self) -> dict[str, float]:
        """Batch means (rates for flags); min_ttc is averaged over finite values only (NaN if none)."""
        out = {}
        for f in fields(self):
            v = np.asarray(getattr(self, f.name), dtype=np.float64)
            if f.name == "min_ttc":
                finite = v[np.isfinite(v)]
                out[f.name] = float(finite.mean()) if len(finite) else float("nan")
            else:
                out[f.name] = float(v.mean()) if len(v) else float("nan")
        return out


def episode_metrics(state: SimState) -> EpisodeMetrics:
    """The episode metrics of every environment in `state` (module docstring)."""
    return EpisodeMetrics(**{name: np.array(fn(state)) for name, fn in METRICS.items()})


def to_verdicts(metrics: EpisodeMetrics, eta_rc: float = 0.85) -> list[Verdict]:
    """Expert verdicts: collision = crash, solvable = not crash and route_completion >= eta_rc (paper Table 2: 0.85)."""
    return [
        Verdict(
            collision=bool(metrics.crash[i]),
            route_completion=float(metrics.route_completion[i]),
            min_ttc=float(metrics.min_ttc[i]),
            solvable=bool(not metrics.crash[i] and metrics.route_completion[i] >= eta_rc),
        )
        for i in range(len(metrics.crash))
    ]
