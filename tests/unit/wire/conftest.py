"""A random but valid Scenario with every field populated, for codec and dataset tests."""

from __future__ import annotations

import numpy as np
import pytest

from alignadv.scenario.types import Agents, Polylines, RoadMap, Scenario, TrafficLights


def random_scenario(seed: int = 0, scenario_id: str = "rand-0", n: int = 6, t: int = 91) -> Scenario:
    rng = np.random.default_rng(seed)
    valid = rng.random((n, t)) > 0.2
    valid[0] = True
    agents = Agents(
        ids=tuple(str(100 + i) for i in range(n)),
        type=rng.integers(1, 5, n),
        position=rng.normal(0, 50, (n, t, 2)) * valid[..., None],
        heading=rng.uniform(-np.pi, np.pi, (n, t)) * valid,
        velocity=rng.normal(0, 5, (n, t, 2)) * valid[..., None],
        size=rng.uniform(0.5, 5, (n, 3)),
        valid=valid,
    )

    def lines(k: int, name: str) -> Polylines:
        pts = [rng.normal(0, 30, (rng.integers(2, 9), 2)) for _ in range(k)]
        return Polylines.from_list(pts, [f"{name}{i}" for i in range(k)], list(rng.integers(0, 3, k)), name=name)

    lanes = lines(5, "lane")
    road_map = RoadMap(
        lanes=lanes,
        lane_width=rng.uniform(3, 4, 5),
        lane_speed_limit=rng.uniform(8, 30, 5),
        lane_successors=np.array([[0, 1], [1, 2], [3, 4]]),
        lane_neighbors=np.array([[0, 3, 0], [3, 0, 1]]),
        lane_outlines=lines(2, "outline"),
        road_lines=lines(3, "line"),
        road_edges=lines(2, "edge"),
        areas=lines(1, "cw"),
        stop_signs=rng.normal(0, 10, (2, 2)),
    )
    lights = TrafficLights(
        ids=("tl0", "tl1"),
        lane_index=np.array([0, 2]),
        stop_point=rng.normal(0, 10, (2, 2)),
        state=rng.integers(0, 9, (2, t)),
    )
    return Scenario(
        id=scenario_id,
        source="synthetic",
        agents=agents,
        sdc_index=0,
        current_index=10,
        map=road_map,
        traffic_lights=lights,
        route=agents.position[0],
        objects_of_interest=tuple(i for i in (1, 2) if i < n),
        origin=np.array([4321.125, -1234.5]),
        metadata={"road_family": "straight", "note": "ünïcode ok"},
    )


@pytest.fixture
def scenario() -> Scenario:
    return random_scenario()
