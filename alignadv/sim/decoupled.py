"""A faster `rollout` for policies that do not look at the world's verdicts: the ego first, the world after.

Background agents follow their logs and never react to the ego, and a step's contacts, events and
reward only decide when an episode ends and what it scores. So for a policy that reads from the
state only the ego's own quantities (`row`, `t`, `ego_xy`, `heading`, `speed`, `steering`,
`throttle`, `prev_heading`, `route_long`, `route_lat`, `rc_raw`, `rc`, `eligible`, `steps`) and
not `present`, the episode flags or the sums, the rollout splits in two phases per chunk of W steps:

1. the ego alone: policy → `apply_action` → `localize`, W times (the policy sees the state exactly as
   `core.rollout` shows it on every row that is still running; `present` stays at the chunk start
   value and the flags are not updated during the chunk);
2. the world, for all W × B (step, environment) pairs in one vectorised call of the simulator's own
   `core.outcome` (contacts, TTC, line contacts, events, reward, cost), after the agents' presence
   (the spawn filter, a recurrence over steps) is carried through the chunk; then the episode
   bookkeeping of `core._next_state` is folded over the W steps (a row stops at its first
   terminating / truncating step; float sums accumulate in the same order).

The final state equals `core.rollout`'s field for field (tested on the rule expert, the search
expert's plans and random policies); a row that ends inside a chunk costs the rest of that chunk's
phase 1, and rows done before a chunk are left out of its phase 2. With the compiled expert this is
what makes solvability verdicts cheap: phase 1 has a handful of array calls per step, phase 2 a few
dozen per chunk instead of per step.
"""

from __future__ import annotations

from dataclasses import fields, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.batch import AgentFrame, ScenarioBatch, agents_at
from alignadv.sim.config import SimConfig
from alignadv.sim.contacts import VEHICLE, Ego, in_spawn_box
from alignadv.sim.core import Policy, _Outcome, moved_ego, offsets, outcome, reset
from alignadv.sim.dynamics import apply_action
from alignadv.sim.route import Localization, localize
from alignadv.sim.state import SimState

F32 = np.float32


def rollout(
    batch: ScenarioBatch,
    policy: Policy,
    config: SimConfig | None = None,
    *,
    state: SimState | None = None,
    max_steps: int | None = None,
    chunk: int = 16,
) -> SimState:
    """Run every environment until done (or `max_steps`) under `policy`; the final SimState (module docstring)."""
    config = config or SimConfig()
    state = state if state is not None else reset(batch, config)
    limit = int(batch.last_frame.max()) + 1 if max_steps is None else max_steps
    taken = 0
    while taken < limit and not state.done.all():
        w = min(chunk, limit - taken)
        state = _chunk(batch, policy, state, w, config)
        taken += w
    return state


def _chunk(batch: ScenarioBatch, policy: Policy, state: SimState, w: int, config: SimConfig) -> SimState:
    """W steps of every environment: the ego alone (phase 1), then the world at once (phase 2)."""
    rows, last = state.row, batch.last_frame[state.row]
    view = state
    t_prev: list[NDArray[np.int32]] = []
    xy: list[NDArray[np.float32]] = []
    heading: list[NDArray[np.float32]] = []
    speed: list[NDArray[np.float32]] = []
    act: list[NDArray[np.float32]] = []
    locs: list[Localization] = []
    for _ in range(w):
        new_xy, new_h, new_v, a = apply_action(
            view.ego_xy, view.heading, view.speed, policy(view), config.dt, config.vehicle
        )
        loc = localize(batch.route, new_xy, rows)
        t_prev.append(view.t)
        for seq, value in ((xy, new_xy), (heading, new_h), (speed, new_v), (act, a)):
            seq.append(value)
        locs.append(loc)
        view = replace(
            view,
            t=np.minimum(view.t + 1, last).astype(np.int32),
            ego_xy=new_xy,
            heading=new_h,
            speed=new_v,
            steering=a[:, 0],
            throttle=a[:, 1],
            prev_heading=view.heading,
            route_long=loc.long,
            route_lat=loc.lat,
            rc_raw=loc.rc_raw,
            rc=loc.rc,
            steps=view.steps + 1,
        )
    live = np.flatnonzero(~state.done)
    if len(live) == len(state.row):
        return _fold(batch, state, np.stack(t_prev), xy, heading, speed, act, locs, config)
    # rows done before the chunk do not change: evaluate the world for the others only
    sub = take_state(state, live)
    loc_sub = [Localization(*(getattr(x, f)[live] for f in Localization.__dataclass_fields__)) for x in locs]
    new = _fold(
        batch, sub, np.stack(t_prev)[:, live], [v[live] for v in xy], [v[live] for v in heading],
        [v[live] for v in speed], [v[live] for v in act], loc_sub, config,
    )  # fmt: skip
    merged: dict[str, Any] = {}
    for f in fields(SimState):
        old, part = getattr(state, f.name), getattr(new, f.name)
        if isinstance(old, np.ndarray):
            out = old.copy()
            out[live] = part
            merged[f.name] = out
        else:
            merged[f.name] = old
    return SimState(**merged)


