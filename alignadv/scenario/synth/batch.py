"""Simulate many scenarios as one: block-diagonal route tables and stacked agent slots.

Every per-step operation of `traffic.Simulation` costs about the same for 40 agents as for 600 (NumPy
call overhead dominates), so running B scenarios in one simulation is nearly B times faster. The
union is exact: routes of different scenarios share nothing (their cross-table entries are NaN), all
random draws are in each scenario's `Layout`, and every operation is per agent or per route, so each
scenario evolves exactly as it would alone (`tests/.../test_batch.py` checks bit equality). Never draws
random numbers; never builds Scenarios.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.agents import concat_populations
from alignadv.scenario.synth.network import Network
from alignadv.scenario.synth.signals import head_states
from alignadv.scenario.synth.spawn import Layout
from alignadv.scenario.synth.tables import RouteTables
from alignadv.scenario.synth.traffic import SimLog, Simulation
from alignadv.scenario.types import DT

_SQUARE = ("share_lo", "share_hi", "shift", "zone_in", "zone_out")
_GRID = ("xy", "heading", "jac", "vcap")


def _offset_index(a: NDArray[np.int64], off: int) -> NDArray[np.int64]:
    """Shift indices by off, keeping -1 (none) as -1."""
    return np.where(a >= 0, a + off, a)


def _pad_grid(arr: NDArray[np.float64], size: int) -> NDArray[np.float64]:
    """Repeat the last grid cell of float[R, G, ...] up to G = size."""
    extra = size - arr.shape[1]
    return arr if extra <= 0 else np.concatenate([arr, np.repeat(arr[:, -1:], extra, axis=1)], axis=1)


def _pad_cols(arr: NDArray[Any], width: int, fill: float) -> NDArray[Any]:
    extra = width - arr.shape[1]
    return arr if extra <= 0 else np.concatenate([arr, np.full((arr.shape[0], extra), fill, dtype=arr.dtype)], axis=1)


def merge_tables(tabs: list[RouteTables], head_offsets: list[int]) -> tuple[RouteTables, NDArray[np.int64]]:
    """One RouteTables for all scenarios and the route offset of each (int64[B + 1])."""
    counts = [len(t.u0) for t in tabs]
    off = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    total, grid = int(off[-1]), max(t.xy.shape[1] for t in tabs)
    width = max(t.partners.shape[1] for t in tabs)
    out: dict[str, NDArray[Any]] = {}
    for name in _SQUARE:
        block = np.full((total, total), np.nan)
        for b, t in enumerate(tabs):
            block[off[b] : off[b + 1], off[b] : off[b + 1]] = getattr(t, name)
        out[name] = block
    for name in _GRID:
        out[name] = np.concatenate([_pad_grid(getattr(t, name), grid) for t in tabs])
    for name in (
        "u0",
        "u1",
        "rank",
        "pedestrian",
        "stop_u",
        "end_u",
        "stop_sign",
        "lc_lo",
        "lc_hi",
        "lc_d0",
        "lc_mandatory",
    ):
        out[name] = np.concatenate([getattr(t, name) for t in tabs])
    out["signal"] = np.concatenate([_offset_index(t.signal, h) for t, h in zip(tabs, head_offsets, strict=False)])
    out["lc_dst"] = np.concatenate([_offset_index(t.lc_dst, int(o)) for t, o in zip(tabs, off, strict=False)])
    out["partners"] = np.concatenate(
        [_pad_cols(_offset_index(t.partners, int(o)), width, -1) for t, o in zip(tabs, off, strict=False)]
    )
    out["group"] = np.concatenate([np.full(len(t.u0), b, dtype=np.int64) for b, t in enumerate(tabs)])
    out["conflicts"] = np.concatenate([t.conflicts + o for t, o in zip(tabs, off, strict=False)]).reshape(-1, 2)
    for name in ("partner_lo", "partner_hi", "partner_shift"):
        out[name] = np.concatenate([_pad_cols(getattr(t, name), width, np.nan) for t in tabs])
    return RouteTables(**out), off


def merge_layouts(lays: list[Layout], route_off: NDArray[np.int64]) -> tuple[Layout, NDArray[np.int64]]:
    """One Layout for all scenarios and the slot offset of each (int64[B + 1])."""
    sizes = [len(lay.pop.kind) for lay in lays]
    slot = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    cat = np.concatenate
    merged = Layout(
        initial=cat([lay.initial + s for lay, s in zip(lays, slot, strict=False)]),
        route=cat([lay.route + r for lay, r in zip(lays, route_off, strict=False)]),
        u=cat([lay.u for lay in lays]),
        v=cat([lay.v for lay in lays]),
        pop=concat_populations([lay.pop for lay in lays]),
        v0=cat([lay.v0 for lay in lays]),
        pool_start=cat([lay.pool_start + s for lay, s in zip(lays, slot, strict=False)]),
        pool_end=cat([lay.pool_end + s for lay, s in zip(lays, slot, strict=False)]),
        first_arrival=cat([lay.first_arrival for lay in lays]),
        slot_route=cat([_offset_index(lay.slot_route, int(r)) for lay, r in zip(lays, route_off, strict=False)]),
        interarrival=cat([lay.interarrival for lay in lays]),
        lc_time=cat([lay.lc_time for lay in lays]),
        cooldown=cat([lay.cooldown for lay in lays]),
        gap_s=cat([lay.gap_s for lay in lays]),
        v0_noise=cat([lay.v0_noise for lay in lays]),
        wander=cat([lay.wander for lay in lays]),
    )
    return merged, slot


@dataclass(frozen=True)
class Job:
    """One scenario ready to simulate: its network, compiled tables and layout."""

    net: Network
    tab: RouteTables
    lay: Layout


def simulate(jobs: list[Job], warmup_steps: int, frames: int) -> list[SimLog]:
    """Run all jobs in one simulation; returns each job's log (its routes are its own, unshifted)."""
    heads = [len(j.net.heads) for j in jobs]
    head_off = np.concatenate([[0], np.cumsum(heads)]).astype(np.int64)
    tab, route_off = merge_tables([j.tab for j in jobs], [int(h) for h in head_off[:-1]])
    lay, slot_off = merge_layouts([j.lay for j in jobs], route_off)
    times = DT * np.arange(warmup_steps + frames, dtype=np.float64)
    states = [head_states(j.net.plan, j.net.heads, times) for j in jobs]
    lights = np.concatenate([s[0] for s in states]).reshape(-1, len(times))
    green_left = np.concatenate([s[1] for s in states]).reshape(-1, len(times))
    log = Simulation(tab, lay).run(lights, green_left, warmup_steps)
    out = []
    for b in range(len(jobs)):
        part = log.take(slice(slot_off[b], slot_off[b + 1]), slice(head_off[b], head_off[b + 1]))
        out.append(dataclasses.replace(part, route=np.where(part.active, part.route - route_off[b], -1)))
    return out
