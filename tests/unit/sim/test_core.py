"""The batched step on hand-built scenarios: collisions by class, spawn filter, termination, autoreset."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from alignadv.scenario.types import AdversarialVariant, AgentType
from alignadv.sim.batch import RowCache, ScenarioBatch
from alignadv.sim.config import SimConfig, replay_config
from alignadv.sim.contacts import road_edge_distance
from alignadv.sim.core import replay_step, reset, reset_rows, rollout, step
from alignadv.sim.reward import REWARD_TERMS
from tests.unit.scenario.builders import AgentSpec, make_scenario

F32 = np.float32
CFG = SimConfig()


def const(batch: ScenarioBatch, steer: float, throttle: float):
    return lambda s: np.tile(np.array([[steer, throttle]], F32), (s.batch_size, 1))


def test_reset_puts_the_ego_on_its_first_logged_frame() -> None:
    s = make_scenario()
    b = ScenarioBatch.from_scenarios([s])
    st = reset(b, CFG)
    assert st.t[0] == 0 and np.allclose(st.ego_xy[0], s.agents.position[0, 0]) and st.speed[0] == pytest.approx(10.0)
    assert b.agent_xy.shape == (1, 91, 2, 2) and np.allclose(b.position[0, :, 0], s.agents.position[1:, 0])
    assert st.present[0].all() and not st.done.any() and np.isinf(st.min_ttc[0])
    assert ScenarioBatch.from_scenarios([s], start="current").start[0] == 10


LEAD = [
    AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0)),
    AgentSpec(AgentType.PEDESTRIAN, (30.0, -7.0), (0.0, 0.0)),
]


def test_step_outputs_and_replay_is_clean() -> None:
    b = ScenarioBatch.from_scenarios([make_scenario(LEAD), make_scenario(LEAD, scenario_id="b", sdc_speed=8.0)])
    st, info = step(b, reset(b, CFG), np.zeros((2, 2), F32), CFG)
    assert st.t.tolist() == [1, 1] and set(info.reward_terms) == set(REWARD_TERMS)
    assert np.array_equal(info.reward, info.reward_terms["total"]) and info.row(0)["active"] is True
    final, infos = rollout(b, None, replay_config(CFG), keep_infos=True)
    assert final.success.all() and not final.crash.any() and not final.out_of_road.any()
    assert all(not i.crash.any() for i in infos) and final.terminated.all()


def test_rear_end_crash_is_a_vehicle_crash_and_terminates_only_with_its_flag() -> None:
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (-10.0, 0.0), (10.0, 0.0))])
    b = ScenarioBatch.from_scenarios([s])
    final, infos = rollout(b, const(b, 0.0, -1.0), CFG, keep_infos=True, max_steps=30)
    hits = [i for i in infos if i.crash_vehicle[0]]
    assert final.crash_vehicle[0] and not final.done[0] and hits
    assert hits[0].reward[0] == -1.0 and hits[0].cost[0] == 1.0 and hits[0].collided_agent[0] == 0
    stop = dataclasses.replace(CFG, crash_vehicle_done=True)
    final, _ = rollout(b, const(b, 0.0, -1.0), stop, max_steps=30)
    assert final.terminated[0] and final.crash_vehicle[0] and final.steps[0] == len(infos[: infos.index(hits[0]) + 1])


def test_humans_and_objects_and_the_noise_filter() -> None:
    ped = AgentSpec(AgentType.PEDESTRIAN, (12.0, 0.0), (0.0, 0.0))
    cone_short = AgentSpec(AgentType.OTHER, (12.0, 0.0), (0.0, 0.0), valid=(0, 15))
    cone = AgentSpec(AgentType.OTHER, (12.0, 0.0), (0.0, 0.0))
    b = ScenarioBatch.from_scenarios(
        [
            make_scenario([ped], scenario_id="p"),
            make_scenario([cone_short], scenario_id="c1"),
            make_scenario([cone], scenario_id="c2"),
        ]
    )
    final, _ = rollout(b, const(b, 0.0, 0.0), CFG, max_steps=40)
    assert final.crash_human.tolist() == [True, False, False]
    assert final.crash_object.tolist() == [False, False, True]  # 16 valid frames < 20: noise, never spawned
    assert not final.crash_vehicle.any()


def test_spawn_filter_hides_a_vehicle_appearing_on_the_ego() -> None:
    # a parked car appears at frame 5 right where the ego is then (x = -5 at 10 m/s)
    car = AgentSpec(AgentType.VEHICLE, (-4.0, 0.0), (0.0, 0.0), valid=(5, 90))
    b = ScenarioBatch.from_scenarios([make_scenario([car])])
    on, _ = rollout(b, const(b, 0.0, 0.0), CFG, max_steps=20)
    off, _ = rollout(b, const(b, 0.0, 0.0), dataclasses.replace(CFG, filter_overlapping_car=False), max_steps=20)
    assert not on.crash_vehicle[0] and off.crash_vehicle[0]


def test_out_of_road_terminates_with_penalty_and_cost() -> None:
    b = ScenarioBatch.from_scenarios([make_scenario([])])
    final, infos = rollout(b, const(b, 1.0, 0.0), CFG, keep_infos=True)
    last = infos[-1]
    assert final.out_of_road[0] and final.terminated[0] and not final.success[0]
    assert abs(last.lateral[0]) > 4.0 and last.reward[0] == -5.0 and last.cost[0] == 1.0
    assert final.on_line_steps[0] > 0  # it crossed the solid yellow line / road edge on the way


def test_truncation_at_the_log_end_and_frozen_done_rows() -> None:
    b = ScenarioBatch.from_scenarios([make_scenario([], sdc_speed=1.0, num_frames=41)])
    final, _ = rollout(b, const(b, 0.0, -0.05), CFG)
    assert final.truncated[0] and not final.terminated[0] and final.steps[0] == 40 and final.t[0] == 40
    again, info = step(b, final, np.ones((1, 2), F32), CFG)
    assert np.array_equal(again.ego_xy, final.ego_xy) and again.steps[0] == 40
    assert info.reward[0] == 0.0 and not info.active[0] and not info.truncated[0]


def test_a_static_ego_arrives_at_the_first_step() -> None:
    b = ScenarioBatch.from_scenarios([make_scenario([], sdc_speed=0.0)])
    st, info = replay_step(b, reset(b, replay_config(CFG)), replay_config(CFG))
    assert info.success[0] and st.done[0] and info.reward[0] == 5.0 and st.steps[0] == 1


def test_rows_indirection_and_autoreset() -> None:
    scs = [make_scenario(scenario_id="a"), make_scenario([], scenario_id="b", sdc_speed=6.0)]
    b = ScenarioBatch.from_scenarios(scs)
    rows = np.array([1, 0, 1])
    direct = b.take(rows)
    s1, s2 = reset(b, CFG, rows=rows), reset(direct, CFG)
    act = np.array([[0.1, 0.3], [-0.2, 0.5], [0.0, -0.4]], F32)
    for _ in range(5):
        (s1, i1), (s2, i2) = step(b, s1, act, CFG), step(direct, s2, act, CFG)
        assert (
            np.allclose(s1.ego_xy, s2.ego_xy)
            and np.allclose(i1.reward, i2.reward)
            and np.allclose(i1.rc_raw, i2.rc_raw)
        )
    assert not s1.identity_rows and s2.identity_rows
    fresh = reset_rows(b, s1, np.array([False, True, False]), np.array([0, 1, 0]))
    assert fresh.row.tolist() == [1, 1, 1] and fresh.t[1] == 0 and fresh.steps[1] == 0 and fresh.steps[0] == 5
    assert np.allclose(fresh.ego_xy[1], scs[1].agents.position[0, 0])


def test_trace_and_variant() -> None:
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (40.0, 3.5), (9.0, 0.0), id="adv")])
    frames = np.arange(11, 91)
    path = np.stack([40.0 + 9.0 * (frames - 10) * 0.1, np.full(len(frames), 3.5)], 1)
    path[30:, 1] = 0.0  # the adversary cuts into the ego lane and stops there
    path[30:, 0] = path[30, 0]
    v = AdversarialVariant(
        id="v1",
        base_id=s.id,
        adversary_id="adv",
        start_index=11,
        position=path,
        heading=np.zeros(len(frames)),
        velocity=np.zeros((len(frames), 2)),
    )
    cache = RowCache()
    b = ScenarioBatch.from_scenarios([s, s], variants=[None, v], cache=cache)
    final, _ = rollout(b, None, replay_config(CFG), record_trace=True)
    assert final.crash_vehicle.tolist() == [False, True] and len(cache) == 2
    assert np.isfinite(final.trace[0, : final.t[0] + 1]).all() and np.isnan(final.trace[0, final.t[0] + 1 :]).all()
    assert final.min_ttc[1] < final.min_ttc[0]


def test_road_edge_distance_from_box_and_centre() -> None:
    b = ScenarioBatch.from_scenarios([make_scenario([])])
    st = reset(b, CFG)  # ego centred on y = 0, road edges at y = ±5.25 m
    assert road_edge_distance(b, st, CFG, box=False)[0] == pytest.approx(5.25, abs=1e-4)
    assert road_edge_distance(b, st, CFG)[0] == pytest.approx(5.25 - 1.852 / 2, abs=1e-4)
