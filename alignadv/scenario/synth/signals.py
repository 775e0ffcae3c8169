"""Fixed-time traffic-signal plans: per-frame light states of every signal head.

Signal groups take turns: green, yellow (`CAUTION`), then an all-red clearance interval before the
next group's green (a common two-phase plan with permissive left turns; the left turners yield in
the conflict zones, `traffic.py`). Pedestrians walk only while their group is green with at least
`WALK_MIN_REMAINING_S` left. Pure functions of time; never random (the family draws the plan).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.network import SignalHead, SignalPlan
from alignadv.scenario.types import LightState

WALK_MIN_REMAINING_S: float = 6.0
"""Seconds of green a pedestrian needs left to start crossing (a ~12 m crosswalk at 1.3 m/s, halved:
the flashing-don't-walk interval covers the rest)."""


def group_phase(
    plan: SignalPlan, times: NDArray[np.float64]
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Active group, phase (0 green, 1 yellow, 2 all-red) and seconds left in that phase, each [T]."""
    green = np.asarray(plan.green_s, dtype=np.float64)
    block = green + plan.yellow_s + plan.all_red_s  # [G] seconds per group
    starts = np.concatenate([[0.0], np.cumsum(block)])
    tau = (np.asarray(times, dtype=np.float64) + plan.offset_s) % starts[-1]
    group = np.clip(np.searchsorted(starts, tau, side="right") - 1, 0, len(green) - 1)
    local = tau - starts[group]
    phase = np.where(local < green[group], 0, np.where(local < green[group] + plan.yellow_s, 1, 2))
    ends = np.where(phase == 0, green[group], np.where(phase == 1, green[group] + plan.yellow_s, block[group]))
    return group, phase, ends - local


def head_states(
    plan: SignalPlan | None, heads: list[SignalHead], times: NDArray[np.float64]
) -> tuple[NDArray[np.int8], NDArray[np.float64]]:
    """Light states int8[S, T] (LightState codes) and seconds of green left float64[S, T] (0 unless GO)."""
    num, frames = len(heads), len(times)
    if plan is None or num == 0:
        return np.zeros((num, frames), dtype=np.int8), np.zeros((num, frames))
    group, phase, left = group_phase(plan, times)
    mine = np.array([h.group for h in heads])[:, None] == group[None, :]  # [S, T]
    state = np.full((num, frames), int(LightState.STOP), dtype=np.int8)
    state[mine & (phase[None] == 0)] = int(LightState.GO)
    state[mine & (phase[None] == 1)] = int(LightState.CAUTION)
    green_left = np.where(mine & (phase[None] == 0), left[None], 0.0)
    return state, green_left
