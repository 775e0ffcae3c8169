"""The simulator: `reset` and a pure, batched `step` over B environments at 10 Hz.

One step (ScenarioEnv semantics, METADRIVE_SCENARIOENV.md): the ego moves for dt under its action
(or, in replay, is set to its logged pose), then the world is evaluated at the next log frame
t + 1: background agents are shown at their logged state of frame t + 1 (valid masks respected,
MetaDrive's spawn filter for log vehicles near the ego, noise objects left out); the ego box is
tested against every present agent (crash_vehicle for VEHICLE, crash_human for PEDESTRIAN and
CYCLIST, crash_object for OTHER) and against continuous lines / road edges; the ego is localised on
its reference line (route completion, lateral offset); success, out-of-road and crash decide
termination by the config flags; reaching the last logged frame truncates. Reward and cost are
ScenarioEnv's (reward.py). Rows that are already done do not change and report zeros.

There is no observation here (the observation-free fast path is the only path); observations are
a separate function of (batch, state). `step` allocates new arrays and never mutates its inputs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.batch import AgentFrame, ScenarioBatch, agents_at
from alignadv.sim.config import SimConfig, replay_config
from alignadv.sim.contact_response import respond
from alignadv.sim.contacts import (
    AgentContacts,
    Contacts,
    Ego,
    agent_contacts,
    contacts,
    ego_half_extent,
    eligible_agents,
    presence,
)
from alignadv.sim.dynamics import EgoMotion, advance, spawn
from alignadv.sim.reward import step_cost, step_reward
from alignadv.sim.route import Localization, localize
from alignadv.sim.state import SimState, StepInfo
from alignadv.sim.transition import Values, step_state

F32 = np.float32
Policy = Callable[[SimState], NDArray[np.floating]]


def reset(
    batch: ScenarioBatch,
    config: SimConfig | None = None,
    rows: NDArray[np.integer] | None = None,
    *,
    record_trace: bool = False,
) -> SimState:
    """Initial state: environment b plays batch row `rows[b]` (default: every row once), ego at its start frame."""
    config = config or SimConfig()
    identity = rows is None
    row_idx: NDArray[np.int32] = np.asarray(np.arange(batch.size) if rows is None else rows, dtype=np.int32)
    b = len(row_idx)
    t0 = batch.start[row_idx]
    xy = batch.ego_position[row_idx, t0]
    heading = batch.ego_heading[row_idx, t0]
    speed, velocity, chassis = spawn(xy, heading, batch.ego_velocity[row_idx, t0], config)
    cs = np.stack([np.cos(heading), np.sin(heading)], axis=-1).astype(F32)
    loc = localize(batch.route, xy, row_idx)
    eligible = eligible_agents(batch, row_idx, config)
    frame = agents_at(batch, row_idx, t0)
    ego = Ego(xy, cs, ego_half_extent(batch, row_idx, config), speed, velocity)
    present = presence(frame, np.zeros_like(eligible), eligible, ego, config, *offsets(frame, xy))
    trace = None
    if record_trace:
        trace = np.full((b, batch.agent_valid.shape[1], 3), np.nan, dtype=F32)
        trace[np.arange(b), t0] = np.concatenate([xy, heading[:, None]], axis=1)
    zeros_b, false_b = np.zeros(b, dtype=F32), np.zeros(b, dtype=bool)
    return SimState(
        row=row_idx,
        t=t0.astype(np.int32),
        ego_xy=xy.astype(F32),
        heading=heading.astype(F32),
        speed=speed,
        velocity=velocity,
        chassis=chassis,
        steering=zeros_b,
        throttle=zeros_b,
        prev_heading=heading.astype(F32),
        route_long=loc.long,
        route_lat=loc.lat,
        rc_raw=loc.rc_raw,
        rc=loc.rc,
        present=present,
        eligible=eligible,
        done=false_b,
        terminated=false_b,
        truncated=false_b,
        crash_vehicle=false_b,
        crash_human=false_b,
        crash_object=false_b,
        out_of_road=false_b,
        success=false_b,
        on_line_steps=np.zeros(b, np.int32),
        reward_sum=zeros_b,
        cost_sum=zeros_b,
        min_ttc=np.full(b, np.inf, dtype=F32),
        steps=np.zeros(b, np.int32),
        trace=trace,
        identity_rows=identity or bool(b == batch.size and np.array_equal(row_idx, np.arange(b))),
    )


def step(
    batch: ScenarioBatch, state: SimState, action: NDArray[np.floating], config: SimConfig | None = None
) -> tuple[SimState, StepInfo]:
    """Advance every environment by one 0.1 s step under `action` float[B, 2] = [steering, throttle_brake]."""
    config = config or SimConfig()
    return _advance(batch, state, advance(state, action, config), config)


def replay_step(batch: ScenarioBatch, state: SimState, config: SimConfig | None = None) -> tuple[SimState, StepInfo]:
    """Advance with the ego set to its logged pose at t + 1 (ReplayEgoCarPolicy; the action counts as 0).

    Where the SDC is not valid at t + 1 its latest valid pose is held (`ScenarioBatch.ego_fill`).
    Use with `replay_config(config)`, as ScenarioEnv turns its spawn filter off for a replayed ego.
    """
    config = config or replay_config(SimConfig())
    rows = state.row
    frame = batch.ego_fill[rows, np.minimum(state.t + 1, batch.last_frame[rows])]
    xy = batch.ego_position[rows, frame]
    heading = batch.ego_heading[rows, frame]
    velocity = batch.ego_velocity[rows, frame]
    speed = np.hypot(velocity[:, 0], velocity[:, 1]).astype(F32)
    chassis = spawn(xy, heading, velocity, config)[2]
    motion = EgoMotion(xy, heading, speed, velocity.astype(F32), chassis, np.zeros((len(rows), 2), F32))
    return _advance(batch, state, motion, config)


def _events(
    batch: ScenarioBatch,
    rows: NDArray[np.int32],
    loc: Localization,
    c: Contacts,
    t1: NDArray[np.int32],
    config: SimConfig,
) -> dict[str, NDArray[np.bool_]]:
    """Success, out-of-road and the termination / truncation verdicts of this step."""
    success = (loc.rc_raw > config.success_route_completion) | (batch.route.length[rows] < config.min_route_length)
    oor_lat = np.abs(loc.lat) > config.max_lateral_dist
    if config.out_of_road_on_road_edge:
        oor_lat = oor_lat | c.on_edge
    oor = oor_lat | (loc.rc_raw < config.min_route_completion)
    terminated = (
        (success & config.success_done)
        | (oor & config.out_of_road_done)
        | (c.crash_vehicle & config.crash_vehicle_done)
        | (c.crash_object & config.crash_object_done)
        | (c.crash_human & config.crash_human_done)
    )
    truncated = (t1 >= batch.last_frame[rows]) & ~terminated & config.truncate_at_log_end
    return {"success": success, "oor_lat": oor_lat, "oor": oor, "terminated": terminated, "truncated": truncated}


@dataclass(frozen=True)
class Outcome:
    """Everything evaluated at t + 1 for one step of B environments (before masking rows already done)."""

    t1: NDArray[np.int32]
    motion: EgoMotion
    present: NDArray[np.bool_]
    contacts: Contacts
    loc: Localization
    events: dict[str, NDArray[np.bool_]]
    on_line: NDArray[np.bool_]
    terms: dict[str, NDArray[np.float32]]
    cost: NDArray[np.float32]

    def values(self) -> Values:
        """The step's per-field values for `transition` (reward and cost unmasked)."""
        m, c, ev, loc = self.motion, self.contacts, self.events, self.loc
        return {
            "t": self.t1, "ego_xy": m.xy, "heading": m.heading, "speed": m.speed, "velocity": m.velocity,
            "chassis": m.chassis, "steering": m.action[:, 0], "throttle": m.action[:, 1],
            "route_long": loc.long, "route_lat": loc.lat, "rc_raw": loc.rc_raw, "rc": loc.rc, "present": self.present,
            "terminated": ev["terminated"], "truncated": ev["truncated"], "crash_vehicle": c.crash_vehicle,
            "crash_human": c.crash_human, "crash_object": c.crash_object, "out_of_road": ev["oor"],
            "success": ev["success"], "on_line_steps": self.on_line, "reward_sum": self.terms["total"],
            "cost_sum": self.cost, "min_ttc": c.ttc,
        }  # fmt: skip


