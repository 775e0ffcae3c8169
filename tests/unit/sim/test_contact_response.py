"""The contact response (sim/contact_response.py): a hit vehicle blocks and pushes the ego; the crash counts."""

from __future__ import annotations

import dataclasses

import numpy as np

from alignadv.scenario.types import AgentType
from alignadv.sim.batch import ScenarioBatch
from alignadv.sim.config import SimConfig
from alignadv.sim.core import rollout
from tests.unit.scenario.builders import AgentSpec, make_scenario

F32 = np.float32
STOPPED_AT = 30.0  # x of a standing car in the ego's lane; the ego starts at x = -10 (frame 0) at 10 m/s
OUTCOME = dict(success_done=False, out_of_road_done=False)


def run(config: SimConfig, agents: list[AgentSpec], action: tuple[float, float] = (0.0, 0.5)) -> tuple:
    s = make_scenario(agents, num_frames=91)
    b = ScenarioBatch.from_scenarios([s])
    final, infos = rollout(b, lambda st: np.array([action], F32), config, record_trace=True, keep_infos=True)
    return s, final, infos


def test_a_standing_car_blocks_the_ego() -> None:
    car = AgentSpec(AgentType.VEHICLE, (STOPPED_AT, 0.0), (0.0, 0.0), size=(4.5, 1.9, 1.6))
    cfg = dataclasses.replace(SimConfig(), **OUTCOME)
    _, final, infos = run(cfg, [car])
    assert final.crash_vehicle[0]
    first = next(i for i, info in enumerate(infos) if info.crash_vehicle[0])
    x = final.trace[0, :, 0]
    front = STOPPED_AT - 4.5 / 2 - cfg.vehicle.metadrive_length / 2  # the ego's centre when the boxes touch
    assert np.nanmax(x) < front + 0.5  # never through the car (a few cm of overlap within a step)
    assert final.speed[0] < 2.0 and infos[first].collided_agent[0] >= 0
    # the old behaviour, kept behind the switch: the ego drives on through the car
    _, through, _ = run(dataclasses.replace(cfg, contact_response=False), [car])
    assert through.crash_vehicle[0] and np.nanmax(through.trace[0, :, 0]) > STOPPED_AT + 5.0


def test_a_car_cutting_across_pushes_the_ego_sideways() -> None:
    """A car moving left-to-right across the ego's lane at the moment they meet shoves the ego to the right."""
    # coasting from x = -10 at 10 m/s, the ego is near x = 14 at frame 25; the crosser (6 m/s towards -y) is then
    # at y = 1.5, over the ego's left half (its position is given at frame 10)
    crosser = AgentSpec(AgentType.VEHICLE, (14.0, 1.5 + 0.6 * 15), (0.0, -6.0), heading=-np.pi / 2)
    cfg = dataclasses.replace(SimConfig(), **OUTCOME)
    _, pushed, _ = run(cfg, [crosser], action=(0.0, 0.0))
    _, through, _ = run(dataclasses.replace(cfg, contact_response=False), [crosser], action=(0.0, 0.0))
    assert pushed.crash_vehicle[0] and through.crash_vehicle[0]
    lateral = np.nanmin(pushed.trace[0, :, 1]) - np.nanmin(through.trace[0, :, 1])
    assert lateral < -0.5  # pushed towards -y, the crossing car's direction


def test_pedestrians_do_not_block() -> None:
    person = AgentSpec(AgentType.PEDESTRIAN, (STOPPED_AT, 0.0), (0.0, 0.0))
    _, final, _ = run(dataclasses.replace(SimConfig(), **OUTCOME), [person])
    assert final.crash_human[0] and np.nanmax(final.trace[0, :, 0]) > STOPPED_AT + 5.0
