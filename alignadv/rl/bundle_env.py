"""The env a policy bundle was trained on: `make_env_for(bundle)`.

A bundle records its env in `bundle.json` (`meta.env_spec`: the scenario source and the observation
preset, written by `alignadv train`). `make_env_for` rebuilds that env (the single or the batched
vector env) so the bundle's observation size always fits, and refuses any env whose observation
size differs in one line naming both shapes (`PolicyBundle.check_obs_dim`); without it a wrong
preset surfaced as a bare torch reshape error deep in the actor.
"""

from __future__ import annotations

from typing import Any

from alignadv.rl.bundle import PolicyBundle
from alignadv.rl.config_schema import env_spec_from_meta
from alignadv.rl.env_adapter import EnvSpec

_UNSET: Any = object()


def make_env_for(
    bundle: Any,
    *,
    num_envs: int | None = None,
    split: str | None = _UNSET,
    dataset_dir: str | None = _UNSET,
    **env_kwargs: Any,
) -> Any:
    """The env `bundle` (a `PolicyBundle` or its folder) was trained on: its recorded scenario source
    (overridable: `dataset_dir`, `split`, default the test split) and observation preset.

    num_envs None: an `AlignADVScenarioEnv`; B: an `AlignADVVectorEnv` of B sub-environments.
    `env_kwargs` go to the env (sampler, render_mode, sim_config, ...). Raises PolicyBundleError
    when the env's observation size is not the bundle's (one line naming both shapes).
    """
    from alignadv.sim.envs import AlignADVScenarioEnv, AlignADVVectorEnv

    if not isinstance(bundle, PolicyBundle):
        bundle = PolicyBundle.load(bundle)
    spec = env_spec_from_meta(bundle.meta, bundle.source or "bundle")
    if dataset_dir is not _UNSET:
        spec = EnvSpec(spec.split, dataset_dir, spec.synth_n, spec.synth_seed, spec.observation)
    spec = spec.with_split("test" if split is _UNSET else split)
    scenarios = spec.scenarios()
    if num_envs is None:
        env: Any = AlignADVScenarioEnv(scenarios=scenarios, observation=spec.observation, **env_kwargs)
        dim = int(env.observation_space.shape[0])
    else:
        env = AlignADVVectorEnv(num_envs=num_envs, scenarios=scenarios, observation=spec.observation, **env_kwargs)
        dim = int(env.single_observation_space.shape[0])
    bundle.check_obs_dim(dim, f"the env (observation preset {spec.observation!r})")
    return env
