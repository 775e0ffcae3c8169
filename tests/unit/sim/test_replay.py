"""Log replay and log tracking: our verdicts against MetaDrive ScenarioEnv's on the real files.

Reference values: `shared/reference/METADRIVE_SCENARIOENV.md` (MetaDrive 0.4.3, ReplayEgoCarPolicy,
ScenarioEnv defaults). Tests on real files skip when the data folder is absent (tests/conftest.py).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from alignadv.scenario.types import AgentType, Scenario
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig, replay_config
from alignadv.sim.core import rollout
from alignadv.sim.log_tracking import TrackingController, tracking_errors
from alignadv.sim.metrics import episode_metrics
from tests.unit.scenario.builders import AgentSpec, make_scenario

# METADRIVE_SCENARIOENV.md, "Reference episode metrics": replay steps, rc (rounded to 3 decimals)
WAYMO_REPLAY = {
    "2a1e44d405a6833f": (81, 0.955),
    "c403d5992cab9e0": (87, 0.958),
    "250011f460de6135": (192, 0.955),
    "4d320edc9cb801a3": (188, 0.952),
    "6f85f27e0243fc10": (193, 0.959),
    "dd0c8c27fdd6ef59": (191, 0.956),
    "eb4b91b10ca94ff2": (195, 0.958),
}
NUSCENES_REPLAY_STEPS = {"scene-0553": 1, "scene-1100": 1, "scene-0757": 71}


@pytest.fixture(scope="module")
def real_scenarios(real_files: list[Path]) -> list[Scenario]:
    from alignadv.scenario.scenarionet import read_scenarionet_file

    return [read_scenarionet_file(p) for p in real_files]


def test_replay_verdicts_match_metadrive_on_real_files(real_scenarios: list[Scenario]) -> None:
    b = ScenarioBatch.from_scenarios(real_scenarios, include_lanes=False)
    final, _ = rollout(b, None, replay_config(SimConfig()))
    m = episode_metrics(final)
    assert not m.crash.any() and not m.out_of_road.any() and m.success.all()
    for i, sid in enumerate(b.ids):
        if sid in WAYMO_REPLAY:
            steps, rc = WAYMO_REPLAY[sid]
            assert m.length[i] == steps, sid
            assert m.route_completion_raw[i] == pytest.approx(rc, abs=0.0015), sid
        if sid in NUSCENES_REPLAY_STEPS:
            assert m.length[i] == NUSCENES_REPLAY_STEPS[sid], sid


def clean_builders() -> list[Scenario]:
    """Hand-built straight-road logs whose recorded boxes never touch the SDC's."""
    return [
        make_scenario(
            [
                AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.5, 0.0)),
                AgentSpec(AgentType.VEHICLE, (5.0, 3.5), (12.0, 0.0)),
            ]
        ),
        make_scenario(
            [
                AgentSpec(AgentType.PEDESTRIAN, (40.0, -7.0), (0.0, 0.5)),
                AgentSpec(AgentType.OTHER, (50.0, 4.5), (0.0, 0.0)),
            ],
            scenario_id="straight-1",
            sdc_speed=7.0,
        ),
        make_scenario(
            [AgentSpec(AgentType.CYCLIST, (15.0, -3.5), (-5.0, 0.0))], scenario_id="straight-2", sdc_speed=12.0
        ),
    ]


def synthetic_scenarios(n: int) -> list[Scenario]:
    """The first n scenarios of the default synthesised set (`alignadv data synth --seed 0`)."""
    from alignadv.scenario.synth.generate import synthesize

    return synthesize(n, seed=0, workers=2 if n > 50 else 1)


@pytest.mark.parametrize(
    "source", ["builders", "synth-24", pytest.param("synth-480", marks=pytest.mark.slow, id="synth-480-default-set")]
)
def test_replay_of_clean_logs_is_clean(source: str) -> None:
    """Replaying the ego along its own log: zero collisions, RC >= 0.99, no out-of-road (issue 4)."""
    scenarios = clean_builders() if source == "builders" else synthetic_scenarios(int(source.split("-")[1]))
    b = ScenarioBatch.from_scenarios(scenarios)
    cfg = dataclasses.replace(replay_config(SimConfig()), success_done=False)  # run to the end of the log
    final, _ = rollout(b, None, cfg)
    m = episode_metrics(final)
    assert not m.crash.any(), [b.ids[i] for i in np.flatnonzero(m.crash)]
    assert not m.out_of_road.any() and (m.route_completion >= 0.99).all()
    assert final.truncated.all()


def tracked(scenarios: list[Scenario]) -> tuple[np.ndarray, np.ndarray]:
    b = ScenarioBatch.from_scenarios(scenarios, include_lanes=False)
    ctl = TrackingController()
    cfg = dataclasses.replace(SimConfig(), success_done=False, out_of_road_done=False)
    final, _ = rollout(b, lambda s: ctl(b, s), cfg, record_trace=True)
    return tracking_errors(b, final)


def test_tracking_controller_reproduces_hand_built_logs() -> None:
    """The worst error is the first step's: the reported pose lags the raycast body by one physics sub-step
    (0.02 s at the logged speed), as MetaDrive's does; afterwards the controller holds it on the log."""
    scenarios = clean_builders()
    mean, worst = tracked(scenarios)
    lag = np.array([0.02 * np.hypot(*s.agents.velocity[s.sdc_index, s.current_index]) for s in scenarios])
    assert (mean < 0.02).all() and (worst < 0.05 + lag).all(), (mean, worst, lag)


def test_tracking_controller_reproduces_real_logs(real_scenarios: list[Scenario]) -> None:
    """Documented error: mean <= 0.2 m per file; max <= 1 m, except at one-frame jumps of the nuScenes logs (<= 3 m)."""
    mean, worst = tracked(real_scenarios)
    assert (mean < 0.2).all(), mean
    assert (worst < 3.0).all(), worst
    assert np.median(worst) < 0.5
