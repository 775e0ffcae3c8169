"""ScenarioEnv's reward terms, its replacement order and its cost, one named term at a time."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from alignadv.sim.config import SimConfig
from alignadv.sim.reward import (
    REWARD_TERMS,
    driving_term,
    heading_error,
    lateral_term,
    metadrive_wrap,
    steering_range_term,
    step_cost,
    step_reward,
)

F32 = np.float32
CFG = SimConfig()


def arr(*v: float) -> np.ndarray:
    return np.array(v, F32)


def flags(*v: bool) -> np.ndarray:
    return np.array(v, bool)


def reward(**over: object) -> dict[str, np.ndarray]:
    base = dict(
        long_now=arr(2.0),
        long_prev=arr(1.0),
        lat=arr(0.0),
        heading=arr(0.0),
        ref_heading=arr(0.0),
        speed=arr(10.0),
        steering=arr(0.0),
        crash_vehicle=flags(False),
        crash_object=flags(False),
        crash_human=flags(False),
        on_line=flags(False),
        success=flags(False),
        out_of_road_lateral=flags(False),
        cfg=CFG,
    )
    base.update(over)
    return step_reward(**base)  # type: ignore[arg-type]


def test_dense_terms() -> None:
    assert driving_term(arr(5.0), arr(3.5), CFG)[0] == pytest.approx(1.5)
    assert lateral_term(arr(-2.0), CFG)[0] == pytest.approx(-0.25)
    assert heading_error(arr(0.5), arr(0.0), CFG)[0] == pytest.approx(0.5 / np.pi)
    assert steering_range_term(arr(10.0, 0.0, 10.0), arr(0.5, 0.2, 0.05), CFG) == pytest.approx([-0.2, 0.0, 0.0])


def test_metadrive_heading_wrap_quirk() -> None:
    """ScenarioEnv: wrap_to_pi(|ψ − ψ_ref|) / π, negative when the raw difference passes π (a bonus)."""
    assert metadrive_wrap(arr(np.pi))[0] == pytest.approx(np.pi) and metadrive_wrap(arr(-np.pi))[0] == pytest.approx(
        np.pi
    )
    quirk = heading_error(arr(3.1), arr(-3.1), CFG)[0]
    assert quirk == pytest.approx((6.2 - 2 * np.pi) / np.pi, abs=1e-5) and quirk < 0
    true = heading_error(arr(3.1), arr(-3.1), dataclasses.replace(CFG, heading_penalty_metadrive_wrap=False))[0]
    assert true == pytest.approx((2 * np.pi - 6.2) / np.pi, abs=1e-5)


def test_total_and_terms() -> None:
    t = reward()
    assert set(t) == set(REWARD_TERMS)
    assert t["total"][0] == pytest.approx(1.0) and t["dense"][0] == pytest.approx(1.0)
    assert reward(long_now=arr(0.0))["total"][0] == 0.0  # no_negative_reward
    neg = reward(long_now=arr(0.0), cfg=dataclasses.replace(CFG, no_negative_reward=False))
    assert neg["total"][0] == pytest.approx(-1.0)


def test_replacement_order() -> None:
    assert reward(crash_vehicle=flags(True))["total"][0] == -1.0
    assert (
        reward(
            crash_vehicle=flags(True), crash_human=flags(True), cfg=dataclasses.replace(CFG, crash_human_penalty=3.0)
        )["total"][0]
        == -3.0
    )  # the human penalty is applied last
    assert (
        reward(crash_vehicle=flags(True), on_line=flags(True), cfg=dataclasses.replace(CFG, on_lane_line_penalty=2.0))[
            "total"
        ][0]
        == -2.0
    )
    assert reward(on_line=flags(True), success=flags(True))["total"][0] == 5.0
    assert reward(out_of_road_lateral=flags(True), crash_vehicle=flags(True))["total"][0] == -5.0
    both = reward(out_of_road_lateral=flags(True), success=flags(True))
    assert both["total"][0] == 5.0 and both["out_of_road"][0] == 0.0


def test_cost_sums_events() -> None:
    c = step_cost(
        flags(True, False, True), flags(False, False, True), flags(False, False, False), flags(False, True, True), CFG
    )
    assert np.allclose(c, [1.0, 1.0, 3.0])