def _evaluate(batch: ScenarioBatch, state: SimState, motion: EgoMotion, config: SimConfig) -> Outcome:
    """The world at t + 1 around the moved ego: contacts, route, events, reward."""
    rows, last = state.row, batch.last_frame[state.row]
    t1 = np.minimum(state.t + 1, last).astype(np.int32)
    ego = moved_ego(batch, rows, motion, config)
    frame = agents_at(batch, rows, t1, state.identity_rows)
    d = offsets(frame, motion.xy)
    present = presence(frame, state.present, state.eligible, ego, config, *d) & (state.t + 1 <= last)[:, None]
    agents = agent_contacts(frame, present, ego, config, *d)
    if config.contact_response and len(agents.vehicle_hits):  # the pushed ego: its box and route position move
        motion = respond(frame, ego, motion, d, config, agents.vehicle_hits)
        ego = moved_ego(batch, rows, motion, config)  # (d is not used again: the agent contacts are known)
    loc = localize(batch.route, motion.xy, rows)
    return outcome(batch, rows, t1, motion, frame, present, ego, d, loc, state.route_long, config, agents)


def moved_ego(batch: ScenarioBatch, rows: NDArray[np.int32], motion: EgoMotion, config: SimConfig) -> Ego:
    """The ego box of `motion` (pose, speed, velocity [B]) on batch rows `rows`."""
    cs = np.stack([np.cos(motion.heading), np.sin(motion.heading)], axis=-1).astype(F32)
    return Ego(motion.xy, cs, ego_half_extent(batch, rows, config), motion.speed, motion.velocity)


