"""The one state transition: how every `SimState` field follows from what a step produced.

`RULES` names, once, the rule of each field; `step_state` applies them for one step of B environments
(`core.step`) and `fold_states` for W steps of B environments at once (`decoupled.rollout`), so the two
rollouts cannot drift apart. A step's values come as a dict keyed by field name (`core.Outcome.values`):

- "last":  the value after the row's last active step (pose, speed, route, presence, ...);
- "any":   sticky episode flags, OR-ed over active steps;
- "sum":   float sums of per-step values (reward, cost), accumulated step by step in float32;
- "count": int counters of per-step booleans (steps on a line);
- "min":   the minimum over active steps (TTC);
- "prev":  the heading before the row's last active step (the yaw-rate reference);
- "ended": done = done ∨ a terminating / truncating active step;
- "steps": the number of active steps;
- "trace": the optional per-frame pose record;
- "static": unchanged during an episode.

A row is active at a step while it was not done before it; rows that are done do not change. This module
computes no simulation logic of its own.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.state import SimState

F32 = np.float32

RULES: dict[str, str] = {
    "row": "static",
    "t": "last",
    "ego_xy": "last",
    "heading": "last",
    "speed": "last",
    "velocity": "last",
    "chassis": "last",
    "steering": "last",
    "throttle": "last",
    "prev_heading": "prev",
    "route_long": "last",
    "route_lat": "last",
    "rc_raw": "last",
    "rc": "last",
    "present": "last",
    "eligible": "static",
    "done": "ended",
    "terminated": "any",
    "truncated": "any",
    "crash_vehicle": "any",
    "crash_human": "any",
    "crash_object": "any",
    "out_of_road": "any",
    "success": "any",
    "on_line_steps": "count",
    "reward_sum": "sum",
    "cost_sum": "sum",
    "min_ttc": "min",
    "steps": "steps",
    "trace": "trace",
    "identity_rows": "static",
}
"""The rule of every SimState field (module docstring); a test holds it complete."""

Values = dict[str, NDArray[Any]]


def _rows_mask(active: NDArray[np.bool_], ndim: int) -> NDArray[np.bool_]:
    return active.reshape(-1, *([1] * (ndim - 1)))


def step_state(state: SimState, values: Values) -> SimState:
    """The state after one step; `values[name]` [B, ...] per field of a per-step rule (module docstring)."""
    active = ~state.done
    everyone = bool(active.all())
    out: dict[str, Any] = {}
    for name, rule in RULES.items():
        old = getattr(state, name)
        if rule == "static":
            out[name] = old
        elif rule == "last":
            new = values[name]
            out[name] = new if everyone else np.where(_rows_mask(active, new.ndim), new, old)
        elif rule == "prev":
            out[name] = state.heading if everyone else np.where(active, state.heading, old)
        elif rule == "any":
            out[name] = old | (active & values[name])
        elif rule == "sum":
            out[name] = old + np.where(active, values[name], 0.0).astype(F32)
        elif rule == "count":
            out[name] = old + (active & values[name])
        elif rule == "min":
            out[name] = np.where(active, np.minimum(old, values[name]), old).astype(F32)
        elif rule == "ended":
            out[name] = old | (active & (values["terminated"] | values["truncated"]))
        elif rule == "steps":
            out[name] = old + active
        elif rule == "trace":
            out[name] = _trace(old, values, np.flatnonzero(active), np.flatnonzero(active))
        else:  # pragma: no cover - RULES is checked complete by the tests
            raise AssertionError(rule)
    return SimState(**out)


def fold_states(state: SimState, values: Values, w: int) -> SimState:
    """The state after W steps of its B environments; `values[name]` [W·B, ...] step-major (step k = rows
    k·B ... k·B + B − 1). A row advances through its steps until its first terminating / truncating one."""
    b = len(state.row)
    ends = (values["terminated"] | values["truncated"]).reshape(w, b)
    ended_before = np.logical_or.accumulate(np.concatenate([state.done[None], ends[:-1]]), axis=0)
    active = ~ended_before  # [W, B], a prefix of steps per row
    n_act = active.sum(axis=0)
    moved = n_act > 0
    k_last = np.maximum(n_act - 1, 0)
    cols = np.arange(b)

    def at_last(v: NDArray[Any], old: NDArray[Any]) -> NDArray[Any]:
        x = v.reshape(w, b, *v.shape[1:])[k_last, cols]
        return np.where(_rows_mask(moved, x.ndim), x, old)

    def any_active(flag: NDArray[np.bool_]) -> NDArray[np.bool_]:
        return np.asarray((active & flag.reshape(w, b)).any(axis=0))

    out: dict[str, Any] = {}
    for name, rule in RULES.items():
        old = getattr(state, name)
        if rule == "static":
            out[name] = old
        elif rule == "last":
            out[name] = at_last(values[name], old)
        elif rule == "prev":
            heading = values["heading"].reshape(w, b)
            prev = np.where(k_last == 0, state.heading, heading[np.maximum(k_last - 1, 0), cols])
            out[name] = np.where(moved, prev, old).astype(F32)
        elif rule == "any":
            out[name] = old | any_active(values[name])
        elif rule == "sum":
            steps = np.where(active, values[name].reshape(w, b), 0.0).astype(F32)
            out[name] = np.add.accumulate(np.concatenate([old[None], steps]), axis=0, dtype=F32)[-1]
        elif rule == "count":
            out[name] = (old + (active & values[name].reshape(w, b)).sum(axis=0)).astype(old.dtype)
        elif rule == "min":
            out[name] = np.minimum(old, np.where(active, values[name].reshape(w, b), np.inf).min(axis=0)).astype(F32)
        elif rule == "ended":
            out[name] = old | any_active(ends.reshape(-1))
        elif rule == "steps":
            out[name] = (old + n_act).astype(old.dtype)
        elif rule == "trace":
            kk, bb = np.nonzero(active)
            out[name] = _trace(old, values, kk * b + bb, bb)
        else:  # pragma: no cover - RULES is checked complete by the tests
            raise AssertionError(rule)
    return SimState(**out)


def _trace(
    trace: NDArray[np.float32] | None, values: Values, steps: NDArray[np.intp], rows: NDArray[np.intp]
) -> NDArray[np.float32] | None:
    """The trace with (x, y, heading) of the value rows `steps` written at their frames for state rows `rows`."""
    if trace is None:
        return None
    trace = trace.copy()
    pose = np.concatenate([values["ego_xy"][steps], values["heading"][steps, None]], axis=1)
    trace[rows, values["t"][steps]] = pose
    return trace


def check_rules() -> None:
    """Raise if a SimState field has no rule or a rule names no field (run by the tests)."""
    names = {f.name for f in fields(SimState)}
    missing, extra = names - RULES.keys(), RULES.keys() - names
    if missing or extra:
        raise AssertionError(f"transition.RULES out of date: missing {sorted(missing)}, unknown {sorted(extra)}")
