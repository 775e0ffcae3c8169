"""Our driving environment for RLlib: an env creator that returns the native batched `AlignADVVectorEnv`.

`register_rllib_env()` registers `make_env` with Ray's env registry as `RLLIB_ENV_ID`; RLlib's
`SingleAgentEnvRunner` then registers it with gymnasium as both entry points and, with
`gym_env_vectorize_mode="vector_entry_point"` (`configure_env`), builds `gym.make_vec(...)`, calling
`make_env(env_config | {"num_envs": B})`: B sub-environments on ONE batched simulator in the
EnvRunner's own process (no B processes). Autoreset is gymnasium's NEXT_STEP, which RLlib expects.

`env_config` keys (all JSON-able except an optional sampler object; `EnvSpec` writes them):
- `num_envs`      B sub-environments (RLlib passes `num_envs_per_env_runner`);
- `dataset_dir`   a dataset folder (`alignadv data synth/import`) or a folder of ScenarioNet pickles
  (imported once into `<runs_dir>/cache/`), with `split` ("train"/"test"/None for all);
- otherwise the synthesised default set `synthesize(synth_n, synth_seed)` cut into the same
  stratified train/test split as `alignadv data synth --n synth_n --seed synth_seed` (382 / 98 of 480);
  only the scenarios of the chosen split are synthesised (~15 s for the 382 training scenarios);
- `observation`   preset name: "cat" (112 floats, CAT's sensors; used for paper runs) or "scenarioenv" (161);
- `sampler`       the scenario sampler hook: a registered name ("uniform", default), a `ScenarioSampler`,
  or a callable `(worker_index: int) -> ScenarioSampler` (e.g. a curriculum); `set_sampler` swaps it
  on all EnvRunners of a running algorithm.

`alignadv.rl.bundle_env.make_env_for(bundle)` builds the gymnasium env a policy bundle was trained on.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from functools import lru_cache
from typing import Any

from alignadv.sim.env_pool import ScenarioSet
from alignadv.sim.envs import AlignADVVectorEnv
from alignadv.sim.sampler import ScenarioSampler

RLLIB_ENV_ID = "alignadv-scenario-vector"
"""The name of `make_env` in Ray's env registry."""
DEFAULT_SYNTH_N = 480
DEFAULT_SYNTH_SEED = 0
SamplerHook = ScenarioSampler | str | Callable[[int], ScenarioSampler] | None


@dataclass(frozen=True)
class EnvSpec:
    """Where the scenarios come from and how the env observes them (the JSON-able part of env_config)."""

    split: str | None = "train"
    """"train" / "test" split of the dataset or of the synthesised set; None: all scenarios."""
    dataset_dir: str | None = None
    """A dataset folder; None: the synthesised default set."""
    synth_n: int = DEFAULT_SYNTH_N
    synth_seed: int = DEFAULT_SYNTH_SEED
    observation: str = "cat"
    """Observation preset ("cat": 112 floats, "scenarioenv": 161)."""

    def to_env_config(self, num_envs: int = 1, sampler: SamplerHook = None) -> dict[str, Any]:
        """An RLlib `env_config` for `make_env`."""
        out: dict[str, Any] = asdict(self) | {"num_envs": num_envs}
        if sampler is not None:
            out["sampler"] = sampler
        return out

    @classmethod
    def from_env_config(cls, env_config: Mapping[str, Any]) -> EnvSpec:
        keys = cls.__dataclass_fields__
        return cls(**{k: v for k, v in env_config.items() if k in keys})

    def with_split(self, split: str | None) -> EnvSpec:
        return EnvSpec(split, self.dataset_dir, self.synth_n, self.synth_seed, self.observation)

    def scenarios(self) -> ScenarioSet:
        """The scenarios of this spec (cached per process; a `ScenarioSet` survives deep copies)."""
        return _load_scenarios(self.dataset_dir, self.split, self.synth_n, self.synth_seed)


@lru_cache(maxsize=8)
def _load_scenarios(dataset_dir: str | None, split: str | None, synth_n: int, synth_seed: int) -> ScenarioSet:
    if dataset_dir is not None:
        from alignadv.scenario.dataset import load_dataset
        from alignadv.sim.env_pool import dataset_folder

        return ScenarioSet(load_dataset(dataset_folder(dataset_dir), split=split))
    from alignadv.scenario.synth.default_set import synth_split

    return ScenarioSet(synth_split(synth_n, synth_seed, split))


def _resolve_sampler(hook: SamplerHook, worker_index: int) -> ScenarioSampler | str | None:
    if hook is None or isinstance(hook, ScenarioSampler | str):
        return hook
    return hook(worker_index)


def make_env(env_config: Mapping[str, Any]) -> AlignADVVectorEnv:
    """RLlib env creator: `AlignADVVectorEnv` with `env_config["num_envs"]` sub-environments (module docstring)."""
    spec = EnvSpec.from_env_config(env_config)
    worker_index = int(getattr(env_config, "worker_index", 0))
    return AlignADVVectorEnv(
        num_envs=int(env_config.get("num_envs", 1)),
        scenarios=spec.scenarios(),
        sampler=_resolve_sampler(env_config.get("sampler"), worker_index),
        observation=spec.observation,
    )


def set_sampler(algo: Any, sampler: Callable[[int], ScenarioSampler] | str) -> None:
    """Swap the scenario sampler of every EnvRunner of a running RLlib algorithm (takes effect at resets).

    `sampler(worker_index)` builds each runner's sampler there (a name works too).
    """

    def _swap(runner: Any) -> None:
        env = getattr(runner, "env", None)
        if env is not None:
            env.unwrapped.set_sampler(_resolve_sampler(sampler, runner.worker_index))

    algo.env_runner_group.foreach_env_runner(_swap, local_env_runner=True)


def register_rllib_env() -> str:
    """Register `make_env` with Ray's env registry (idempotent); returns `RLLIB_ENV_ID`."""
    from ray.tune.registry import register_env

    register_env(RLLIB_ENV_ID, make_env)
    return RLLIB_ENV_ID


def configure_env(config: Any, spec: EnvSpec, num_envs: int, sampler: SamplerHook = None) -> Any:
    """`config` (an RLlib AlgorithmConfig) set up for `spec`: one local EnvRunner with `num_envs` batched envs.

    EnvRunners stay local (`num_env_runners=0`): on 2 cores a remote runner only adds Ray overhead;
    the B sub-environments are one batched simulator either way.
    """
    return config.environment(env=register_rllib_env(), env_config=spec.to_env_config(num_envs, sampler)).env_runners(
        num_env_runners=0, num_envs_per_env_runner=num_envs, gym_env_vectorize_mode="vector_entry_point"
    )
