"""Who is ahead of whom: leader and follower search across routes that share lanes.

A query is (route, station, length); an occupant is an agent's footprint on a route - its own
route, plus its origin route while a lane change is under way (a "ghost", so that followers in the
lane it leaves keep seeing it). An occupant on route q at station u_q is on route p at
u_q + shift[p, q] wherever the two routes share lanes (`tables.py`). `OccupancyIndex` copies every
occupant onto each route it shares a lane with, sorts by (route, station) and answers all queries
with two `searchsorted` calls: O((Q + K) log K), no [Q, K] matrix and no Python loop over agents,
so a batch of many scenarios costs little more than one. Gaps are bumper to bumper in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.state import TrafficState
from alignadv.scenario.synth.tables import RouteTables

F = NDArray[np.float64]
I = NDArray[np.int64]  # noqa: E741

GHOST_LATERAL_M: float = 1.0
"""Metres: a lane changer whose offset from its new lane centre exceeds this still blocks the old lane
(its body, half a car width ~0.95 m, then still reaches over the lane line)."""


@dataclass(frozen=True)
class Occupants:
    """K footprints: route int64[K], u float64[K] (m), length float64[K] (m), v float64[K] (m/s), agent int64[K]."""

    route: I
    u: F
    length: F
    v: F
    agent: I


def occupants(state: TrafficState, idx: I, lateral: F) -> Occupants:
    """Footprints of active agents idx (int[A]) whose lateral offsets are `lateral` (float[A], m)."""
    ghost = idx[state.lc_on[idx] & (np.abs(lateral) > GHOST_LATERAL_M)]
    agent = np.concatenate([idx, ghost])
    route = np.concatenate([state.route[idx], state.lc_from[ghost]])
    return Occupants(route, state.u[agent], state.pop.length[agent], state.v[agent], agent)


@dataclass(frozen=True)
class Neighbours:
    """Per query: leader gap (m, +inf none), leader speed (m/s), leader agent (-1 none), and the same
    for the follower behind (gap from the follower's front to the query's rear)."""

    lead_gap: F
    lead_v: F
    lead_agent: I
    back_gap: F
    back_v: F
    back_agent: I


KEY_STRIDE: float = 1.0e5
"""Metres separating routes in the sort key route * KEY_STRIDE + u (stations stay within +-1e4 m)."""


@dataclass(frozen=True)
class OccupancyIndex:
    """Every occupant copied onto every route that shares its lane at its station, sorted by
    (route, station): the leader of a query is the next entry on its route, the follower the previous.
    Arrays [E] in sorted order: key, route, u (metres on that route), length (m), v (m/s), agent."""

    key: F
    route: I
    u: F
    length: F
    v: F
    agent: I

    @staticmethod
    def build(tables: RouteTables, occ: Occupants) -> OccupancyIndex:
        part = tables.partners[occ.route]  # [K, M]
        with np.errstate(invalid="ignore"):
            ok = (
                (part >= 0)
                & (occ.u[:, None] >= tables.partner_lo[occ.route])
                & (occ.u[:, None] <= tables.partner_hi[occ.route])
            )
        k, m = np.nonzero(ok)
        route = part[k, m]
        mapped = occ.u[k] + tables.partner_shift[occ.route[k], m]
        key = route * KEY_STRIDE + mapped
        order = np.argsort(key, kind="stable")
        k = k[order]
        return OccupancyIndex(key[order], route[order], mapped[order], occ.length[k], occ.v[k], occ.agent[k])

    def search(self, route: I, u: F, length: F, jac: F) -> Neighbours:
        """Leader and follower of each query (route int[Q], station u m, length m, Jacobian du/ds).

        A query's own entry has exactly its key and is skipped (searchsorted right / left).
        """
        n, q_num = len(self.key), len(route)
        if n == 0:
            inf, neg = np.full(q_num, np.inf), np.full(q_num, -1, dtype=np.int64)
            return Neighbours(inf, np.zeros(q_num), neg, inf.copy(), np.zeros(q_num), neg.copy())
        key = route * KEY_STRIDE + u
        lead = np.searchsorted(self.key, key, side="right")
        back = np.searchsorted(self.key, key, side="left") - 1
        li, bi = np.minimum(lead, n - 1), np.maximum(back, 0)
        has_lead = (lead < n) & (self.route[li] == route)
        has_back = (back >= 0) & (self.route[bi] == route)
        lead_gap = np.where(has_lead, (self.u[li] - u) / jac - 0.5 * (length + self.length[li]), np.inf)
        back_gap = np.where(has_back, (u - self.u[bi]) / jac - 0.5 * (length + self.length[bi]), np.inf)
        return Neighbours(
            lead_gap=lead_gap,
            lead_v=np.where(has_lead, self.v[li], 0.0),
            lead_agent=np.where(has_lead, self.agent[li], -1),
            back_gap=back_gap,
            back_v=np.where(has_back, self.v[bi], 0.0),
            back_agent=np.where(has_back, self.agent[bi], -1),
        )
