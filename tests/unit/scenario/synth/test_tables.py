"""Route tables of a four-way intersection: sharing, conflict zones and their symmetry."""

from __future__ import annotations

import numpy as np
import pytest

from alignadv.scenario.synth.families import FAMILIES
from alignadv.scenario.synth.network import Network
from alignadv.scenario.synth.tables import RouteTables, compile_network


@pytest.fixture(scope="module")
def junction() -> tuple[Network, RouteTables]:
    net = FAMILIES["intersection"](np.random.default_rng(3))
    return net, compile_network(net)


def _route(net: Network, movement: str, arm: int) -> int:
    return next(
        i
        for i, r in enumerate(net.routes)
        if r.movement == movement and net.lanes[r.lanes[0]].id.startswith(f"a{arm}in")
    )


def test_zones_are_symmetric_and_stay_in_the_junction(junction: tuple[Network, RouteTables]) -> None:
    net, tab = junction
    has = np.isfinite(tab.zone_in)
    np.testing.assert_array_equal(has, has.T)
    assert not has.diagonal().any()
    assert (tab.zone_out[has] >= tab.zone_in[has]).all()
    for p, q in tab.conflicts:
        stop = net.routes[p].stop_u
        if not net.routes[p].pedestrian:
            assert tab.zone_in[p, q] >= stop - 1e-6  # conflicts start at or after the stop line


def test_crossing_movements_conflict_and_same_lane_movements_share(junction: tuple[Network, RouteTables]) -> None:
    net, tab = junction
    straight0, left0, straight2 = _route(net, "straight", 0), _route(net, "left", 0), _route(net, "straight", 2)
    straight1 = _route(net, "straight", 1)
    assert np.isfinite(tab.zone_in[left0, straight2])  # a left turn crosses oncoming traffic
    assert np.isfinite(tab.zone_in[straight0, straight1])  # perpendicular straights cross
    assert not np.isfinite(tab.zone_in[straight0, straight2])  # opposite straights never meet
    if net.lanes[net.routes[straight0].lanes[0]].id == net.lanes[net.routes[left0].lanes[0]].id:
        assert np.isfinite(tab.share_lo[straight0, left0])  # one approach lane: car following
        assert tab.share_hi[straight0, left0] > net.routes[left0].stop_u  # ... a little past the split
    assert tab.rank[straight2] > tab.rank[left0]


def test_partners_list_self_first(junction: tuple[Network, RouteTables]) -> None:
    _, tab = junction
    np.testing.assert_array_equal(tab.partners[:, 0], np.arange(len(tab.u0)))
    for q, row in enumerate(tab.partners):
        for p in row[row >= 0]:
            assert np.isfinite(tab.share_lo[p, q])


def test_locate_interpolates_the_route(junction: tuple[Network, RouteTables]) -> None:
    net, tab = junction
    r = 0
    lane = net.lanes[net.routes[r].lanes[0]].lane
    xy, _, jac, vcap = tab.locate(np.array([r, r]), np.array([lane.u0, lane.u0 + 10.0]))
    np.testing.assert_allclose(xy[0], lane.points[0], atol=1e-6)
    assert np.isclose(np.linalg.norm(xy[1] - xy[0]), 10.0, atol=0.05)
    assert np.allclose(jac, 1.0) and (vcap > 0).all()
