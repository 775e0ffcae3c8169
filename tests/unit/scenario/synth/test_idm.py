"""IDM: free-road and standstill limits, braking for a stopped leader, vector = scalar model."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from alignadv.scenario.synth.idm import free_road, idm_accel, idm_accel_scalar


def _one(
    v: float, v0: float, gap: float, dv: float, a: float = 1.5, b: float = 1.5, t: float = 1.2, s0: float = 2.0
) -> float:
    arr = [np.array([x]) for x in (v, v0, gap, dv, a, b, t, s0)]
    return float(idm_accel(*arr)[0])


def test_free_road_limits() -> None:
    assert _one(0.0, 15.0, np.inf, 0.0) == 1.5  # full acceleration from standstill
    assert abs(_one(15.0, 15.0, np.inf, 0.0)) < 1e-12  # no acceleration at the desired speed
    # above the desired speed IIDM brakes with at most b, never the IDM's (v / v0)^4 blow-up
    assert -2.5 <= float(free_road(np.array([30.0]), np.array([10.0]), np.array([1.5]), np.array([1.5]))[0]) < 0.0


def test_brakes_for_a_close_stopped_leader_and_keeps_the_jam_gap() -> None:
    assert _one(10.0, 15.0, 10.0, 10.0) < -3.0
    assert _one(0.0, 15.0, 2.0, 0.0) == 0.0  # at the jam distance s0 a standing car stays


def test_stopping_behind_a_leader_never_collides() -> None:
    v, gap = 14.0, 120.0
    for _ in range(600):
        acc = max(_one(v, 15.0, gap, v), -7.5)
        v_new = max(v + 0.1 * acc, 0.0)
        gap -= 0.05 * (v + v_new)
        v = v_new
        assert gap > 0.5
    assert v < 0.05 and 1.0 < gap < 3.0


@settings(max_examples=200, deadline=None)
@given(
    v=st.floats(0.0, 40.0), v0=st.floats(0.5, 35.0), gap=st.one_of(st.just(np.inf), st.floats(0.05, 300.0)),
    dv=st.floats(-20.0, 20.0), a=st.floats(0.3, 3.0), b=st.floats(0.5, 3.0),
)  # fmt: skip
def test_vectorised_equals_scalar(v: float, v0: float, gap: float, dv: float, a: float, b: float) -> None:
    assert np.isclose(
        _one(v, v0, gap, dv, a, b), idm_accel_scalar(v, v0, gap, dv, a, b, 1.2, 2.0), rtol=1e-12, atol=1e-12
    )
