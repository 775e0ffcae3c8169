"""Initial traffic and arrivals: where agents are at the start and when new ones enter.

Initial agents are laid out along each `Placement` upstream from its end with IDM-consistent
spacing (jam distance + time gap + an exponential excess whose mean matches the source's flow),
at speeds that can still stop for the stop line ahead and do not close in on the agent ahead.
Arrivals are Poisson per source; an arrival waits at the entry until its gap is free. Every agent's
kind, size and behaviour is drawn up front into slot pools, so the state capacity is fixed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.agents import (
    CAR,
    CYCLIST,
    PEDESTRIAN,
    TRUCK,
    Population,
    concat_populations,
    draw_kinds,
    sample_population,
)
from alignadv.scenario.synth.mobil import COOLDOWN_S, LC_TIME_S
from alignadv.scenario.synth.network import Network
from alignadv.scenario.synth.tables import RouteTables
from alignadv.scenario.types import DT

CRITICAL_GAP_S: tuple[float, float] = (1.0, 2.0)
"""Seconds of margin a driver adds to its own clearing time when accepting a gap (range per driver);
with the clearing time this gives the 4-6 s critical gaps measured at unsignalised junctions."""
SPEED_NOISE_SD: float = 0.05
"""Standard deviation of a driver's relative desired-speed fluctuation (humans hold speed within
about +-5 %; an Ornstein-Uhlenbeck process, so it is smooth)."""
SPEED_NOISE_TAU_S: float = 5.0
"""Seconds: correlation time of that fluctuation."""
WANDER_AMPLITUDE_M: float = 0.2
"""Metres: largest lane-keeping weave amplitude (naturalistic lateral position sd is 0.1-0.25 m)."""
WANDER_WAVELENGTH_M: tuple[float, float] = (30.0, 120.0)
"""Metres of travel per weave period (3-12 s at 10 m/s: the slow corrections of human lane keeping,
which bend a logged path to 250-500 m radii on a straight lane, as in real logs)."""
INITIAL_BRAKE: float = 1.5
"""m/s^2: initial speeds allow a stop at the next stop line with at most this deceleration."""


@dataclass
class Layout:
    """Agents at simulation start (SDC first), the arrival pools and every random draw the run needs,
    so that the simulation itself is deterministic (and batching scenarios cannot change a result).

    initial: int64[M] slots of the M initial agents (0..M-1 for one scenario) with their route, u, v:
    int64[M], float64[M] (m), float64[M] (m/s);
    pop: Population of all slots (M initial, then each source's pool); v0: desired speeds [N] (m/s);
    pool_start/pool_end: int64[S] slot ranges per source; first_arrival: float64[S] seconds;
    slot_route: int64[N] route a pool slot enters on (-1 for initial agents); interarrival: float64[N]
    seconds from a slot's entry to its source's next arrival; lc_time, cooldown, gap_s: float64[N]
    lane-change duration (s), pause after a change (s) and critical-gap margin (s) of each driver;
    v0_noise: float64[N, steps], relative desired-speed fluctuation per step (`speed_noise`);
    wander: float64[N, 3], lane-keeping weave (amplitude m, wavelength m, phase rad; `record.py`).
    """

    initial: NDArray[np.int64]
    route: NDArray[np.int64]
    u: NDArray[np.float64]
    v: NDArray[np.float64]
    pop: Population
    v0: NDArray[np.float64]
    pool_start: NDArray[np.int64]
    pool_end: NDArray[np.int64]
    first_arrival: NDArray[np.float64]
    slot_route: NDArray[np.int64]
    interarrival: NDArray[np.float64]
    lc_time: NDArray[np.float64]
    cooldown: NDArray[np.float64]
    gap_s: NDArray[np.float64]
    v0_noise: NDArray[np.float64]
    wander: NDArray[np.float64]


def speed_noise(rng: np.random.Generator, n: int, steps: int) -> NDArray[np.float64]:
    """float64[n, steps] stationary OU paths (sd SPEED_NOISE_SD, correlation SPEED_NOISE_TAU_S)."""
    keep = 1.0 - DT / SPEED_NOISE_TAU_S
    kick = SPEED_NOISE_SD * np.sqrt(1.0 - keep * keep)
    shocks = rng.standard_normal((n, steps))
    out = np.empty((n, steps))
    out[:, 0] = SPEED_NOISE_SD * shocks[:, 0]
    for k in range(1, steps):  # a recursion over time; vectorised over agents
        out[:, k] = keep * out[:, k - 1] + kick * shocks[:, k]
    return out


def desired_speed(pop: Population, limit: NDArray[np.float64]) -> NDArray[np.float64]:
    """m/s: vehicles drive v0_factor x the route's speed limit (trucks at most 25 m/s); cyclists
    and pedestrians carry an absolute desired speed in v0_factor."""
    v0 = pop.v0_factor * limit
    v0 = np.where(pop.kind == TRUCK, np.minimum(v0, 25.0), v0)
    return np.where((pop.kind == CYCLIST) | (pop.kind == PEDESTRIAN), pop.v0_factor, v0)


def _kinds(rng: np.random.Generator, net: Network, source: int, n: int) -> NDArray[np.int64]:
    s = net.sources[source]
    if s.pedestrian:
        return np.full(n, PEDESTRIAN, dtype=np.int64)
    return draw_kinds(rng, n, s.truck_share, s.cyclist_share)


def _stop_ahead(net: Network, r: int, u: float) -> float:
    """Station of the next stop line / lane end on route r after u (metres), +inf if none."""
    route = net.routes[r]
    cands = [x for x in (route.stop_u, route.end_u) if np.isfinite(x) and x > u]
    return min(cands) if cands else np.inf


def _place(rng: np.random.Generator, net: Network, tab: RouteTables, limit: NDArray[np.float64],
           sdc: tuple[int, float, float]) -> tuple[list[tuple[int, float, float]], list[int]]:  # fmt: skip
    """Initial (route, u, v) per agent (SDC first) and each agent's source index (-1 for the SDC)."""
    placed: list[tuple[int, float, float]] = [sdc]
    sources = [-1]
    sdc_route, sdc_u, _ = sdc
    for pl in net.placements:
        src = net.sources[pl.source]
        v_ref = 1.3 if src.pedestrian else 0.85 * float(limit[pl.routes[0]])
        spacing_mean = v_ref / max(src.rate, 1e-3)
        u, lead_u, lead_v = pl.u_hi - rng.uniform(0.0, 0.6 * spacing_mean), np.inf, np.inf
        while u > pl.u_lo:
            r = int(pl.routes[rng.choice(len(pl.routes), p=np.asarray(pl.weights) / np.sum(pl.weights))])
            mapped = (
                sdc_u + tab.shift[r, sdc_route]
                if tab.share_lo[r, sdc_route] <= sdc_u <= tab.share_hi[r, sdc_route]
                else np.nan
            )
            clear = 3.0 if src.pedestrian else 12.0 + 1.2 * v_ref
            if not (np.isfinite(mapped) and abs(u - mapped) < clear):
                v = v_ref * rng.uniform(0.8, 1.05)
                stop = _stop_ahead(net, r, u)
                if np.isfinite(stop):
                    v = min(v, np.sqrt(2.0 * INITIAL_BRAKE * max(stop - u - 4.0, 0.0)))
                if np.isfinite(lead_u):
                    v = min(v, lead_v + np.sqrt(2.0 * INITIAL_BRAKE * max(lead_u - u - 8.0, 0.0)))
                placed.append((r, u, max(v, 0.0)))
                sources.append(pl.source)
                lead_u, lead_v = u, v
            base = 1.0 if src.pedestrian else 7.0 + 1.2 * v_ref
            u -= base + rng.exponential(max(spacing_mean - base, 0.5))
    return placed, sources


def layout(rng: np.random.Generator, net: Network, tab: RouteTables, limit: NDArray[np.float64],
           sdc: tuple[int, float, float], sdc_pop: Population, duration_s: float) -> Layout:  # fmt: skip
    """Initial agents and arrival pools for a run of `duration_s` seconds."""
    placed, sources = _place(rng, net, tab, limit, sdc)
    src = [net.sources[s] for s in sources[1:]]
    x = rng.random(len(src))
    truck = np.array([s.truck_share for s in src]) if src else np.zeros(0)
    cyc = truck + np.array([s.cyclist_share for s in src]) if src else np.zeros(0)
    walk = np.array([s.pedestrian for s in src], dtype=bool)
    kinds = [np.where(walk, PEDESTRIAN, np.where(x < truck, TRUCK, np.where(x < cyc, CYCLIST, CAR))).astype(np.int64)]
    starts, ends, n = [], [], len(placed)
    for k, s in enumerate(net.sources):
        size = int(np.ceil(s.rate * duration_s * 1.6 + 3))
        kinds.append(_kinds(rng, net, k, size))
        starts.append(n)
        n += size
        ends.append(n)
    parts = [sdc_pop, sample_population(rng, np.concatenate(kinds) if kinds else np.zeros(0, np.int64))]
    pop = concat_populations(parts)
    route = np.array([p[0] for p in placed], dtype=np.int64)
    total = len(pop.kind)
    slot_route = np.full(total, -1, dtype=np.int64)
    rates = np.array([s.rate for s in net.sources])
    interarrival = np.zeros(total)
    for k, s in enumerate(net.sources):
        w = np.asarray(s.weights, dtype=np.float64)
        slot_route[starts[k] : ends[k]] = np.asarray(s.routes)[rng.choice(len(w), ends[k] - starts[k], p=w / w.sum())]
        interarrival[starts[k] : ends[k]] = rng.exponential(1.0 / max(s.rate, 1e-6), ends[k] - starts[k])
    slot_limit = np.where(slot_route >= 0, limit[np.maximum(slot_route, 0)], 0.0)
    slot_limit[: len(route)] = limit[route]
    return Layout(
        initial=np.arange(len(route), dtype=np.int64),
        route=route,
        u=np.array([p[1] for p in placed]),
        v=np.array([p[2] for p in placed]),
        pop=pop,
        v0=desired_speed(pop, slot_limit),
        pool_start=np.array(starts, dtype=np.int64),
        pool_end=np.array(ends, dtype=np.int64),
        first_arrival=rng.exponential(1.0 / np.maximum(rates, 1e-6)) if len(rates) else np.zeros(0),
        slot_route=slot_route,
        interarrival=interarrival,
        lc_time=rng.uniform(*LC_TIME_S, total),
        cooldown=rng.uniform(*COOLDOWN_S, total),
        gap_s=rng.uniform(*CRITICAL_GAP_S, total),
        v0_noise=speed_noise(rng, total, round(duration_s / DT) + 1),
        wander=np.stack(
            [
                rng.uniform(0.0, WANDER_AMPLITUDE_M, total) * (pop.kind != PEDESTRIAN),
                rng.uniform(*WANDER_WAVELENGTH_M, total),
                rng.uniform(0.0, 2.0 * np.pi, total),
            ],
            axis=1,
        ),
    )
