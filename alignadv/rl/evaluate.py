"""Evaluate a deterministic driving policy on every scenario of a split (the paper's test protocol).

All M scenarios are played at once, one episode each, as M rows of ONE batched simulator
(`ScenarioPool` + `core.reset/step`, the same observation and `SimConfig` as training), with the
policy's deterministic action μ(s) (no exploration noise). Per scenario: `episode_metrics`
(crash, out_of_road, success, route_completion = the clipped RC the paper reports, reward, cost,
length, min_ttc). Summary: crash rate, mean RC, mean reward, mean cost, success rate, out-of-road
rate. Optionally the first `gif` episodes are drawn as GIFs (`alignadv.sim.render_rollout`) from the
recorded traces (no second simulation). Needs no Ray: a `PolicyBundle` (or any
`obs [B, D] -> action [B, 2]` function) is enough.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.rl.bundle import PolicyBundle
from alignadv.scenario.types import Scenario
from alignadv.sim import core
from alignadv.sim.config import SimConfig
from alignadv.sim.env_pool import ScenarioPool, resolve_observation
from alignadv.sim.metrics import episode_metrics

ActionFn = Callable[[NDArray[np.float32]], NDArray[np.float32]]
"""obs float32[B, D] -> action float32[B, 2] in env units ([steering, throttle_brake] in [-1, 1])."""
SUMMARY_KEYS = {
    "crash_rate": "crash",
    "rc": "route_completion",
    "reward": "reward",
    "cost": "cost",
    "success_rate": "success",
    "out_of_road_rate": "out_of_road",
    "length": "length",
}
"""Summary name -> per-episode metric averaged over the scenarios."""


@dataclass
class EvalReport:
    """Summary means over the M scenarios + one row per scenario (`EpisodeMetrics.records` with ids)."""

    summary: dict[str, float]
    rows: list[dict[str, Any]]
    gifs: list[str] = field(default_factory=list)
    seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {"summary": self.summary, "rows": self.rows, "gifs": self.gifs, "seconds": self.seconds}


def bundle_policy(bundle: PolicyBundle) -> ActionFn:
    """The bundle's deterministic actor as an env-unit action function."""
    return lambda obs: bundle.to_env_units(bundle.act(obs))


def evaluate_policy(
    policy: ActionFn | PolicyBundle,
    scenarios: Sequence[Scenario],
    *,
    observation: str = "cat",
    sim_config: SimConfig | None = None,
    gif: int = 0,
    gif_dir: str | Path | None = None,
    gif_view: str = "follow",
    gif_size_m: float = 80.0,
    name: str = "policy",
) -> EvalReport:
    """One deterministic episode per scenario; summary + rows (+ `gif` GIFs under `gif_dir`, drawn with
    `gif_view` / `gif_size_m` and captioned with the policy's `name` and each episode's outcome).

    A bundle whose observation size differs from the preset's is refused (PolicyBundleError, one line)."""
    started = time.perf_counter()
    crashes: list[list[tuple[int, int]]] = [[] for _ in scenarios]
    note = (lambda info, state, pool: _note_crashes(crashes, info, state, pool)) if gif > 0 else None
    state, pool = _drive(policy, scenarios, observation, sim_config, record_trace=gif > 0, on_step=note)
    rows = episode_metrics(state).records(pool.ids)
    summary = {name: float(np.mean([r[key] for r in rows])) for name, key in SUMMARY_KEYS.items()}
    summary["num_scenarios"] = float(len(rows))
    gifs = _write_gifs(state, pool, crashes, rows, gif, gif_dir, (gif_view, gif_size_m, name)) if gif > 0 else []
    return EvalReport(summary, rows, gifs, time.perf_counter() - started)


def rollout_traces(
    policy: ActionFn | PolicyBundle, scenarios: Sequence[Scenario], *, observation: str = "cat",
    sim_config: SimConfig | None = None,
) -> list[NDArray[np.float32]]:  # fmt: skip
    """The ego's (x m, y m, heading rad) at every log frame of one deterministic episode per scenario
    (float32[T, 3], NaN where not simulated), e.g. a policy's own trajectory as the generator's ego prior."""
    state, pool = _drive(policy, scenarios, observation, sim_config, record_trace=True)
    assert state.trace is not None
    return [state.trace[i, : s.num_frames].copy() for i, s in enumerate(pool.scenarios)]


@dataclass(frozen=True, eq=False)
class StateRecord:
    """One deterministic episode's decision states: obs float32[T, D] (what the policy saw at each of its T
    steps), ttc float32[T] s (the time-to-collision right after that step's action; inf: none) and the
    episode's metrics (`metrics.episode_metrics` as plain values)."""

    scenario_id: str
    obs: NDArray[np.float32]
    ttc: NDArray[np.float32]
    metrics: dict[str, Any]


