"""gymnasium environments over the batched simulator: `AlignADVScenarioEnv` and `AlignADVVectorEnv`.

Both play MetaDrive-ScenarioEnv-compatible episodes (`core.reset` / `core.step`: reward, cost and
termination as ScenarioEnv; episodes truncated at the end of the log) with the MetaDrive
observation (`observation.Observer`, preset "scenarioenv" by default, or "cat", a config, or None
for no observation). `AlignADVVectorEnv` is a native `gymnasium.vector.VectorEnv`: B
sub-environments on ONE batched simulator (one `ScenarioBatch` over the scenario pool, one
`SimState` of B rows), never B processes. Autoreset is gymnasium 1.x's NEXT_STEP by default (the
step after an episode ends resets that sub-environment and returns its first observation with
reward 0); SAME_STEP (reset at once, terminal observation in `info["final_obs"]`) and DISABLED
(`reset(options={"reset_mask": ...})`) are available via `autoreset_mode`, stated in `metadata`.

Which scenarios an environment plays: `scenarios=` (a list), `dataset_dir=` (a dataset folder, or
a folder of ScenarioNet pickles, imported once into a cache, `env_pool.dataset_folder`) with
`split=` ("train" / "test" / None for all), or nothing (the default synthesised set). Which one a
sub-environment resets into is the `ScenarioSampler`'s choice (`sampler=`: "uniform" by default,
"fixed" cycles in order; `set_sampler` swaps it at run time) or the reset option `scenario_id`,
the same name in both envs: `reset(options={"scenario_id": "abc"})` (vector env: one id for every
sub-environment being reset, or a list with one id each). The vector env also takes `reset_mask`
(bool[B], DISABLED autoreset). Any other option key is an error.
Every step's info carries `reward_terms` (dict of the named reward components), `cost` and the
step flags; when an episode ends, `episode_metrics` (`metrics.episode_metrics`: crash, out_of_road,
success, route_completion, min_ttc, reward, cost, length, ...). Vector infos are arrays with
gymnasium's `_key` masks. Misuse is refused with errors that say what was expected
(`env_checks.py`): actions of the wrong shape, type or non-finite, unknown reset options, a
`reset_mask` that is not B booleans, and stepping an episode that has ended (`EpisodeEndedError`;
the single env always, the vector env in DISABLED mode, where the caller must reset finished
sub-environments; NEXT_STEP and SAME_STEP reset them as described above). This module is the
gymnasium adapter; the simulator never imports it.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from alignadv.scenario.types import Scenario
from alignadv.sim import core
from alignadv.sim.config import SimConfig
from alignadv.sim.env_checks import (
    EpisodeEndedError,
    check_actions,
    check_ids,
    check_mask,
    check_options,
    check_scenario_id,
)
from alignadv.sim.env_pool import ScenarioPool, resolve_observation, resolve_scenarios
from alignadv.sim.metrics import episode_metrics
from alignadv.sim.observation.config import ObservationConfig
from alignadv.sim.sampler import EpisodeRecord, FixedSampler, ScenarioSampler, make_sampler
from alignadv.sim.state import SimState, StepInfo

ENV_ID = "AlignADV-Scenario-v0"
RESET_OPTIONS = ("scenario_id",)
"""Reset options of the single env; the vector env adds "reset_mask"."""
RECENT_EPISODES = 100
"""Finished episodes the vector env keeps for `episode_stats` (training progress)."""
Obs = NDArray[np.float32]
Info = dict[str, Any]
_STEP_FLAGS = (
    "crash",
    "crash_vehicle",
    "crash_human",
    "crash_object",
    "out_of_road",
    "out_of_road_lateral",
    "success",
    "on_white_line",
    "on_yellow_line",
    "rc",
    "rc_raw",
    "lateral",
    "ttc",
)


def _spaces(dim: int) -> tuple[gym.spaces.Box, gym.spaces.Box]:
    obs = gym.spaces.Box(0.0, 1.0, shape=(dim,), dtype=np.float32)
    act = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    return obs, act


class _PoolEnvMixin:
    """Shared construction: scenario pool, sampler, spaces."""

    pool: ScenarioPool
    _sampler: ScenarioSampler

    def _setup(self, scenarios: Sequence[Scenario] | None, dataset_dir: str | Path | None, split: str | None,
               sampler: ScenarioSampler | str | None, observation: ObservationConfig | str | None,
               sim_config: SimConfig | None) -> None:  # fmt: skip
        self.sim_config = sim_config or SimConfig()
        self.pool = ScenarioPool(resolve_scenarios(scenarios, dataset_dir, split), self.sim_config,
                                 resolve_observation(observation))  # fmt: skip
        self._sampler = make_sampler(sampler)
        self._sampler.bind(self.pool.ids)

    @property
    def sampler(self) -> ScenarioSampler:
        return self._sampler

    def set_sampler(self, sampler: ScenarioSampler | str) -> None:
        """Replace the scenario sampler (used from the next reset on)."""
        new = make_sampler(sampler)
        new.bind(self.pool.ids)
        self._sampler = new

    @property
    def scenario_ids(self) -> tuple[str, ...]:
        """Ids of the scenarios this environment can play."""
        return self.pool.ids

    def _observe(self, state: SimState) -> NDArray[np.float32]:
        if self.pool.observer is None:
            return np.zeros((state.batch_size, 0), dtype=np.float32)
        return self.pool.observer(self.pool.batch, state)


class AlignADVScenarioEnv(_PoolEnvMixin, gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """One MetaDrive-ScenarioEnv-like episode at a time (`gymnasium.make("AlignADV-Scenario-v0")`)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}  # noqa: RUF012 (gymnasium's API)

    def __init__(
        self,
        scenarios: Sequence[Scenario] | None = None,
        dataset_dir: str | Path | None = None,
        split: str | None = None,
        sampler: ScenarioSampler | str | None = None,
        observation: ObservationConfig | str | None = "scenarioenv",
        sim_config: SimConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        self._setup(scenarios, dataset_dir, split, sampler, observation, sim_config)
        self.observation_space, self.action_space = _spaces(self.pool.obs_dim)
        self.render_mode = render_mode
        self._state: SimState | None = None
        self._ended: str | None = None  # how the current episode ended, once it has

    @property
    def state(self) -> SimState | None:
        """The simulator state of the current episode (one row)."""
        return self._state

    def reset(self, *, seed: int | None = None, options: Info | None = None) -> tuple[Obs, Info]:
        """Start an episode; `options={"scenario_id": id}` picks its scenario (else the sampler does)."""
        super().reset(seed=seed)
        opts = check_options(options, RESET_OPTIONS)
        if seed is not None and isinstance(self._sampler, FixedSampler):
            self._sampler.restart()
        if opts.get("scenario_id") is not None:
            sid = check_scenario_id(opts["scenario_id"], self.pool.row_index)
        else:
            sid = self._sampler.sample(1, self.np_random)[0]
        self._state = core.reset(self.pool.batch, self.sim_config, rows=self.pool.row_of([sid]),
                                 record_trace=self.render_mode is not None)  # fmt: skip
        self._ended = None
        return self._observe(self._state)[0], {"scenario_id": sid, "t": int(self._state.t[0])}

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """One 0.1 s step under `action` float32[2] = [steering, throttle_brake] in [-1, 1]."""
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._ended is not None:
            raise EpisodeEndedError(f"the episode has ended ({self._ended}); call reset() before step()")
        act = check_actions(action, (2,)).reshape(1, 2)
        self._state, info = core.step(self.pool.batch, self._state, act, self.sim_config)
        row = info.row(0)
        out = {k: row[k] for k in _STEP_FLAGS}
        sid = self.pool.ids[int(self._state.row[0])]
        out.update(reward_terms=row["reward_terms"], cost=row["cost"], scenario_id=sid, t=int(self._state.t[0]))
        terminated, truncated = bool(info.terminated[0]), bool(info.truncated[0])
        if terminated or truncated:
            out["episode_metrics"] = episode_metrics(self._state).records()[0]
            self._ended = "terminated" if terminated else "truncated"
        return self._observe(self._state)[0], float(info.reward[0]), terminated, truncated, out

    def render(self) -> NDArray[np.uint8] | None:  # type: ignore[override]
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        from alignadv.sim.render_rollout import render_state_frame

        return render_state_frame(self.pool.scenarios[int(self._state.row[0])], self._state)


class AlignADVVectorEnv(_PoolEnvMixin, VectorEnv[NDArray[np.float32], NDArray[np.float32], NDArray[Any]]):
    """B sub-environments on one batched simulator (`make_vec(..., vectorization_mode="vector_entry_point")`)."""

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's API)
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": 10,
    }

    def __init__(
        self,
        num_envs: int = 1,
        scenarios: Sequence[Scenario] | None = None,
        dataset_dir: str | Path | None = None,
        split: str | None = None,
        sampler: ScenarioSampler | str | None = None,
        observation: ObservationConfig | str | None = "scenarioenv",
        sim_config: SimConfig | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
    ) -> None:
        if num_envs < 1:
            raise gym.error.Error(f"num_envs must be >= 1, got {num_envs}")
        self._setup(scenarios, dataset_dir, split, sampler, observation, sim_config)
        self.num_envs = num_envs
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space, self.single_action_space = _spaces(self.pool.obs_dim)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        self._state: SimState | None = None
        self._recent: deque[tuple[bool, float]] = deque(maxlen=RECENT_EPISODES)
        self._autoreset = np.zeros(num_envs, dtype=bool)
        self._ended = np.zeros(num_envs, dtype=bool)  # DISABLED mode: ended and not yet reset
        self._playing = np.array([""] * num_envs, dtype=object)  # scenario or variant id per sub-environment
        self._rollouts: list[dict[str, list[Any]]] = [{} for _ in range(num_envs)]

    @property
    def state(self) -> SimState | None:
        """The simulator state of all B sub-environments."""
        return self._state

    def episode_stats(self) -> dict[str, float]:
        """Crash rate and mean RC of the last `RECENT_EPISODES` finished episodes ({} before the first)."""
        if not self._recent:
            return {}
        crash, rc = np.array(self._recent, dtype=np.float64).T
        return {"episodes": float(len(crash)), "crash_rate": float(crash.mean()), "rc": float(rc.mean())}

    def _draw(self, env_index: NDArray[np.int64], ids: Any) -> NDArray[np.int32]:
        """Rows for the resetting sub-environments `env_index`: the reset option's ids, else the sampler's.

        An id the sampler hands out for an adversarial variant (`ScenarioSampler.variant_of`) plays on its base's
        row, rewritten in place (`ScenarioPool.show`) when no other sub-environment is on that row; when one is
        (it plays the base or another variant of it), this one plays what the row shows and the sampler is told
        (`played`)."""
        if ids is not None:
            wanted = check_ids(ids, len(env_index), self.pool.row_index)
        else:
            wanted = list(self._sampler.sample(len(env_index), self.np_random, env_index))
        resetting = {int(j) for j in env_index}
        busy: dict[int, str] = {}  # row -> what it plays for a sub-environment that keeps running or reset just now
        if self._state is not None:
            for i in range(self.num_envs):
                if i not in resetting:
                    busy[int(self._state.row[i])] = str(self._playing[i])
        rows = np.empty(len(env_index), dtype=np.int32)
        for k, (j, sid) in enumerate(zip(env_index, wanted, strict=True)):
            variant = None if sid in self.pool.row_index else self._sampler.variant_of(sid)
            base = variant.base_id if variant is not None else sid
            row = int(self.pool.row_of([base])[0])
            shown = self.pool.showing(row)
            now = shown.id if shown is not None else self.pool.ids[row]
            if now != sid:
                if row in busy:
                    self._sampler.played(sid, now)
                    sid = now
                else:
                    self.pool.show(row, variant)
            busy[row] = sid
            rows[k] = row
            self._playing[int(j)] = sid
        return rows

    def reset(self, *, seed: int | list[int] | None = None, options: Info | None = None) -> tuple[Obs, Info]:
        """Reset all sub-environments, or those of `options["reset_mask"]` (bool[B]), optionally into
        `options["scenario_id"]` (one id for all of them, or a list with one id per sub-environment reset)."""
        super().reset(seed=seed)  # type: ignore[arg-type]
        opts = check_options(options, ("reset_mask", *RESET_OPTIONS))
        if seed is not None and isinstance(self._sampler, FixedSampler):
            self._sampler.restart()
        mask = None if opts.get("reset_mask") is None else check_mask(opts["reset_mask"], self.num_envs)
        if mask is None or self._state is None:
            mask = np.ones(self.num_envs, dtype=bool)
            rows = self._draw(np.arange(self.num_envs), opts.get("scenario_id"))
            record = self.render_mode is not None
            self._state = core.reset(self.pool.batch, self.sim_config, rows=rows, record_trace=record)
        else:
            self._state = self._reset_rows(mask, opts.get("scenario_id"))
        self._autoreset &= ~mask
        self._ended &= ~mask
        obs = self._observe(self._state)
        self._start_rollouts(mask, obs)
        return obs, self._reset_info(mask)

    def _reset_rows(self, mask: NDArray[np.bool_], ids: Any = None) -> SimState:
        assert self._state is not None
        idx = np.flatnonzero(mask)
        target = self._state.row.copy()
        target[idx] = self._draw(idx, ids)
        return core.reset_rows(self.pool.batch, self._state, mask, target, self.sim_config)

    def _reset_info(self, mask: NDArray[np.bool_]) -> dict[str, Any]:
        assert self._state is not None
        return {"scenario_id": self._playing.copy(), "_scenario_id": mask.copy()}

    # rollouts for samplers that want them (`ScenarioSampler.wants_rollouts`) ---------------------
    def _start_rollouts(self, mask: NDArray[np.bool_], obs: Obs) -> None:
        if not self._sampler.wants_rollouts:
            return
        assert self._state is not None
        st = self._state
        for j in np.flatnonzero(mask):
            self._rollouts[j] = {"obs": [obs[j].copy()], "xy": [st.ego_xy[j].copy()], "heading": [float(st.heading[j])],
                                 "ttc": [np.inf]}  # fmt: skip

    def _record_step(self, stepped: NDArray[np.bool_], ended: NDArray[np.bool_], obs: Obs, state: SimState,
                     info: StepInfo, infos: Info) -> None:  # fmt: skip
        if not self._sampler.wants_rollouts:
            return
        done: list[EpisodeRecord] = []
        metrics = infos["episode_metrics"]
        for j in np.flatnonzero(stepped):
            r = self._rollouts[j]
            if not r:
                continue
            r["obs"].append(obs[j].copy())
            r["xy"].append(state.ego_xy[j].copy())
            r["heading"].append(float(state.heading[j]))
            r["ttc"].append(float(info.ttc[j]))
            if ended[j]:
                sid = str(self._playing[j])
                variant = self._sampler.variant_of(sid) if sid not in self.pool.row_index else None
                done.append(EpisodeRecord(
                    scenario_id=sid, base_id=variant.base_id if variant is not None else sid,
                    metrics={k: np.asarray(v)[j].item() for k, v in metrics.items()},
                    ego_xy=np.array(r["xy"], np.float32), ego_heading=np.array(r["heading"], np.float32),
                    ttc=np.array(r["ttc"], np.float32), obs=np.stack(r["obs"]).astype(np.float32),
                ))  # fmt: skip
                self._rollouts[j] = {}
        if done:
            self._sampler.episodes_ended(done)

    def step(self, actions: Obs) -> tuple[Obs, NDArray[np.float32], NDArray[np.bool_], NDArray[np.bool_], Info]:
        """One 0.1 s step of all B sub-environments under `actions` float32[B, 2] (see the module docstring)."""
        if self._state is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        if self._ended.any():
            which = ", ".join(map(str, np.flatnonzero(self._ended)[:8]))
            raise EpisodeEndedError(
                f"sub-environment(s) {which} ended (autoreset DISABLED): reset them with "
                "reset(options={'reset_mask': ...}) before step()"
            )
        act = check_actions(actions, (self.num_envs, 2))
        state, info = core.step(self.pool.batch, self._state, act, self.sim_config)
        reward = info.reward.copy()
        terminated, truncated = info.terminated.copy(), info.truncated.copy()
        ended = terminated | truncated
        infos = self._step_info(info, state, ended)
        pending = np.zeros(self.num_envs, dtype=bool)
        stepped_state = state
        if self.autoreset_mode == AutoresetMode.NEXT_STEP and self._autoreset.any():
            pending = self._autoreset
            self._state = state
            state = self._reset_rows(pending)
            reward[pending], terminated[pending], truncated[pending] = 0.0, False, False
            ended &= ~pending
            infos["_scenario_id"] = pending.copy()
        self._state = state
        obs = self._observe(state)
        self._record_step(info.active & ~pending, ended, obs, stepped_state, info, infos)
        self._start_rollouts(pending, obs)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            infos["final_obs"], infos["_final_obs"] = obs.copy(), ended.copy()
            infos["final_info"] = {"episode_metrics": infos["episode_metrics"], "_episode_metrics": ended.copy()}
            infos["_final_info"] = ended.copy()
            self._state = self._reset_rows(ended)
            obs = self._observe(self._state)
            self._start_rollouts(ended, obs)
        elif self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = ended
        else:
            self._ended |= ended
        infos["scenario_id"] = self._playing.copy()
        infos.setdefault("_scenario_id", np.zeros(self.num_envs, dtype=bool))
        return obs, reward, terminated, truncated, infos

    def _step_info(self, info: StepInfo, state: SimState, ended: NDArray[np.bool_]) -> dict[str, Any]:
        active = info.active
        out: dict[str, Any] = {"reward_terms": dict(info.reward_terms), "_reward_terms": active.copy()}
        for name in ("cost", *_STEP_FLAGS):
            out[name], out[f"_{name}"] = getattr(info, name), active
        m = episode_metrics(state)
        out["episode_metrics"] = {k: getattr(m, k) for k in m.__dataclass_fields__}
        out["_episode_metrics"] = ended.copy()
        for i in np.flatnonzero(ended):
            self._recent.append((bool(m.crash[i]), float(m.route_completion[i])))
        return out

    def close_extras(self, **kwargs: Any) -> None:
        """gymnasium's `close()` hook: close the sampler (a closed-loop sampler flushes its writes)."""
        self._sampler.close()

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:  # type: ignore[override]
        """One RGB frame (uint8[H, W, 3], ego-following view) per sub-environment, with
        `render_mode="rgb_array"` (gymnasium's vector render API); None otherwise."""
        if self.render_mode != "rgb_array" or self._state is None:
            return None
        from alignadv.sim.render_rollout import render_state_frame

        state = self._state
        return tuple(render_state_frame(self.pool.scenarios[int(row)], state, env=i) for i, row in enumerate(state.row))
