"""Scene invariants: rotating / translating the whole scene leaves every episode metric unchanged."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from alignadv.scenario.types import AgentType, Polylines, Scenario, wrap_angle
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import rollout
from alignadv.sim.metrics import episode_metrics
from tests.unit.scenario.builders import AgentSpec, make_scenario

F32 = np.float32


def _move(points: np.ndarray, rot: np.ndarray, offset: np.ndarray) -> np.ndarray:
    return np.asarray(points, np.float64) @ rot.T + offset


def _lines(p: Polylines, rot: np.ndarray, offset: np.ndarray) -> Polylines:
    return dataclasses.replace(p, points=_move(p.points, rot, offset))


def transform(s: Scenario, angle: float, offset: tuple[float, float]) -> Scenario:
    """The same scenario seen in a frame rotated by `angle` and shifted by `offset` (everything moves)."""
    rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    off = np.asarray(offset, np.float64)
    a, valid = s.agents, s.agents.valid
    agents = dataclasses.replace(
        a,
        position=np.where(valid[..., None], _move(a.position, rot, off), 0.0),
        heading=np.where(valid, wrap_angle(a.heading + angle), 0.0),
        velocity=np.where(valid[..., None], np.asarray(a.velocity, np.float64) @ rot.T, 0.0),
    )
    m = s.map
    road = dataclasses.replace(
        m,
        lanes=_lines(m.lanes, rot, off),
        lane_outlines=_lines(m.lane_outlines, rot, off),
        road_lines=_lines(m.road_lines, rot, off),
        road_edges=_lines(m.road_edges, rot, off),
        areas=_lines(m.areas, rot, off),
        stop_signs=_move(m.stop_signs, rot, off),
    )
    lights = dataclasses.replace(s.traffic_lights, stop_point=_move(s.traffic_lights.stop_point, rot, off))
    return s.replace(agents=agents, map=road, traffic_lights=lights, route=_move(s.route, rot, off))


SCENE = make_scenario(
    [
        AgentSpec(AgentType.VEHICLE, (22.0, 0.0), (6.0, 0.0)),
        AgentSpec(AgentType.VEHICLE, (10.0, 3.5), (11.0, 0.0)),
        AgentSpec(AgentType.PEDESTRIAN, (45.0, -6.0), (0.0, 1.0)),
        AgentSpec(AgentType.OTHER, (70.0, 4.0), (0.0, 0.0)),
    ],
    num_frames=61,
)
CRASH_SCENE = make_scenario(
    [AgentSpec(AgentType.VEHICLE, (30.0, 0.5), (0.0, 0.0)), AgentSpec(AgentType.CYCLIST, (60.0, -1.0), (2.0, 0.0))],
    scenario_id="crash",
    num_frames=61,
)
CONTINUOUS = ("route_completion", "route_completion_raw", "reward", "cost", "min_ttc")


def metrics_for(s: Scenario, actions: np.ndarray, cfg: SimConfig) -> dict[str, np.ndarray]:
    b = ScenarioBatch.from_scenarios([s])
    it = iter(actions)
    final, _ = rollout(b, lambda st: next(it)[None], cfg)
    m = episode_metrics(final)
    return {k: getattr(m, k) for k in m.__dataclass_fields__}


@settings(max_examples=12, deadline=None)
@given(
    st.floats(-np.pi, np.pi),
    st.floats(-2000, 2000),
    st.floats(-2000, 2000),
    st.integers(0, 1000),
    st.sampled_from([0, 1]),
)
def test_rotation_and_translation_leave_metrics_unchanged(
    angle: float, dx: float, dy: float, seed: int, which: int
) -> None:
    scene = (SCENE, CRASH_SCENE)[which]
    rng = np.random.default_rng(seed)
    actions = np.stack([rng.uniform(-0.15, 0.15, 80), rng.uniform(-0.4, 0.8, 80)], 1).astype(F32)
    cfg = SimConfig(heading_penalty_metadrive_wrap=False)  # the MetaDrive heading wrap depends on the frame
    base = metrics_for(scene, actions, cfg)
    moved = metrics_for(transform(scene, angle, (dx, dy)), actions, cfg)
    for key, value in base.items():
        if key == "min_ttc":  # grazing passes: the first-contact time jumps with float32 rounding far off
            np.testing.assert_allclose(moved[key], value, rtol=0.05, atol=2e-3, err_msg=key)
        elif key in CONTINUOUS:
            np.testing.assert_allclose(moved[key], value, rtol=1e-3, atol=2e-3, err_msg=key)
        else:
            assert np.array_equal(moved[key], value), key


def test_translation_alone_keeps_the_metadrive_heading_wrap() -> None:
    actions = np.tile(np.array([[0.05, 0.4]], F32), (80, 1))
    base = metrics_for(SCENE, actions, SimConfig())
    moved = metrics_for(transform(SCENE, 0.0, (-731.0, 412.5)), actions, SimConfig())
    for key in CONTINUOUS:
        np.testing.assert_allclose(moved[key], base[key], rtol=1e-3, atol=2e-3, err_msg=key)
