"""The ScenarioLibrary contract, run against every implementation: MemoryLibrary and RedisLibrary (a real
redis-server process, one key prefix per test)."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np
import pytest

from alignadv.curriculum.library import EGO_PRIOR_LENGTH, LibraryError, MemoryLibrary, Outcome, ScenarioLibrary
from alignadv.scenario.types import AdversarialVariant
from tests.unit.scenario.builders import make_scenario

_PREFIX = itertools.count()


def _redis_library(request: pytest.FixtureRequest, cap: int) -> ScenarioLibrary:
    from alignadv.curriculum.redis_library import RedisLibrary

    server = request.getfixturevalue("redis_server")
    return RedisLibrary.from_url(server.url, capacity=cap, prefix=f"t{next(_PREFIX)}-{request.node.name}:")


IMPLEMENTATIONS: dict[str, Callable[[pytest.FixtureRequest, int], ScenarioLibrary]] = {
    "memory": lambda request, cap: MemoryLibrary(capacity=cap),
    "redis": _redis_library,
}


@pytest.fixture(params=sorted(IMPLEMENTATIONS))
def library(request: pytest.FixtureRequest) -> ScenarioLibrary:
    lib = IMPLEMENTATIONS[request.param](request, 5)
    for i in range(3):
        lib.add_base(make_scenario(scenario_id=f"base-{i}"), "train")
    lib.add_base(make_scenario(scenario_id="test-0"), "test")
    return lib


def variant(base: str, k: int) -> AdversarialVariant:
    f = 80
    return AdversarialVariant(
        id=f"{base}.v{k:02d}", base_id=base, adversary_id="a1", start_index=11,
        position=np.zeros((f, 2), np.float32), heading=np.zeros(f, np.float32), velocity=np.zeros((f, 2), np.float32),
    )  # fmt: skip


def test_bases_per_split_and_the_expanding_set(library: ScenarioLibrary) -> None:
    assert library.bases("train") == ("base-0", "base-1", "base-2") and library.bases("test") == ("test-0",)
    library.add_variant(variant("base-1", 0))
    assert library.ids("train") == ("base-0", "base-1", "base-1.v00", "base-2")
    assert library.scenario("base-1.v00").base_id == "base-1"  # type: ignore[union-attr]


def test_eviction_keeps_exactly_n_max_newest(library: ScenarioLibrary) -> None:
    evicted: list[str] = []
    for k in range(8):
        evicted += library.add_variant(variant("base-0", k))
    assert library.variants("base-0") == tuple(f"base-0.v{k:02d}" for k in range(3, 8))
    assert evicted == ["base-0.v00", "base-0.v01", "base-0.v02"]
    with pytest.raises(LibraryError, match="no such scenario"):
        library.scenario("base-0.v00")
    seq = [library.scenario(v).sequence for v in library.variants("base-0")]  # type: ignore[union-attr]
    assert seq == sorted(seq) and len(set(seq)) == 5


def test_weight_versions_are_whole_and_checked(library: ScenarioLibrary) -> None:
    assert library.weights() is None
    v1 = library.publish_weights({"base-0": 1.0, "base-1": 0.5}, source="test", env_steps=10)
    v2 = library.publish_weights({"base-2": 2.0})
    current = library.weights()
    assert (
        (v1, v2) == (1, 2) and current is not None and current.version == 2 and dict(current.weights) == {"base-2": 2.0}
    )
    with pytest.raises(LibraryError, match="not in the library"):
        library.publish_weights({"nope": 1.0})
    with pytest.raises(LibraryError, match="finite and >= 0"):
        library.publish_weights({"base-0": -1.0})
    assert library.weights().version == 2  # type: ignore[union-attr]  # a refused version changes nothing


def test_outcomes_contexts_and_ego_prior(library: ScenarioLibrary) -> None:
    library.record_outcome("base-0", Outcome(crash=True, route_completion=0.4, success=False, env_steps=5))
    assert library.outcomes("base-0")[0].crash and library.outcomes("base-1") == ()
    library.set_context("base-0", {"states": np.ones((20, 112), np.float32)})
    assert library.context("base-0")["states"].shape == (20, 112)  # type: ignore[index]
    for k in range(EGO_PRIOR_LENGTH + 2):
        library.push_ego_trajectory("base-0", np.full((91, 2), k, np.float32))
    prior = library.ego_prior("base-0")
    assert len(prior) == EGO_PRIOR_LENGTH and prior[0][0, 0] == 2 and prior[-1][0, 0] == EGO_PRIOR_LENGTH + 1
    with pytest.raises(LibraryError, match="no such"):
        library.record_outcome("nope", Outcome(False, 1.0, True))
    with pytest.raises(LibraryError, match="not in the library"):
        library.add_variant(variant("missing-base", 0))


def test_counters_env_steps_and_size(library: ScenarioLibrary) -> None:
    assert library.size() == 4 and library.counters() == {} and library.env_steps() == 0
    assert library.count("episodes") == 1 and library.count("episodes", 4) == 5
    library.set_env_steps(25_000)
    assert library.counters() == {"episodes": 5} and library.env_steps() == 25_000
    library.add_variant(variant("base-0", 0))
    assert library.size() == 5


def test_evicted_variants_take_their_outcomes_and_context(library: ScenarioLibrary) -> None:
    library.add_variant(variant("base-2", 0))
    library.record_outcome("base-2.v00", Outcome(False, 1.0, True))
    library.set_context("base-2.v00", {"q": np.zeros((20, 6), np.float32)})
    for k in range(1, 6):
        library.add_variant(variant("base-2", k))
    assert "base-2.v00" not in library.ids("train") and library.outcomes("base-2.v00") == ()
    assert library.context("base-2.v00") is None
    with pytest.raises(LibraryError, match="no such"):
        library.set_context("base-2.v00", {"q": np.zeros(1, np.float32)})
    with pytest.raises(LibraryError, match="already in the library"):
        library.add_variant(variant("base-2", 5))
