"""A faster `rollout` for policies that do not look at the world's verdicts: the ego first, the world after.

Background agents follow their logs and never react to the ego, and a step's contacts, events and
reward only decide when an episode ends and what it scores. So for a policy that reads from the
state only the ego's own quantities (`EGO_FIELDS`: `row`, `t`, `ego_xy`, `heading`, `speed`,
`velocity`, `chassis`, `steering`, `throttle`, `prev_heading`, `route_long`, `route_lat`, `rc_raw`,
`rc`, `eligible`, `steps`) and not `present`, the episode flags or the sums — the policy is handed an
`EgoView` that raises on anything else, so the contract is checked, not assumed — the rollout splits
in two phases per chunk of W steps:

1. the ego alone: policy → `dynamics.advance` → `localize`, W times (the policy sees the state exactly as
   `core.rollout` shows it on every row that is still running; `present` stays at the chunk start
   value and the flags are not updated during the chunk);
2. the world, for all W × B (step, environment) pairs in one vectorised call of the simulator's own
   `core.outcome` (contacts, TTC, line contacts, events, reward, cost), after the agents' presence
   (the spawn filter, a recurrence over steps) is carried through the chunk; then the episode
   bookkeeping is folded over the W steps (a row stops at its first
   terminating / truncating step; float sums accumulate in the same order) by `transition.fold_states`,
   the same rules `core.step` applies one step at a time.

With the contact response on (`SimConfig.contact_response`), a vehicle contact must end the episode
(`crash_vehicle_done`, as solvability rollouts set it): phase 2 applies the response at the contact
step exactly as `core.step` does, and nothing after it is kept; otherwise `rollout` refuses to run.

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
from alignadv.sim.contact_response import respond
from alignadv.sim.contacts import VEHICLE, Ego, agent_contacts, in_spawn_box
from alignadv.sim.core import Policy, moved_ego, offsets, outcome, reset
from alignadv.sim.dynamics import EgoMotion, advance
from alignadv.sim.route import Localization, localize
from alignadv.sim.state import SimState
from alignadv.sim.transition import fold_states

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
    if config.contact_response and not config.crash_vehicle_done:
        raise ValueError(
            "decoupled.rollout: with contact_response the ego's motion after a vehicle contact depends on the world, "
            "which phase 1 cannot see; set crash_vehicle_done=True (the episode ends at the crash) or use core.rollout"
        )
    state = state if state is not None else reset(batch, config)
    limit = int(batch.last_frame.max()) + 1 if max_steps is None else max_steps
    taken = 0
    while taken < limit and not state.done.all():
        w = min(chunk, limit - taken)
        state = _chunk(batch, policy, state, w, config)
        taken += w
    return state


EGO_FIELDS = frozenset(
    {"row", "t", "ego_xy", "heading", "speed", "velocity", "chassis", "steering", "throttle", "prev_heading",
     "route_long", "route_lat", "rc_raw", "rc", "eligible", "steps", "batch_size", "identity_rows"}
)  # fmt: skip
"""What a policy may read of the state it is given in `rollout` (module docstring)."""


class EgoView:
    """A SimState seen through `EGO_FIELDS` only: reading anything else (presence, flags, sums) raises,
    so a policy that would read the world's verdicts mid-chunk fails loudly instead of acting on stale data."""

    __slots__ = ("_state",)

    def __init__(self, state: SimState) -> None:
        object.__setattr__(self, "_state", state)

    def __getattr__(self, name: str) -> Any:
        if name not in EGO_FIELDS:
            raise AttributeError(
                f"decoupled.rollout: a policy may read only the ego's own state ({', '.join(sorted(EGO_FIELDS))}); "
                f"{name!r} is not known mid-chunk — use core.rollout for this policy"
            )
        return getattr(self._state, name)

    @property
    def state(self) -> SimState:
        """The underlying state (for code that knows it needs only ego fields, e.g. `take_state`)."""
        return self._state


def _chunk(batch: ScenarioBatch, policy: Policy, state: SimState, w: int, config: SimConfig) -> SimState:
    """W steps of every environment: the ego alone (phase 1), then the world at once (phase 2)."""
    rows, last = state.row, batch.last_frame[state.row]
    view = state
    t_prev: list[NDArray[np.int32]] = []
    motions: list[EgoMotion] = []
    locs: list[Localization] = []
    for _ in range(w):
        m = advance(view, policy(EgoView(view)), config)  # type: ignore[arg-type]
        loc = localize(batch.route, m.xy, rows)
        t_prev.append(view.t)
        motions.append(m)
        locs.append(loc)
        view = replace(
            view,
            t=np.minimum(view.t + 1, last).astype(np.int32),
            ego_xy=m.xy,
            heading=m.heading,
            speed=m.speed,
            velocity=m.velocity,
            chassis=m.chassis,
            steering=m.action[:, 0],
            throttle=m.action[:, 1],
            prev_heading=view.heading,
            route_long=loc.long,
            route_lat=loc.lat,
            rc_raw=loc.rc_raw,
            rc=loc.rc,
            steps=view.steps + 1,
        )
    live = np.flatnonzero(~state.done)
    if len(live) == len(state.row):
        return _fold(batch, state, np.stack(t_prev), motions, locs, config)
    # rows done before the chunk do not change: evaluate the world for the others only
    sub = take_state(state, live)
    motion_sub = [EgoMotion(*(getattr(m, f.name)[live] for f in fields(EgoMotion))) for m in motions]
    loc_sub = [Localization(*(getattr(x, f)[live] for f in Localization.__dataclass_fields__)) for x in locs]
    new = _fold(batch, sub, np.stack(t_prev)[:, live], motion_sub, loc_sub, config)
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
    motions: list[EgoMotion],
    locs: list[Localization],
    config: SimConfig,
) -> SimState:
    """Phase 2: evaluate the W recorded ego steps [W, B] in one call and fold them into the next state."""
    w, b = t_prev.shape
    rows_w = np.tile(state.row, w)
    last_w = batch.last_frame[rows_w]
    t1 = np.minimum(t_prev.reshape(-1) + 1, last_w).astype(np.int32)
    motion = EgoMotion(*(np.concatenate([getattr(m, f.name) for m in motions]) for f in fields(EgoMotion)))
    loc = Localization(*(np.concatenate([getattr(x, f) for x in locs]) for f in Localization.__dataclass_fields__))
    ego = moved_ego(batch, rows_w, motion, config)
    frame = agents_at(batch, rows_w, t1)
    d = offsets(frame, motion.xy)
    present = _presence(frame, state, ego, config, d, (t_prev.reshape(-1) + 1 <= last_w), w)
    long_prev = np.concatenate([state.route_long, loc.long[:-b]]) if w > 1 else state.route_long
    agents = agent_contacts(frame, present, ego, config, *d)
    hit = agents.crash_vehicle
    if config.contact_response and len(agents.vehicle_hits):  # as core.step; a row that hits a vehicle ends there
        motion = respond(frame, ego, motion, d, config, agents.vehicle_hits)
        ego = moved_ego(batch, rows_w, motion, config)  # (d is not used again: the agent contacts are known)
        moved = localize(batch.route, motion.xy[hit], rows_w[hit])
        loc = Localization(*(_put(getattr(loc, f), hit, getattr(moved, f)) for f in Localization.__dataclass_fields__))
    o = outcome(batch, rows_w, t1, motion, frame, present, ego, d, loc, long_prev, config, agents)
    return fold_states(state, o.values(), w)


def _put(values: NDArray, mask: NDArray[np.bool_], part: NDArray) -> NDArray:
    out = values.copy()
    out[mask] = part
    return out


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