def take_state(state: SimState, idx: NDArray[np.intp]) -> SimState:
    """The environments `idx` of `state` (every per-environment array gathered)."""
    values = {f.name: getattr(state, f.name) for f in fields(SimState)}
    for name, v in values.items():
        if isinstance(v, np.ndarray):
            values[name] = v[idx]
    values["identity_rows"] = False
    return SimState(**values)


def _fold(
    batch: ScenarioBatch,
    state: SimState,
    t_prev: NDArray[np.int32],
    xy: list[NDArray[np.float32]],
    heading: list[NDArray[np.float32]],
    speed: list[NDArray[np.float32]],
    act: list[NDArray[np.float32]],
    locs: list[Localization],
    config: SimConfig,
) -> SimState:
    """Phase 2: evaluate the W recorded ego steps [W, B] in one call and fold them into the next state."""
    w, b = t_prev.shape
    rows_w = np.tile(state.row, w)
    last_w = batch.last_frame[rows_w]
    t1 = np.minimum(t_prev.reshape(-1) + 1, last_w).astype(np.int32)
    pose = (np.concatenate(xy), np.concatenate(heading), np.concatenate(speed))
    a = np.concatenate(act)
    loc = Localization(*(np.concatenate([getattr(x, f) for x in locs]) for f in Localization.__dataclass_fields__))
    ego = moved_ego(batch, rows_w, pose, config)
    frame = agents_at(batch, rows_w, t1)
    d = offsets(frame, pose[0])
    present = _presence(frame, state, ego, config, d, (t_prev.reshape(-1) + 1 <= last_w), w)
    long_prev = np.concatenate([state.route_long, loc.long[:-b]]) if w > 1 else state.route_long
    o = outcome(batch, rows_w, t1, pose, a, frame, present, ego, d, loc, long_prev, config)
    return _next_state(state, o, w, b)


def _presence(
    frame: AgentFrame,
    state: SimState,
    ego: Ego,
    config: SimConfig,
    d: tuple[NDArray, NDArray, NDArray],
    alive: NDArray[np.bool_],
    w: int,
) -> NDArray[np.bool_]:
    """bool[W·B, N]: `contacts.presence` carried through the W steps.

    present_k = shown_k ∧ (present_{k−1} ∨ ¬blocked_k) ∧ (frame t + 1 exists), blocked = a VEHICLE inside
    the ego's spawn box (the recurrence `presence` computes one step at a time)."""
    shown = frame.valid & np.tile(state.eligible, (w, 1))
    alive = alive[:, None]
    if not config.filter_overlapping_car:
        return np.asarray(shown & alive)
    dx, dy, d2 = d
    blocked = (
        (d2 < config.spawn_forward**2 + config.spawn_side**2)
        & (frame.type == VEHICLE)
        & in_spawn_box(dx, dy, ego.cs[:, None, 0], ego.cs[:, None, 1], config)
    )
    b = len(state.row)
    out = np.empty_like(shown)
    prev = state.present
    for k in range(w):
        s = slice(k * b, (k + 1) * b)
        prev = shown[s] & (prev | ~blocked[s]) & alive[s]
        out[s] = prev
    return out