def offsets(frame: AgentFrame, xy: NDArray[np.float32]) -> tuple[NDArray, NDArray, NDArray]:
    """(dx, dy, d2) [B, N]: agent centres minus the ego centre xy [B, 2] (m) and the squared distance."""
    dx, dy = frame.x - xy[:, None, 0], frame.y - xy[:, None, 1]
    return dx, dy, dx * dx + dy * dy


def outcome(
    batch: ScenarioBatch,
    rows: NDArray[np.int32],
    t1: NDArray[np.int32],
    motion: EgoMotion,
    frame: AgentFrame,
    present: NDArray[np.bool_],
    ego: Ego,
    d: tuple[NDArray, NDArray, NDArray],
    loc: Localization,
    long_prev: NDArray[np.float32],
    config: SimConfig,
    agents: AgentContacts | None = None,
) -> Outcome:
    """Contacts, events, reward and cost of the moved ego among the `present` agents of `frame` (any rows, any
    frames: `sim.decoupled` evaluates many steps of many environments in one call). `agents`: the agent contacts
    found before the contact response pushed the ego out (their crashes count); computed here if None."""
    c = contacts(batch, rows, frame, present, ego, config, *d, agents=agents)
    ev = _events(batch, rows, loc, c, t1, config)
    on_line = (c.on_white | c.on_yellow) & config.on_lane_line_check
    terms = step_reward(
        long_now=loc.long,
        long_prev=long_prev,
        lat=loc.lat,
        heading=motion.heading,
        ref_heading=loc.ref_heading,
        speed=motion.speed,
        steering=motion.action[:, 0],
        crash_vehicle=c.crash_vehicle,
        crash_object=c.crash_object,
        crash_human=c.crash_human,
        on_line=on_line,
        success=ev["success"],
        out_of_road_lateral=ev["oor_lat"],
        cfg=config,
    )
    cost = step_cost(c.crash_vehicle, c.crash_object, c.crash_human, ev["oor_lat"], config)
    return Outcome(t1, motion, present, c, loc, ev, on_line, terms, cost)


def _keep(active: NDArray[np.bool_] | None, new: NDArray, old: NDArray) -> NDArray:
    """`new` on active rows, `old` on rows that were already done (active None: every row is active)."""
    if active is None:
        return new
    return np.where(active.reshape(-1, *([1] * (new.ndim - 1))), new, old)


