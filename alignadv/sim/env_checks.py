"""Misuse checks of the gymnasium environments: actions, reset options, masks, finished episodes.

gymnasium leaves argument checking to the environment; ours refuses bad input at the boundary
with an `EnvUsageError` that says what was expected, instead of a bare ValueError deep in the
simulator or, worse, a silently wrong step: a (2,) action for the single env and (B, 2) for the
vector env, numeric and finite (values outside [-1, 1] are clipped, as in MetaDrive); `options`
a dict with known keys only; a `reset_mask` of B booleans; `scenario_id` one known id (or, for the
vector env, a list of them, as many as the sub-environments being reset). Stepping an episode that
has ended raises `EpisodeEndedError` (gymnasium's `ResetNeeded`), so a loop that forgets to reset
fails at once instead of running forever on reward 0. This module is part of the gymnasium
adapter layer and has no state.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from alignadv.errors import EnvUsageError

ACTION = "[steering, throttle_brake] in [-1, 1]"


class EpisodeEndedError(EnvUsageError, gym.error.ResetNeeded):
    """`step()` was called on an episode that has terminated or been truncated (reset it first)."""


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    if isinstance(value, list | tuple):
        return f"a {type(value).__name__} of {len(value)} item(s)"
    return f"a {type(value).__name__}"


def check_actions(actions: Any, shape: tuple[int, ...]) -> NDArray[np.float32]:
    """`actions` as float32 of exactly `shape` ((2,) or (B, 2)), numeric and finite; else EnvUsageError."""
    want = f"a float array of shape {shape} ({ACTION})"
    if isinstance(actions, str | bytes | Mapping | set) or actions is None:
        raise EnvUsageError(f"action must be {want}, got {_describe(actions)}")
    try:
        arr = np.asarray(actions)
    except (TypeError, ValueError):
        raise EnvUsageError(f"action must be {want}, got {_describe(actions)} that is not an array") from None
    if arr.dtype.kind not in "biuf":
        raise EnvUsageError(f"action must be {want}, got {_describe(arr)}")
    if arr.shape != shape:
        raise EnvUsageError(f"action must be {want}, got shape {arr.shape}")
    out = arr.astype(np.float32)
    if not np.all(np.isfinite(out)):
        raise EnvUsageError(f"action must be finite ({ACTION}), got {np.count_nonzero(~np.isfinite(out))} NaN/inf")
    return out


def check_options(options: Any, allowed: Sequence[str]) -> dict[str, Any]:
    """`reset(options=...)` as a dict with only `allowed` keys (None: {}); else EnvUsageError."""
    if options is None:
        return {}
    keys = ", ".join(allowed)
    if not isinstance(options, Mapping):
        raise EnvUsageError(f"options must be None or a dict with keys {keys}, got {_describe(options)}")
    unknown = sorted(str(k) for k in options if k not in allowed)
    if unknown:
        hint = "; the scenario option is 'scenario_id' in both envs" if "scenario_ids" in unknown else ""
        raise EnvUsageError(f"unknown reset option(s) {', '.join(unknown)} (known: {keys}{hint})")
    return dict(options)


def check_scenario_id(value: Any, known: Collection[str]) -> str:
    """`options["scenario_id"]`: one of the env's scenario ids."""
    if not isinstance(value, str) or value not in known:
        shown = repr(value) if isinstance(value, str) else _describe(value)
        raise EnvUsageError(f"options['scenario_id'] {shown[:80]} is not one of this env's {len(known)} scenario ids")
    return value


def check_mask(mask: Any, num_envs: int) -> NDArray[np.bool_]:
    """`options["reset_mask"]`: a bool array of shape (B,)."""
    arr = np.asarray(mask) if isinstance(mask, np.ndarray | list | tuple) else None
    if arr is None or arr.dtype != np.bool_ or arr.shape != (num_envs,):
        got = _describe(mask) if arr is None else _describe(arr)
        raise EnvUsageError(f"options['reset_mask'] must be a bool array of shape ({num_envs},), got {got}")
    return arr.copy()


def check_ids(ids: Any, count: int, known: Collection[str]) -> list[str]:
    """Vector `options["scenario_id"]`: one known id for all `count` resetting sub-environments, or a
    list of `count` known ids (one each)."""
    if isinstance(ids, str):
        ids = [ids] * count
    if isinstance(ids, bytes) or not isinstance(ids, Sequence | np.ndarray):
        raise EnvUsageError(
            f"options['scenario_id'] must be a scenario id or a list of {count} id(s), got {_describe(ids)}"
        )
    out = list(ids)
    if len(out) != count:
        raise EnvUsageError(f"options['scenario_id'] has {len(out)} id(s) for {count} resetting sub-environment(s)")
    unknown = [i for i in out if not isinstance(i, str) or i not in known]
    if unknown:
        raise EnvUsageError(f"options['scenario_id']: {str(unknown[0])[:80]!r} is not one of this env's scenario ids")
    return out