def _next_state(state: SimState, o: _Outcome, w: int, b: int) -> SimState:
    """`core._next_state` folded over W steps: each row advances through its steps until it is done."""
    ev, c = o.events, o.contacts
    ends = (ev["terminated"] | ev["truncated"]).reshape(w, b)
    ended_before = np.logical_or.accumulate(np.concatenate([state.done[None], ends[:-1]]), axis=0)
    active = ~ended_before  # [W, B], a prefix of steps per row
    n_act = active.sum(axis=0)
    moved = n_act > 0
    k_last = np.maximum(n_act - 1, 0)
    cols = np.arange(b)

    def at_last(values: NDArray, old: NDArray) -> NDArray:
        v = values.reshape(w, b, *values.shape[1:])[k_last, cols]
        return np.where(moved.reshape(-1, *([1] * (v.ndim - 1))), v, old)

    def any_active(flag: NDArray[np.bool_]) -> NDArray[np.bool_]:
        return np.asarray((active & flag.reshape(w, b)).any(axis=0))

    def accumulate(start: NDArray[np.float32], per_step: NDArray) -> NDArray[np.float32]:
        steps = np.where(active, per_step.reshape(w, b), 0.0).astype(F32)
        return np.add.accumulate(np.concatenate([start[None], steps]), axis=0, dtype=F32)[-1]

    heading_w = o.heading.reshape(w, b)
    prev_heading = np.where(k_last == 0, state.heading, heading_w[np.maximum(k_last - 1, 0), cols])
    trace = state.trace
    if trace is not None:
        trace = trace.copy()
        kk, bb = np.nonzero(active)
        i = kk * b + bb
        trace[bb, o.t1[i]] = np.concatenate([o.xy[i], o.heading[i, None]], axis=1)
    loc = o.loc
    ttc = np.where(active, c.ttc.reshape(w, b), np.inf).min(axis=0)
    return SimState(
        row=state.row,
        t=at_last(o.t1, state.t),
        ego_xy=at_last(o.xy, state.ego_xy),
        heading=at_last(o.heading, state.heading),
        speed=at_last(o.speed, state.speed),
        steering=at_last(o.act[:, 0], state.steering),
        throttle=at_last(o.act[:, 1], state.throttle),
        prev_heading=np.where(moved, prev_heading, state.prev_heading).astype(F32),
        route_long=at_last(loc.long, state.route_long),
        route_lat=at_last(loc.lat, state.route_lat),
        rc_raw=at_last(loc.rc_raw, state.rc_raw),
        rc=at_last(loc.rc, state.rc),
        present=at_last(o.present, state.present),
        eligible=state.eligible,
        done=state.done | any_active(ends.reshape(-1)),
        terminated=state.terminated | any_active(ev["terminated"]),
        truncated=state.truncated | any_active(ev["truncated"]),
        crash_vehicle=state.crash_vehicle | any_active(c.crash_vehicle),
        crash_human=state.crash_human | any_active(c.crash_human),
        crash_object=state.crash_object | any_active(c.crash_object),
        out_of_road=state.out_of_road | any_active(ev["oor"]),
        success=state.success | any_active(ev["success"]),
        on_line_steps=(state.on_line_steps + (active & o.on_line.reshape(w, b)).sum(axis=0)).astype(np.int32),
        reward_sum=accumulate(state.reward_sum, o.terms["total"]),
        cost_sum=accumulate(state.cost_sum, o.cost),
        min_ttc=np.minimum(state.min_ttc, ttc).astype(F32),
        steps=(state.steps + n_act).astype(np.int32),
        trace=trace,
        identity_rows=state.identity_rows,
    )
