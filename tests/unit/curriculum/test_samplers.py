"""Curriculum samplers over the library: each rule's weights, the registry, the env hook."""

from __future__ import annotations

import numpy as np
import pytest

from alignadv.curriculum.library import MemoryLibrary, Outcome
from alignadv.curriculum.samplers import (
    SAMPLERS,
    CapabilitySampler,
    HistorySampler,
    StaticSampler,
    UniformLibrarySampler,
    capability_weights,
    make_curriculum_sampler,
)
from alignadv.scenario.types import AgentType
from alignadv.sim.sampler import SamplerError
from tests.unit.scenario.builders import AgentSpec, make_scenario


@pytest.fixture()
def library() -> MemoryLibrary:
    lib = MemoryLibrary()
    lib.add_base(make_scenario([], scenario_id="empty"), "train")
    busy = [AgentSpec(AgentType.VEHICLE, (12.0 + 8 * k, 0.0), (8.0, 0.0)) for k in range(4)]
    lib.add_base(make_scenario(busy, scenario_id="busy"), "train")
    lib.add_base(make_scenario(scenario_id="default"), "train")
    return lib


def test_registry_names_the_papers_four_strategies(library: MemoryLibrary) -> None:
    assert set(SAMPLERS) == {"uniform", "static", "history", "capability"}
    assert isinstance(make_curriculum_sampler("history", library, "train", window=3), HistorySampler)
    with pytest.raises(SamplerError, match="unknown curriculum sampler 'plr'"):
        make_curriculum_sampler("plr", library, "train")


def test_uniform_and_static(library: MemoryLibrary) -> None:
    np.testing.assert_allclose(UniformLibrarySampler(library, "train").probabilities(), [1 / 3] * 3)
    p = StaticSampler(library, "train").probabilities()
    ids = library.ids("train")
    assert p[ids.index("busy")] > p[ids.index("default")] > p[ids.index("empty")]


def test_history_prefers_what_fails(library: MemoryLibrary) -> None:
    for _ in range(3):
        library.record_outcome("busy", Outcome(crash=True, route_completion=0.3, success=False))
        library.record_outcome("empty", Outcome(crash=False, route_completion=1.0, success=True))
    p = dict(zip(library.ids("train"), HistorySampler(library, "train", window=5).probabilities(), strict=True))
    assert p["busy"] > p["default"] > p["empty"] > 0  # unplayed: prior 0.5; always-solved: the weight floor


def test_capability_reads_the_newest_whole_weight_version(library: MemoryLibrary) -> None:
    sampler = CapabilitySampler(library, "train")
    np.testing.assert_allclose(sampler.probabilities(), [1 / 3] * 3)  # no version yet: uniform
    library.publish_weights(capability_weights({"empty": 0.9, "busy": 0.2, "default": 0.6}))
    p = dict(zip(library.ids("train"), sampler.probabilities(), strict=True))
    np.testing.assert_allclose([p["empty"], p["busy"], p["default"]], np.array([0.1, 0.8, 0.4]) / 1.3)


def test_a_sampler_is_the_envs_reset_hook(library: MemoryLibrary) -> None:
    """Bound to the ids an environment can play, it draws only those, reproducibly from the env's generator."""
    sampler = CapabilitySampler(library, "train")
    library.publish_weights(capability_weights({"empty": 1.0, "busy": 0.0, "default": 0.5}))
    sampler.bind(["busy", "default"])
    a = sampler.sample(200, np.random.default_rng(7))
    b = sampler.sample(200, np.random.default_rng(7))
    assert a == b and set(a) == {"busy", "default"} and a.count("busy") > a.count("default")
