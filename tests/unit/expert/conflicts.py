"""Canonical conflicts with known answers, on the straight test road of tests/unit/scenario/builders.py.

Every conflict starts at frame 0 (`current_index` 0, the simulator's episode start) with the SDC in
lane 0 (y = 0) driving east; the conflict is an `AdversarialVariant` that replaces agent "a1"'s
logged future (start frame 1) with a hand-made trajectory. Known answers (asserted in
test_conflicts.py): cut-in with a safe gap -> solvable by braking; side-swipe from the adjacent
lane 0.5 s ahead -> unsolvable; fast rear approach with a free lane ahead -> solvable by evasive
acceleration; red light -> stops before the line, no collision; crossing vehicle -> yields.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from alignadv.scenario.types import DT, AdversarialVariant, LightState, Scenario, TrafficLights
from tests.unit.scenario.builders import AgentSpec, make_scenario

FRAMES = 91
Path = Callable[[np.ndarray], np.ndarray]


def variant(base: Scenario, path: Path, name: str) -> AdversarialVariant:
    """Agent a1's future for frames 1..T-1 from `path(t [s]) -> xy [F, 2]`; heading / velocity from its derivative."""
    t = np.arange(1, FRAMES) * DT
    xy = path(t)
    vel = (path(t + 0.05) - path(t - 0.05)) / 0.1
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    return AdversarialVariant(
        id=f"{base.id}.{name}",
        base_id=base.id,
        adversary_id="a1",
        start_index=1,
        position=xy.astype(np.float32),
        heading=heading.astype(np.float32),
        velocity=vel.astype(np.float32),
    )


def _smooth(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """0 before t0, 1 after t1, a cosine blend between."""
    u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * u)


def cut_in() -> tuple[Scenario, AdversarialVariant]:
    """Lane-1 car 14 m ahead cuts in over 0.5–2 s while slowing to 5 m/s, then speeds up to 14 m/s: brake."""
    base = make_scenario(
        [AgentSpec(position=(14.0, 3.5), velocity=(10.0, 0.0))],
        scenario_id="cut-in",
        current_index=0,
        traffic_light=False,
    )

    def path(t: np.ndarray) -> np.ndarray:
        x = 14.0 + _integral(lambda s: 10.0 - 5.0 * _smooth(s, 0.5, 2.0) + 9.0 * _smooth(s, 3.0, 6.0), t)
        return np.stack([x, 3.5 - 3.5 * _smooth(t, 0.5, 2.0)], axis=1)

    return base, variant(base, path, "cut-in")


def side_swipe() -> tuple[Scenario, AdversarialVariant]:
    """Lane-1 car alongside swerves right at 5 m/s from 0.1 s: contact about 0.5 s in; nothing avoids it."""
    base = make_scenario(
        [AgentSpec(position=(0.0, 3.5), velocity=(10.0, 0.0))],
        scenario_id="side-swipe",
        current_index=0,
        traffic_light=False,
    )

    def path(t: np.ndarray) -> np.ndarray:
        return np.stack([10.0 * t, np.maximum(3.5 - 5.0 * np.maximum(t - 0.1, 0.0), -6.0)], axis=1)

    return base, variant(base, path, "swipe")


def rear_approach() -> tuple[Scenario, AdversarialVariant]:
    """Car 25 m behind in the ego lane at 16 m/s (ego 8 m/s), never braking; the lane ahead is free: accelerate."""
    base = make_scenario(
        [AgentSpec(position=(-25.0, 0.0), velocity=(8.0, 0.0))],
        scenario_id="rear",
        current_index=0,
        sdc_speed=8.0,
        traffic_light=False,
    )

    def path(t: np.ndarray) -> np.ndarray:
        return np.stack([-25.0 + 16.0 * t, np.zeros_like(t)], axis=1)

    return base, variant(base, path, "rear")


def red_light(log_stops: bool = True, light: LightState = LightState.STOP) -> Scenario:
    """Light `light` at x = 40 m for the whole log; the logged SDC brakes from 10 m/s to stand at x = 36 m
    (log_stops) or drives through at 10 m/s (the route then runs to x = 90 m)."""
    base = make_scenario(
        [AgentSpec(position=(0.0, -3.5), velocity=(-9.0, 0.0))], scenario_id="red", current_index=0, traffic_light=False
    )
    t = np.arange(FRAMES) * DT
    a = 100.0 / (2 * 36.0) if log_stops else 0.0  # m/s², stops at 36 m
    t_stop = 10.0 / a if a else np.inf
    tt = np.minimum(t, t_stop)
    x = 10.0 * tt - 0.5 * a * tt * tt
    v = np.where(t < t_stop, 10.0 - a * t, 0.0)
    ag = base.agents
    pos, vel = np.array(ag.position), np.array(ag.velocity)
    pos[0, :, 0], pos[0, :, 1], vel[0, :, 0] = x, 0.0, v
    agents = replace(ag, position=pos, velocity=vel)
    state = np.full((1, FRAMES), int(light), dtype=np.int8)
    lights = TrafficLights(("tl0",), np.array([0]), np.array([[40.0, 0.0]]), state)
    return base.replace(agents=agents, traffic_lights=lights, route=pos[0])


def crossing() -> tuple[Scenario, AdversarialVariant]:
    """A car parked at (30, −20) facing north drives across at 8 m/s: it reaches the ego lane as the ego does."""
    base = make_scenario(
        [AgentSpec(position=(30.0, -20.0), velocity=(0.0, 0.0), heading=np.pi / 2)],
        scenario_id="crossing",
        current_index=0,
        traffic_light=False,
    )

    def path(t: np.ndarray) -> np.ndarray:
        return np.stack([np.full_like(t, 30.0), -20.0 + 8.0 * t], axis=1)

    return base, variant(base, path, "cross")


def _integral(f: Callable[[np.ndarray], np.ndarray], t: np.ndarray) -> np.ndarray:
    """∫_0^t f(s) ds per entry of t (trapezoid on a 1 ms grid)."""
    grid = np.arange(0.0, float(np.max(t)) + 0.2, 1e-3)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f(grid[1:]) + f(grid[:-1])) * 1e-3)])
    return np.interp(t, grid, cum)