def _step_info(state: SimState, o: Outcome, reward: NDArray[np.float32], cost: NDArray[np.float32]) -> StepInfo:
    active = ~state.done
    keep = None if active.all() else active
    c, ev, loc = o.contacts, o.events, o.loc
    return StepInfo(
        reward=reward,
        cost=cost,
        reward_terms=o.terms if keep is None else {k: np.where(active, v, 0.0).astype(F32) for k, v in o.terms.items()},
        terminated=active & ev["terminated"],
        truncated=active & ev["truncated"],
        active=active,
        crash_vehicle=active & c.crash_vehicle,
        crash_human=active & c.crash_human,
        crash_object=active & c.crash_object,
        crash=active & (c.crash_vehicle | c.crash_human | c.crash_object),
        collided_agent=np.where(active, c.collided, -1).astype(np.int32),
        on_white_line=active & c.on_white,
        on_yellow_line=active & c.on_yellow,
        out_of_road_lateral=active & ev["oor_lat"],
        out_of_road=active & ev["oor"],
        success=active & ev["success"],
        rc_raw=_keep(keep, loc.rc_raw, state.rc_raw),
        rc=_keep(keep, loc.rc, state.rc),
        lateral=_keep(keep, loc.lat, state.route_lat),
        ttc=np.where(active, c.ttc, np.inf).astype(F32),
    )


def _advance(batch: ScenarioBatch, state: SimState, motion: EgoMotion, config: SimConfig) -> tuple[SimState, StepInfo]:
    """Evaluate the world at t + 1 around the moved ego, then build the next state (`transition.step_state`)."""
    o = _evaluate(batch, state, motion, config)
    active = ~state.done
    reward = np.where(active, o.terms["total"], 0.0).astype(F32)
    cost = np.where(active, o.cost, 0.0).astype(F32)
    values = o.values()
    values["reward_sum"], values["cost_sum"] = reward, cost
    return step_state(state, values), _step_info(state, o, reward, cost)


def reset_rows(
    batch: ScenarioBatch,
    state: SimState,
    mask: NDArray[np.bool_],
    rows: NDArray[np.integer] | None = None,
    config: SimConfig | None = None,
) -> SimState:
    """Autoreset: environments where `mask` start a new episode on batch row `rows[b]` (default: their current row)."""
    mask = np.asarray(mask, dtype=bool)
    target = state.row.copy() if rows is None else np.asarray(rows, dtype=np.int32)
    idx = np.flatnonzero(mask)
    if not len(idx):
        return state
    fresh = reset(batch, config, rows=target[idx], record_trace=state.trace is not None)
    values: dict[str, Any] = {}
    for name in SimState.__dataclass_fields__:
        old, sub = getattr(state, name), getattr(fresh, name)
        if isinstance(old, np.ndarray):
            merged = old.copy()
            merged[idx] = sub
            values[name] = merged
    new_rows = values["row"]
    values["identity_rows"] = bool(state.identity_rows and np.array_equal(new_rows, np.arange(len(new_rows))))
    if len(new_rows) == batch.size and np.array_equal(new_rows, np.arange(batch.size)):
        values["identity_rows"] = True
    return SimState(**values)


def rollout(
    batch: ScenarioBatch,
    policy: Policy | None,
    config: SimConfig | None = None,
    *,
    state: SimState | None = None,
    max_steps: int | None = None,
    record_trace: bool = False,
    keep_infos: bool = False,
) -> tuple[SimState, list[StepInfo]]:
    """Run every environment until done (or `max_steps`); `policy(state) -> action [B, 2]`, None = replay the log.

    Returns the final state and, with keep_infos, the StepInfo of every step.
    """
    replay = policy is None
    config = config or (replay_config(SimConfig()) if replay else SimConfig())
    state = state if state is not None else reset(batch, config, record_trace=record_trace)
    infos: list[StepInfo] = []
    limit = int(batch.last_frame.max()) + 1 if max_steps is None else max_steps
    for _ in range(limit):
        if state.done.all():
            break
        state, info = replay_step(batch, state, config) if replay else step(batch, state, policy(state), config)  # type: ignore[misc]
        if keep_infos:
            infos.append(info)
    return state, infos
