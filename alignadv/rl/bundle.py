"""Policy bundles: a trained TD3 actor + twin critics that any service loads without Ray.

A bundle is a folder with two files:
- `bundle.json`: format version, architecture (obs/action sizes, hidden sizes, activations),
  observation and action spaces (Box shape, dtype, bounds; ±inf written as strings),
  provenance (`meta`: algorithm, env steps, hyperparameters, ...);
- `weights.pt`: `{"actor": ..., "qf": ..., "qf_twin": ...}` plain torch state dicts of the
  `alignadv.rl.networks` modules, loaded with `torch.load(weights_only=True)`.

`PolicyBundle.act` returns actions in the normalised space [-1, 1]^A the critics were trained on
(`to_env_units` maps them to the env's bounds; for the driving env the two coincide).
`PolicyBundle.q` gives both critics' Q(s, a) (paper §4.3.2 uses expert Q-values). `load` checks
a bundle completely before building anything (`bundle_schema.py`: schema, sizes, weights file size,
finite weights) and raises one-line `PolicyBundleError`s. No Ray imports.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from alignadv.errors import PolicyBundleError
from alignadv.rl.bundle_schema import check_weights, finite_problem, read_bundle_doc
from alignadv.rl.networks import DeterministicActor, QNetwork

FORMAT_VERSION = 1
BUNDLE_FILE = "bundle.json"
WEIGHTS_FILE = "weights.pt"
NETWORKS = ("actor", "qf", "qf_twin")


def _encode_bounds(values: np.ndarray) -> list[Any]:
    return [v if math.isfinite(v) else str(v) for v in np.asarray(values, np.float64).ravel().tolist()]


def _decode_bounds(values: list[Any], shape: tuple[int, ...]) -> np.ndarray:
    return np.array([float(v) for v in values], np.float32).reshape(shape)


def space_to_json(space: gym.spaces.Box) -> dict[str, Any]:
    """A Box as JSON: shape, dtype, low, high (non-finite bounds as "inf"/"-inf")."""
    if not isinstance(space, gym.spaces.Box):
        raise PolicyBundleError("space", f"only Box spaces are bundled, got {space}")
    return {
        "type": "Box",
        "shape": list(space.shape),
        "dtype": str(space.dtype),
        "low": _encode_bounds(space.low),
        "high": _encode_bounds(space.high),
    }


def space_from_json(doc: Mapping[str, Any]) -> gym.spaces.Box:
    shape = tuple(doc["shape"])
    low, high = _decode_bounds(doc["low"], shape), _decode_bounds(doc["high"], shape)
    return gym.spaces.Box(low=low, high=high, shape=shape, dtype=np.dtype(doc["dtype"]))


def _sub_state(state: Mapping[str, Any], prefix: str) -> dict[str, torch.Tensor]:
    """Entries `prefix.xxx` of a flat module state dict, as tensors keyed `xxx`."""
    head = prefix + "."
    return {k[len(head) :]: torch.as_tensor(np.asarray(v)) for k, v in state.items() if k.startswith(head)}


def export_bundle(
    path: str | Path,
    *,
    module_state: Mapping[str, Any],
    observation_space: gym.spaces.Box,
    action_space: gym.spaces.Box,
    actor_hiddens: list[int],
    critic_hiddens: list[int],
    meta: Mapping[str, Any] | None = None,
) -> Path:
    """Write a bundle from a TD3 RLModule state dict (keys `actor.*`, `qf.*`, `qf_twin.*`; targets ignored)."""
    out = Path(path)
    weights = {name: _sub_state(module_state, name) for name in NETWORKS}
    missing = [name for name, sd in weights.items() if not sd]
    if missing:
        raise PolicyBundleError(str(out), f"module state has no weights for {missing}")
    obs_dim, act_dim = int(np.prod(observation_space.shape)), int(np.prod(action_space.shape))
    doc = {
        "format_version": FORMAT_VERSION,
        "architecture": {
            "obs_dim": obs_dim,
            "act_dim": act_dim,
            "actor_hiddens": list(actor_hiddens),
            "critic_hiddens": list(critic_hiddens),
            "hidden_activation": "relu",
            "actor_output": "tanh",
            "critic_input": "concat(obs, action)",
        },
        "observation_space": space_to_json(observation_space),
        "action_space": space_to_json(action_space),
        "meta": dict(meta or {}),
    }
    # Written beside, checked, then renamed into place: a reader (the predictor server scoring a learner's newest
    # policies/step_N) never sees a half-written bundle.
    tmp = out.with_name(f".{out.name}.tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    torch.save(weights, tmp / WEIGHTS_FILE)
    (tmp / BUNDLE_FILE).write_text(json.dumps(doc, indent=2, default=str) + "\n")
    PolicyBundle.load(tmp)  # fail now, not in the consumer, if the bundle does not rebuild
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return out


@dataclass(frozen=True)
class PolicyBundle:
    """Actor μ(s) and twin critics Q1, Q2(s, a) rebuilt from a bundle folder (CPU, eval mode)."""

    actor: DeterministicActor
    qf: QNetwork
    qf_twin: QNetwork
    observation_space: gym.spaces.Box
    action_space: gym.spaces.Box
    meta: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    """The folder it was loaded from (named in errors)."""

    @classmethod
    def load(cls, path: str | Path) -> PolicyBundle:
        """Rebuild a bundle after checking it completely (`bundle_schema`): bundle.json's schema and
        sizes, the weights file's size, the state dicts' keys and shapes, and finite weights.
        Raises PolicyBundleError (one line naming the folder)."""
        folder = Path(path)
        doc = read_bundle_doc(folder, BUNDLE_FILE)
        arch = doc.architecture
        check_weights(folder, WEIGHTS_FILE, arch)
        try:
            weights = torch.load(folder / WEIGHTS_FILE, map_location="cpu", weights_only=True)
        except Exception as exc:  # torch raises many kinds for a corrupt or unsafe file; all mean "unusable"
            message = " ".join(str(exc).split())[:200]
            raise PolicyBundleError(
                str(folder), f"cannot read {WEIGHTS_FILE} ({type(exc).__name__}: {message})"
            ) from exc
        if not isinstance(weights, dict) or set(weights) != set(NETWORKS):
            have = sorted(map(str, weights)) if isinstance(weights, dict) else type(weights).__name__
            raise PolicyBundleError(str(folder), f"{WEIGHTS_FILE} must hold {list(NETWORKS)}, holds {have}")
        d, a = arch.obs_dim, arch.act_dim
        actor = DeterministicActor(d, a, arch.actor_hiddens)
        qf, qf_twin = QNetwork(d, a, arch.critic_hiddens), QNetwork(d, a, arch.critic_hiddens)
        for name, net in (("actor", actor), ("qf", qf), ("qf_twin", qf_twin)):
            try:
                net.load_state_dict(weights[name])
            except (KeyError, RuntimeError, TypeError, AttributeError) as exc:
                message = " ".join(str(exc).split())[:200]
                raise PolicyBundleError(
                    str(folder), f"weights of {name!r} do not fit the architecture: {message}"
                ) from exc
            net.eval().requires_grad_(False)
        problem = finite_problem(
            {name: net.state_dict() for name, net in (("actor", actor), ("qf", qf), ("qf_twin", qf_twin))}
        )
        if problem:
            raise PolicyBundleError(str(folder), problem)
        obs_space = space_from_json(doc.observation_space.model_dump())
        act_space = space_from_json(doc.action_space.model_dump())
        return cls(actor, qf, qf_twin, obs_space, act_space, dict(doc.meta), str(folder))

    @property
    def obs_dim(self) -> int:
        return int(np.prod(self.observation_space.shape))

    @property
    def observation_preset(self) -> str | None:
        """The env's observation preset the policy was trained with (meta.env_spec.observation), if recorded."""
        spec = self.meta.get("env_spec")
        preset = spec.get("observation") if isinstance(spec, dict) else None
        return preset if isinstance(preset, str) else None

    def check_obs_dim(self, dim: int, what: str = "the env") -> None:
        """PolicyBundleError (one line naming both shapes) unless `dim` is this policy's observation size."""
        if dim != self.obs_dim:
            preset = f", observation preset {self.observation_preset!r}" if self.observation_preset else ""
            raise PolicyBundleError(
                self.source or "policy bundle",
                f"the policy takes observations of shape ({self.obs_dim},){preset}, but {what} gives ({dim},); "
                "build the env with alignadv.rl.env_adapter.make_env_for(bundle)",
            )

    def _obs(self, obs: np.ndarray | torch.Tensor) -> torch.Tensor:
        x = torch.as_tensor(obs, dtype=torch.float32)
        if x.ndim == 1:
            x = x[None]
        if x.ndim < 2 or int(np.prod(x.shape[1:])) != self.obs_dim:
            self.check_obs_dim(
                int(np.prod(x.shape[1:])) if x.ndim >= 2 else 0, f"an observation batch of shape {tuple(x.shape)}"
            )
        return x.reshape(x.shape[0], self.obs_dim)

    @torch.no_grad()
    def act(self, obs: np.ndarray | torch.Tensor) -> np.ndarray:
        """Deterministic actions μ(s): obs [B, D] -> float32[B, A] in [-1, 1] (normalised units)."""
        return self.actor(self._obs(obs)).numpy()

    @torch.no_grad()
    def q(self, obs: np.ndarray | torch.Tensor, actions: np.ndarray | torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
        """Twin critics at (obs [B, D], normalised actions [B, A]) -> (Q1 float32[B], Q2 float32[B])."""
        x, u = self._obs(obs), torch.as_tensor(actions, dtype=torch.float32).reshape(len(obs), -1)
        return self.qf(x, u).numpy(), self.qf_twin(x, u).numpy()

    def to_env_units(self, actions: np.ndarray) -> np.ndarray:
        """Normalised [-1, 1] actions -> the env's [low, high] (what RLlib's unsquash does)."""
        low, high = self.action_space.low, self.action_space.high
        return (low + (np.clip(actions, -1.0, 1.0) + 1.0) * 0.5 * (high - low)).astype(np.float32)
