"""Slip lanes and U-turn routes of the junction families (synth-3): geometry invariants and that routes use them."""

from __future__ import annotations

import numpy as np
import pytest

from alignadv.scenario.synth.families import intersection, tjunction
from alignadv.scenario.synth.families.junction import junction_spec
from alignadv.scenario.synth.families.slip_lanes import SLIP_DEPART_M, SLIP_MIN_RADIUS_M, SLIP_RADIUS_M, slip_lane
from alignadv.scenario.synth.generate import Synthesized
from alignadv.scenario.synth.paths import headings
from alignadv.scenario.synth.tables import compile_network


def _spec(lanes: tuple[int, ...] = (2, 2, 2, 2)):  # type: ignore[no-untyped-def]
    return junction_spec(arms=(0.0, np.pi / 2, np.pi, 1.5 * np.pi), lanes=lanes, width=3.4, limit=12.0,
                         arm_length=130.0, crosswalk=3.5, parking=False, corner=8.0)  # fmt: skip


@pytest.mark.parametrize("depart", [25.0, 30.0, 40.0])
def test_a_slip_lane_leaves_the_approach_and_joins_the_exit_tangentially(depart: float) -> None:
    spec = _spec()
    slip = slip_lane(spec, 0, 1, depart, 15.0, 0.8)
    assert slip is not None
    p0, h0 = spec.stop_pose(0, 1)
    p1, h1 = spec.exit_pose(1, 1)
    start = p0 - depart * np.array([np.cos(h0), np.sin(h0)])
    end = p1 + slip.join_m * np.array([np.cos(h1), np.sin(h1)])
    np.testing.assert_allclose(slip.points[0], start, atol=1e-6)
    np.testing.assert_allclose(slip.points[-1], end, atol=1e-6)
    h = headings(slip.points)
    assert abs(np.angle(np.exp(1j * (h[0] - h0)))) < 0.05 and abs(np.angle(np.exp(1j * (h[-1] - h1)))) < 0.05
    assert SLIP_MIN_RADIUS_M <= slip.radius <= SLIP_RADIUS_M[1]
    assert all(lo < hi for lo, hi in slip.cuts.values()) and len(slip.edges) == 2


def test_a_slip_lane_conflicts_only_where_it_merges() -> None:
    """Beside its island the slip lane keeps clear of every junction connector: its only vehicle conflict zones
    are with the exit lane it merges into (and walkers where a crosswalk meets it)."""
    for i in range(60):
        net = intersection.build(np.random.default_rng(i))
        slip_ids = {j for j, ln in enumerate(net.lanes) if "slip" in ln.id}
        if not slip_ids:
            continue
        walk = {j for r in net.routes if r.pedestrian for j in r.lanes}
        for a in slip_ids:
            pa = net.lanes[a].lane.points
            for b, ln in enumerate(net.lanes):
                if not ln.junction or b == a or b in walk or "out" in ln.id:
                    continue
                d = np.linalg.norm(pa[:, None] - ln.lane.points[None], axis=2).min()
                assert d > min(3.0, ln.width - 0.2), (i, net.lanes[a].id, ln.id)
        return
    pytest.fail("no intersection with a slip lane in 60 draws")


def test_junction_families_build_slip_routes_and_sdc_u_turns() -> None:
    slips = u_turns = 0
    for i in range(80):
        net = (intersection.build if i % 2 else tjunction.build)(np.random.default_rng(i))
        compile_network(net)  # conflict zones and shared lanes compile
        via = [r for r in net.routes if r.via == "slip_lane"]
        slips += bool(via)
        u_turns += any(r.movement == "u_turn" for r in net.routes)
        for r in via:
            assert r.signal == -1 and not r.stop_sign and net.lanes[r.lanes[1]].junction
        assert int(net.metadata["slip_lanes"]) == len(via) or net.family == "t_junction"
    assert slips >= 8 and u_turns >= 2


def test_some_sdc_routes_take_slip_lanes_or_u_turns(small_set: list[Synthesized]) -> None:
    moves = [x.scenario.metadata.get("sdc_route_via", x.scenario.metadata["sdc_route_movement"]) for x in small_set]
    assert {"slip_lane", "u_turn"} & set(moves)
    assert 20.0 <= SLIP_DEPART_M[0] < SLIP_DEPART_M[1] <= 40.0
