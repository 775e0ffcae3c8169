"""The sorted occupancy index finds the nearest occupant ahead / behind, as a plain loop does."""

from __future__ import annotations

import numpy as np
import pytest

from alignadv.scenario.synth.families import FAMILIES
from alignadv.scenario.synth.following import OccupancyIndex, Occupants
from alignadv.scenario.synth.tables import RouteTables, compile_network


def _reference(tab: RouteTables, occ: Occupants, q: int) -> tuple[int, int]:
    """(leader, follower) agent of query q by a loop over occupants: nearest centre on q's route."""
    best_ahead, best_behind, lead, back = np.inf, np.inf, -1, -1
    for k in range(len(occ.agent)):
        p, r = occ.route[q], occ.route[k]
        if k == q or not tab.share_lo[p, r] <= occ.u[k] <= tab.share_hi[p, r]:
            continue
        d = occ.u[k] + tab.shift[p, r] - occ.u[q]
        if 0.0 < d < best_ahead:
            best_ahead, lead = d, k
        elif -best_behind < d < 0.0:
            best_behind, back = -d, k
    return lead, back


@pytest.mark.parametrize("family", ["intersection", "t_junction", "straight", "merge"])
def test_index_matches_a_plain_loop(family: str) -> None:
    rng = np.random.default_rng(7)
    tab = compile_network(FAMILIES[family](rng))
    num = 80
    route = rng.integers(len(tab.u0), size=num)
    u = rng.uniform(tab.u0[route], tab.u1[route])
    length = rng.uniform(1.0, 12.0, num)
    occ = Occupants(route, u, length, rng.uniform(0.0, 15.0, num), np.arange(num))
    got = OccupancyIndex.build(tab, occ).search(route, u, length, np.ones(num))
    want = np.array([_reference(tab, occ, q) for q in range(num)])
    np.testing.assert_array_equal(got.lead_agent, want[:, 0])
    np.testing.assert_array_equal(got.back_agent, want[:, 1])
    ahead = got.lead_agent >= 0
    gap = u[got.lead_agent] + tab.shift[route, route[got.lead_agent]] - u - 0.5 * (length + length[got.lead_agent])
    np.testing.assert_allclose(got.lead_gap[ahead], gap[ahead])
    assert np.isinf(got.lead_gap[~ahead]).all()


def test_empty_index_has_no_neighbours() -> None:
    tab = compile_network(FAMILIES["straight"](np.random.default_rng(0)))
    empty = Occupants(np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0, np.int64))
    nb = OccupancyIndex.build(tab, empty).search(np.array([0]), np.array([10.0]), np.array([4.5]), np.ones(1))
    assert nb.lead_agent[0] == -1 and np.isinf(nb.lead_gap[0]) and nb.back_agent[0] == -1