def rollout_states(
    policy: ActionFn | PolicyBundle, scenarios: Sequence[Scenario], *, observation: str = "cat",
    sim_config: SimConfig | None = None,
) -> list[StateRecord]:  # fmt: skip
    """The states a policy meets, one deterministic episode per scenario (the predictor's state data set D_state
    and its rollout contexts)."""
    obs_log: list[NDArray[np.float32]] = []
    active_log: list[NDArray[np.bool_]] = []
    ttc_log: list[NDArray[np.float32]] = []

    def note(info: Any, state: Any, pool: ScenarioPool) -> None:
        active_log.append(np.array(info.active))
        ttc_log.append(np.array(info.ttc, np.float32))

    state, pool = _drive(policy, scenarios, observation, sim_config, record_trace=False, on_step=note,
                         on_obs=lambda obs: obs_log.append(np.array(obs, np.float32)))  # fmt: skip
    obs, active, ttc = np.stack(obs_log, 1), np.stack(active_log, 1), np.stack(ttc_log, 1)  # [B, steps, ...]
    rows = episode_metrics(state).records(pool.ids)
    return [StateRecord(sid, obs[i, active[i]], ttc[i, active[i]], rows[i]) for i, sid in enumerate(pool.ids)]


def _drive(
    policy: ActionFn | PolicyBundle, scenarios: Sequence[Scenario], observation: str, sim_config: SimConfig | None,
    *, record_trace: bool, on_step: Callable[[Any, Any, ScenarioPool], None] | None = None,
    on_obs: Callable[[NDArray[np.float32]], None] | None = None,
) -> tuple[Any, ScenarioPool]:  # fmt: skip
    """One deterministic episode per scenario, all rows stepped together to the end: (final state, pool).
    `on_obs(obs)` sees every observation before the policy acts on it, `on_step(info, state, pool)` runs after
    every step. A bundle whose observation size differs from the preset's is refused (PolicyBundleError)."""
    act = bundle_policy(policy) if isinstance(policy, PolicyBundle) else policy
    cfg = sim_config or SimConfig()
    pool = ScenarioPool(scenarios, cfg, resolve_observation(observation))
    if pool.observer is None:
        raise ValueError("a rollout needs an observation preset")
    if isinstance(policy, PolicyBundle):
        policy.check_obs_dim(pool.obs_dim, f"the observation preset {observation!r}")
    state = core.reset(pool.batch, cfg, rows=np.arange(len(pool.ids), dtype=np.int32), record_trace=record_trace)
    while not state.done.all():
        obs = pool.observer(pool.batch, state)
        if on_obs is not None:
            on_obs(obs)
        action = np.asarray(act(obs), np.float32).reshape(len(pool.ids), 2)
        state, info = core.step(pool.batch, state, action, cfg)
        if on_step is not None:
            on_step(info, state, pool)
    return state, pool


def _note_crashes(crashes: list[list[tuple[int, int]]], info: Any, state: Any, pool: ScenarioPool) -> None:
    """Append (frame, agent index in the scenario or -1) for every row that crashed this step."""
    for i in np.flatnonzero(info.crash):
        slot = int(info.collided_agent[i])
        agent = int(pool.batch.agent_index[i, slot]) if slot >= 0 else -1
        crashes[i].append((int(state.t[i]), agent))


def _write_gifs(
    state: Any,
    pool: ScenarioPool,
    crashes: list[list[tuple[int, int]]],
    rows: list[dict[str, Any]],
    n: int,
    gif_dir: str | Path | None,
    how: tuple[str, float, str],
) -> list[str]:
    from alignadv.scenario.folders import inside
    from alignadv.sim.render_rollout import Rollout, render_rollout_gif

    if gif_dir is None:
        raise ValueError("gif > 0 needs gif_dir")
    assert state.trace is not None
    view, size_m, name = how
    out = []
    for i, s in enumerate(pool.scenarios[:n]):
        trace = state.trace[i, : s.num_frames].copy()
        simulated = np.flatnonzero(np.all(np.isfinite(trace), axis=1))
        row = rows[i]
        outcome = "crash" if row["crash"] else ("success" if row["success"] else "no crash")
        caption = f"{name} (deterministic) · {outcome} · RC {row['route_completion']:.2f} · reward {row['reward']:.1f}"
        r = Rollout(s, trace, tuple(crashes[i]), int(simulated[0]), int(simulated[-1]), caption=caption)
        path = render_rollout_gif(r, inside(Path(gif_dir), f"{s.id}.gif"), view=view, size_m=size_m)
        out.append(str(path))
    return out
