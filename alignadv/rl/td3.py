"""TD3 as an RLlib algorithm on the new API stack: `TD3Config(SACConfig)` and `TD3(SAC)`.

Subclassing follows RLlib's own TQC (`TQCConfig(SACConfig)`, `TQC(SAC)`): TD3 inherits SAC's
config surface (γ, τ, actor/critic lrs, batch size, warm-up, n-step = 1, checkpoint flags) and
DQN's algorithm scaffolding, and replaces the three parts that differ: the RLModule
(`TD3TorchRLModule`), the learner (`TD3TorchLearner`) and `training_step`. It never falls back
to SAC: `get_default_rl_module_spec` and `get_default_learner_class` return TD3's classes and
`validate` refuses anything else.

`training_step` (one sampling round; RLlib repeats it until `min_sample_timesteps_per_iteration`):
1. EnvRunners sample `rollout_fragment_length × num_envs_per_env_runner` steps per runner through
   RLlib's EnvRunner/connector machinery (`synchronous_parallel_sample`); uniformly random actions
   (`random_actions=True`) until `num_steps_sampled_before_learning_starts` env steps.
2. The episode chunks are flattened into the `FlatReplayBuffer` (it takes the slot of RLlib's
   `local_replay_buffer`; RLlib's episode buffer + learner connector is ~5x slower here).
3. After warm-up: `updates_per_step` gradient updates per new env step, as ONE
   `LearnerGroup.update(batch=...)` call with `minibatch_size = train_batch_size_per_learner`,
   i.e. K uniform minibatches of N transitions go straight to the Learner (no learner connector).
4. New actor weights are synced to the EnvRunners (`inference_only=True`: actor only).
5. `round_hook()`, if set, is called (a job's live progress display; never part of the state).

Checkpoints (`save_to_path` / `restore_from_path`, local paths): RLlib's components (learner
group with module + optimizer states + TD3 update counter, env runner, metrics) plus this
algorithm's exact step counters in the state file, plus `replay_buffer.npz` (the filled rows of
the replay buffer and its sampler RNG) when `store_buffer_in_checkpoints` (TD3's default: True).
What is NOT saved: the envs' in-progress episodes (after a restore each env starts a fresh
episode; the interrupted episode's transitions stay in the buffer, truncated without a final
bootstrap target — it is simply never continued).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from ray.rllib.algorithms.algorithm_config import NotProvided
from ray.rllib.algorithms.sac.sac import SAC, SACConfig
from ray.rllib.core import DEFAULT_MODULE_ID
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModuleSpec
from ray.rllib.execution.rollout_ops import synchronous_parallel_sample
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils.metrics import (
    ENV_RUNNER_RESULTS,
    ENV_RUNNER_SAMPLING_TIMER,
    LEARNER_RESULTS,
    LEARNER_UPDATE_TIMER,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    REPLAY_BUFFER_ADD_DATA_TIMER,
    REPLAY_BUFFER_SAMPLE_TIMER,
    SYNCH_WORKER_WEIGHTS_TIMER,
    TIMERS,
)

from alignadv.rl.bundle import export_bundle
from alignadv.rl.config import TD3Hyperparams
from alignadv.rl.episodes import episodes_to_transitions
from alignadv.rl.replay import FlatReplayBuffer
from alignadv.rl.td3_learner import TD3TorchLearner
from alignadv.rl.td3_module import TD3TorchRLModule

logger = logging.getLogger(__name__)

REPLAY_FILE = "replay_buffer.npz"
"""Replay buffer file inside an algorithm checkpoint folder."""
TD3_STATE_KEY = "td3_counters"
MODEL_CONFIG_KEYS = ("actor_hiddens", "critic_hiddens", "exploration_noise", "target_noise", "target_noise_clip")
"""TD3Config attributes the RLModule reads from its model config (`td3_module.DEFAULT_MODEL_CONFIG`)."""


class TD3Config(SACConfig):
    """RLlib config of TD3; defaults are `TD3Hyperparams()` (CAT's values)."""

    def __init__(self, algo_class: type | None = None) -> None:
        super().__init__(algo_class=algo_class or TD3)
        hp = TD3Hyperparams()
        self.policy_delay = hp.policy_delay
        self.target_noise = hp.target_noise
        self.target_noise_clip = hp.target_noise_clip
        self.exploration_noise = hp.exploration_noise
        self.actor_hiddens = list(hp.actor_hiddens)
        self.critic_hiddens = list(hp.critic_hiddens)
        self.updates_per_step = hp.updates_per_step
        self.actor_lr, self.critic_lr = hp.actor_lr, hp.critic_lr
        self.gamma, self.tau = hp.gamma, hp.tau
        self.train_batch_size_per_learner = hp.batch_size
        self.num_steps_sampled_before_learning_starts = hp.warmup_steps
        # `type` only satisfies SACConfig.validate (new stack => an episode buffer); TD3 builds a
        # FlatReplayBuffer of this capacity instead (see `TD3._create_local_replay_buffer_if_necessary`).
        self.replay_buffer_config: dict[str, Any] = {"type": "EpisodeReplayBuffer", "capacity": hp.buffer_size}
        self.store_buffer_in_checkpoints = True
        # With True, RLlib's TorchLearner skips its two isfinite() passes over every gradient
        # (~30 tiny ops + host syncs per update); TD3's MSE losses give finite gradients.
        self.torch_skip_nan_gradients = True
        # Sampling rounds of 50 steps per env, then 50 updates per env (update-to-data ratio 1):
        # amortises RLlib's per-round costs (sample() call, weight sync, learner call) over 50
        # updates. The original TD3 code trained once per episode; CleanRL once per step.
        self.rollout_fragment_length = 50
        # One `train()` = 1000 env steps (whole rounds), so runs stop at exact, resumable counts.
        self.min_time_s_per_iteration = 0
        self.min_sample_timesteps_per_iteration = 1000

    @classmethod
    def from_hyperparams(cls, hp: TD3Hyperparams) -> TD3Config:
        """A config carrying every value of `hp` (env, runners and resources are set separately)."""
        cfg = cls().training(
            policy_delay=hp.policy_delay,
            target_noise=hp.target_noise,
            target_noise_clip=hp.target_noise_clip,
            exploration_noise=hp.exploration_noise,
            actor_hiddens=list(hp.actor_hiddens),
            critic_hiddens=list(hp.critic_hiddens),
            updates_per_step=hp.updates_per_step,
            actor_lr=hp.actor_lr,
            critic_lr=hp.critic_lr,
            gamma=hp.gamma,
            tau=hp.tau,
            train_batch_size_per_learner=hp.batch_size,
            num_steps_sampled_before_learning_starts=hp.warmup_steps,
            replay_buffer_config={"capacity": hp.buffer_size},
        )
        return cfg.debugging(seed=hp.seed)

    def training(
        self,
        *,
        policy_delay: int | Any = NotProvided,
        target_noise: float | Any = NotProvided,
        target_noise_clip: float | Any = NotProvided,
        exploration_noise: float | Any = NotProvided,
        actor_hiddens: list[int] | Any = NotProvided,
        critic_hiddens: list[int] | Any = NotProvided,
        updates_per_step: float | Any = NotProvided,
        **kwargs: Any,
    ) -> TD3Config:
        """TD3's own settings (see `TD3Hyperparams` for their meaning); the rest goes to SAC's."""
        super().training(**kwargs)
        given = dict(
            policy_delay=policy_delay,
            target_noise=target_noise,
            target_noise_clip=target_noise_clip,
            exploration_noise=exploration_noise,
            actor_hiddens=actor_hiddens,
            critic_hiddens=critic_hiddens,
            updates_per_step=updates_per_step,
        )
        for name, value in given.items():
            if value is not NotProvided:
                setattr(self, name, value)
        return self

    def validate(self) -> None:
        super().validate()
        if self.framework_str != "torch":
            raise ValueError(f"TD3 supports framework='torch' only, got {self.framework_str!r}")
        if not issubclass(self.algo_class, TD3):
            raise ValueError(f"TD3Config must build a TD3 algorithm, got {self.algo_class}")
        module_class = self.rl_module_spec.module_class
        if not (isinstance(module_class, type) and issubclass(module_class, TD3TorchRLModule)):
            raise ValueError(f"TD3 needs a TD3TorchRLModule (sub)class, got {module_class}")
        if not issubclass(self.learner_class, TD3TorchLearner):
            raise ValueError(f"TD3 needs a TD3TorchLearner (sub)class, got {self.learner_class}")
        if self.policy_delay < 1 or self.updates_per_step <= 0:
            raise ValueError("policy_delay must be >= 1 and updates_per_step > 0")
        if self.n_step != 1:
            raise ValueError(f"TD3 here uses 1-step targets, got n_step={self.n_step}")
        if not self.normalize_actions:
            raise ValueError("TD3's actor outputs [-1, 1]; keep normalize_actions=True so RLlib rescales to the env")

    def get_default_rl_module_spec(self) -> RLModuleSpec:
        return RLModuleSpec(module_class=TD3TorchRLModule)

    def get_default_learner_class(self) -> type:
        return TD3TorchLearner

    @property
    def _model_config_auto_includes(self) -> dict[str, Any]:
        return super()._model_config_auto_includes | {key: getattr(self, key) for key in MODEL_CONFIG_KEYS}


class TD3(SAC):
    """Twin Delayed DDPG (Fujimoto et al. 2018) with a flat replay buffer; see the module docstring."""

    local_replay_buffer: FlatReplayBuffer

    @classmethod
    def get_default_config(cls) -> TD3Config:
        return TD3Config()

    def setup(self, config: TD3Config) -> None:
        super().setup(config)
        self.env_steps = 0
        """Env steps sampled over the whole run (restored from checkpoints)."""
        self.round_hook: Callable[[], None] | None = None
        """Called after every sampling round (+ its updates), e.g. to refresh a progress display."""
        self._updates_owed = 0.0
        action_space = self.env_runner_group.get_spaces()[DEFAULT_MODULE_ID][1]
        self._action_bounds = (np.asarray(action_space.low), np.asarray(action_space.high))
        seed = self.config.seed
        if seed is not None:  # RLlib seeds envs, numpy and torch, not the random warm-up actions
            self.env_runner_group.foreach_env_runner(
                lambda er: er.env.action_space.seed(seed + 1000 * er.worker_index) if er.env else None,
                local_env_runner=True,
            )

    def _create_local_replay_buffer_if_necessary(self, config: TD3Config) -> FlatReplayBuffer:
        return FlatReplayBuffer(int(config.replay_buffer_config["capacity"]), seed=config.seed)

    @property
    def replay(self) -> FlatReplayBuffer:
        return self.local_replay_buffer

    def training_step(self) -> None:
        self._training_round()
        if self.round_hook is not None:
            self.round_hook()

    def _training_round(self) -> None:
        cfg = self.config
        warmup = self.env_steps < cfg.num_steps_sampled_before_learning_starts
        with self.metrics.log_time((TIMERS, ENV_RUNNER_SAMPLING_TIMER)):
            episodes, runner_metrics = synchronous_parallel_sample(
                worker_set=self.env_runner_group,
                concat=True,
                sample_timeout_s=cfg.sample_timeout_s,
                random_actions=warmup,
                _uses_new_env_runners=True,
                _return_metrics=True,
            )
        self.metrics.aggregate(runner_metrics, key=ENV_RUNNER_RESULTS)
        with self.metrics.log_time((TIMERS, REPLAY_BUFFER_ADD_DATA_TIMER)):
            rows = episodes_to_transitions(episodes, env_unit_bounds=self._action_bounds if warmup else None)
            if rows:
                self.replay.add(**rows)
        new_steps = len(rows.get("rewards", ()))
        self.env_steps += new_steps
        self.metrics.log_value("td3_env_steps", self.env_steps, window=1)
        # `updates_per_step` updates for every env step past the warm-up (CleanRL: step > learning_starts).
        past_warmup = self.env_steps - max(self.env_steps - new_steps, cfg.num_steps_sampled_before_learning_starts)
        if past_warmup <= 0:
            return
        self._updates_owed += past_warmup * cfg.updates_per_step
        num_updates = int(self._updates_owed)
        self._updates_owed -= num_updates
        if num_updates:
            self._update(num_updates)

    def _update(self, num_updates: int) -> None:
        """`num_updates` TD3 updates on fresh uniform minibatches, in one LearnerGroup call.

        With L > 1 remote learners the batch is split L ways: each update is one data-parallel
        step on L·N rows (N = `train_batch_size_per_learner`, RLlib's convention).
        """
        batch_size = self.config.train_batch_size_per_learner
        num_learners = max(1, self.config.num_learners)
        with self.metrics.log_time((TIMERS, REPLAY_BUFFER_SAMPLE_TIMER)):
            s = self.replay.sample(num_updates * batch_size * num_learners)
            train_batch = SampleBatch(
                {
                    Columns.OBS: s["obs"],
                    Columns.ACTIONS: s["actions"],
                    Columns.REWARDS: s["rewards"],
                    Columns.NEXT_OBS: s["next_obs"],
                    Columns.TERMINATEDS: s["terminated"],
                }
            )
        with self.metrics.log_time((TIMERS, LEARNER_UPDATE_TIMER)):
            results = self.learner_group.update(
                batch=MultiAgentBatch({DEFAULT_MODULE_ID: train_batch}, env_steps=len(train_batch)),
                timesteps={NUM_ENV_STEPS_SAMPLED_LIFETIME: self.env_steps},
                minibatch_size=batch_size,
                num_epochs=1,
            )
        self.metrics.aggregate(results, key=LEARNER_RESULTS)
        with self.metrics.log_time((TIMERS, SYNCH_WORKER_WEIGHTS_TIMER)):
            self.env_runner_group.sync_weights(from_worker_or_learner_group=self.learner_group, inference_only=True)

    def export_policy_bundle(self, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
        """Write a Ray-free `PolicyBundle` (actor + twin critics) of the learner's current weights."""
        state = self.learner_group.get_weights(module_ids=[DEFAULT_MODULE_ID])[DEFAULT_MODULE_ID]
        obs_space, act_space = self.env_runner_group.get_spaces()[DEFAULT_MODULE_ID]
        provenance = {
            "algorithm": f"{type(self).__module__}.{type(self).__name__}",
            "env": str(self.config.env),
            "env_steps": self.env_steps,
            "seed": self.config.seed,
            "td3": {key: getattr(self.config, key) for key in (*MODEL_CONFIG_KEYS, "policy_delay", "gamma", "tau")},
        }
        return export_bundle(
            path,
            module_state=state,
            observation_space=obs_space,
            action_space=act_space,
            actor_hiddens=list(self.config.actor_hiddens),
            critic_hiddens=list(self.config.critic_hiddens),
            meta=provenance | (meta or {}),
        )

    # --- checkpoints --------------------------------------------------------------------------
    def get_state(self, *args: Any, **kwargs: Any) -> dict[str, Any]:
        state = super().get_state(*args, **kwargs)
        state[TD3_STATE_KEY] = {"env_steps": self.env_steps, "updates_owed": self._updates_owed}
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        super().set_state(state)
        if TD3_STATE_KEY in state:
            self.env_steps = int(state[TD3_STATE_KEY]["env_steps"])
            self._updates_owed = float(state[TD3_STATE_KEY]["updates_owed"])

    def save_to_path(self, path: str | Path | None = None, **kwargs: Any) -> str:
        out = super().save_to_path(path, **kwargs)
        if self.config.store_buffer_in_checkpoints:
            self.replay.save(Path(out) / REPLAY_FILE)
        return out

    def restore_from_path(self, path: str | Path, *args: Any, **kwargs: Any) -> None:
        super().restore_from_path(path, *args, **kwargs)
        replay_file = Path(path) / REPLAY_FILE
        if self.config.store_buffer_in_checkpoints and replay_file.exists():
            self.replay.load(replay_file)
        elif self.config.store_buffer_in_checkpoints:
            logger.warning("%s has no %s: resuming with an empty replay buffer", path, REPLAY_FILE)
