"""Agent populations: box sizes and driver parameters per kind (car, truck, cyclist, pedestrian).

Sizes follow the boxes seen in WOMD / nuScenes (cars ~4.6 x 1.9 m, trucks and buses 7.5-12 x 2.5 m,
cyclists 1.8 x 0.7 m, pedestrians ~0.7 x 0.7 m); behaviour parameters are the IDM/MOBIL values of
Treiber & Kesting ("Traffic Flow Dynamics", 2013) with driver-to-driver spread. Only this module
draws per-agent random numbers (from the generator it is given); it must never simulate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.types import AgentType

CAR, TRUCK, CYCLIST, PEDESTRIAN = 0, 1, 2, 3
"""Agent kinds (internal; `KIND_TYPE` maps them to AgentType)."""

KIND_TYPE = np.array([AgentType.VEHICLE, AgentType.VEHICLE, AgentType.CYCLIST, AgentType.PEDESTRIAN], dtype=np.int8)

STOP_SIGN_WAIT_S: float = 1.0
"""Seconds a driver stands still (< 0.3 m/s) within 3 m of a stop line before its stop sign counts as
served (`conflicts.py`); a standing SDC start may hold longer (`sdc_population`)."""

SDC_SIZE: tuple[float, float, float] = (4.8, 2.0, 1.6)
"""Metres (length, width, height) of the self-driving car: a mid-size SUV (MetaDrive's default car is
4.5 x 1.85 m; the Waymo SDC box with sensors is 5.3 x 2.3 m)."""


@dataclass(frozen=True)
class Population:
    """M agents' kind, size and behaviour. All arrays [M].

    kind: int64 (CAR, TRUCK, ...); length, width, height: metres;
    v0_factor: desired speed / lane speed limit (dimensionless; cyclists, pedestrians: v0 in m/s);
    headway: IDM time gap T, s; s0: IDM jam distance, m; a: max acceleration, m/s^2;
    b: comfortable deceleration, m/s^2; curve: factor on the route's curve-speed cap;
    politeness: MOBIL p (dimensionless); stop_hold: seconds stood at a stop line before a stop sign
    counts as served.
    """

    kind: NDArray[np.int64]
    length: NDArray[np.float64]
    width: NDArray[np.float64]
    height: NDArray[np.float64]
    v0_factor: NDArray[np.float64]
    headway: NDArray[np.float64]
    s0: NDArray[np.float64]
    a: NDArray[np.float64]
    b: NDArray[np.float64]
    curve: NDArray[np.float64]
    politeness: NDArray[np.float64]
    stop_hold: NDArray[np.float64]


def _u(rng: np.random.Generator, lo: float, hi: float, n: int) -> NDArray[np.float64]:
    return rng.uniform(lo, hi, n)


def sample_population(rng: np.random.Generator, kind: NDArray[np.int64]) -> Population:
    """Sizes and parameters for agents of the given kinds (int[M])."""
    n = len(kind)
    car = dict(
        length=np.clip(rng.normal(4.6, 0.35, n), 3.8, 5.6),
        width=np.clip(rng.normal(1.88, 0.08, n), 1.65, 2.1),
        height=np.clip(rng.normal(1.55, 0.12, n), 1.35, 2.0),
        v0_factor=np.clip(rng.normal(1.0, 0.08, n), 0.8, 1.2),
        headway=np.clip(rng.lognormal(np.log(0.8), 0.35, n), 0.5, 2.5),
        s0=_u(rng, 1.5, 2.5, n),
        a=_u(rng, 1.0, 2.0, n),
        b=_u(rng, 0.8, 1.6, n),
        curve=_u(rng, 0.9, 1.15, n),
        politeness=_u(rng, 0.1, 0.5, n),
    )
    truck = dict(
        length=_u(rng, 7.5, 12.0, n),
        width=_u(rng, 2.4, 2.6, n),
        height=_u(rng, 3.0, 4.0, n),
        v0_factor=_u(rng, 0.8, 0.95, n),
        headway=_u(rng, 1.5, 2.2, n),
        s0=_u(rng, 2.0, 3.0, n),
        a=_u(rng, 0.6, 1.0, n),
        b=np.full(n, 1.5),
        curve=_u(rng, 0.85, 1.0, n),
        politeness=_u(rng, 0.3, 0.6, n),
    )
    cyclist = dict(
        length=np.full(n, 1.8), width=np.full(n, 0.7), height=np.full(n, 1.7),
        v0_factor=_u(rng, 4.0, 7.0, n), headway=np.full(n, 1.0), s0=np.full(n, 1.0),
        a=np.full(n, 0.8), b=np.full(n, 1.5), curve=np.ones(n), politeness=np.zeros(n),
    )  # fmt: skip
    side = _u(rng, 0.55, 0.85, n)
    walker = dict(
        length=side, width=side * _u(rng, 0.9, 1.1, n), height=_u(rng, 1.5, 1.9, n),
        v0_factor=np.clip(rng.normal(1.35, 0.2, n), 0.9, 1.8), headway=np.full(n, 0.6), s0=np.full(n, 0.4),
        a=np.full(n, 0.6), b=np.full(n, 1.0), curve=np.ones(n), politeness=np.zeros(n),
    )  # fmt: skip
    tables = (car, truck, cyclist, walker)
    cols = {k: np.choose(np.clip(kind, 0, 3), [t[k] for t in tables]) for k in car}
    return Population(kind=np.asarray(kind, dtype=np.int64), stop_hold=np.full(n, STOP_SIGN_WAIT_S), **cols)


SDC_SPEED_FACTOR: tuple[float, float] = (0.5, 0.95)
"""Range of the SDC's desired speed as a fraction of the limit (drawn per scenario): logged SDCs drive
cautiously, below the limit in town (the real SDC median speed at a log's start is ~5 m/s)."""


def sdc_population(stop_hold_s: float = STOP_SIGN_WAIT_S, v0_factor: float = 1.0) -> Population:
    """The SDC: a calm, human-like driver (T = 1.5 s, a = 1.5 m/s^2, b = 2 m/s^2, v0 = v0_factor x the
    limit) that stands `stop_hold_s` seconds at a stop sign."""
    one = np.ones(1)
    return Population(
        kind=np.zeros(1, dtype=np.int64), length=one * SDC_SIZE[0], width=one * SDC_SIZE[1], height=one * SDC_SIZE[2],
        v0_factor=one * v0_factor, headway=one * 1.5, s0=one * 2.0, a=one * 1.5, b=one * 2.0, curve=one,
        politeness=one * 0.3, stop_hold=one * stop_hold_s,
    )  # fmt: skip


def draw_kinds(rng: np.random.Generator, n: int, truck_share: float, cyclist_share: float) -> NDArray[np.int64]:
    """Kinds for n vehicles (int64[n]) with the given truck and cyclist fractions."""
    x = rng.random(n)
    return np.where(x < truck_share, TRUCK, np.where(x < truck_share + cyclist_share, CYCLIST, CAR)).astype(np.int64)


def concat_populations(parts: list[Population]) -> Population:
    """Stack populations along the agent axis."""
    return Population(**{k: np.concatenate([getattr(p, k) for p in parts]) for k in Population.__dataclass_fields__})
