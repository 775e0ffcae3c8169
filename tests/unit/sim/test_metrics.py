"""Episode metrics: one definition (METRICS) for training, evaluation and the expert."""

from __future__ import annotations

import math

import numpy as np

from alignadv.scenario.types import AgentType
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig, replay_config
from alignadv.sim.core import rollout
from alignadv.sim.metrics import METRICS, EpisodeMetrics, episode_metrics, to_verdicts
from tests.unit.scenario.builders import AgentSpec, make_scenario

F32 = np.float32


def test_metrics_of_a_clean_replay_and_a_crash() -> None:
    clean = make_scenario([AgentSpec(AgentType.VEHICLE, (30.0, 3.5), (10.0, 0.0))], scenario_id="clean")
    crash = make_scenario([AgentSpec(AgentType.VEHICLE, (30.0, 0.0), (0.0, 0.0))], scenario_id="crash")
    b = ScenarioBatch.from_scenarios([clean, crash])
    final, infos = rollout(b, None, replay_config(SimConfig()), keep_infos=True)
    m = episode_metrics(final)
    assert isinstance(m, EpisodeMetrics) and set(METRICS) == set(m.records()[0])
    assert m.crash.tolist() == [False, True] and m.crash_vehicle.tolist() == [False, True]
    assert m.success.all() and (m.route_completion > 0.95).all() and not m.out_of_road.any()
    assert np.array_equal(m.length, final.steps)
    assert np.allclose(m.reward, np.sum([i.reward for i in infos], axis=0))
    assert np.allclose(m.cost, np.sum([i.cost for i in infos], axis=0)) and m.cost[1] >= 1.0
    assert math.isinf(m.min_ttc[0]) and m.min_ttc[1] == 0.0
    rec = m.records(b.ids)
    assert rec[1]["id"] == "crash" and rec[1]["crash"] is True
    mean = m.mean()
    assert mean["crash"] == 0.5 and mean["min_ttc"] == 0.0
    v = to_verdicts(m, eta_rc=0.85)
    assert [x.solvable for x in v] == [True, False] and v[1].collision


def test_route_completion_metric_is_the_clipped_last_value() -> None:
    b = ScenarioBatch.from_scenarios([make_scenario([], num_frames=41)])
    final, _ = rollout(b, lambda s: np.array([[0.0, -1.0]], F32), SimConfig())
    m = episode_metrics(final)
    assert m.route_completion[0] == np.clip(final.rc_raw[0], 0, 1) and 0 < m.route_completion[0] < 0.95
    assert not m.success[0] and final.truncated[0]
