"""Scenario types validate their contract and name the offending field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from alignadv.errors import ScenarioValidationError
from alignadv.scenario.types import (
    AdversarialVariant,
    Polylines,
    Scenario,
    apply_variant,
    scenario_arrays_equal,
    wrap_angle,
)
from tests.unit.wire.conftest import random_scenario


def test_arrays_are_read_only_and_coerced() -> None:
    s = random_scenario()
    assert s.agents.position.dtype == np.float32 and s.agents.valid.dtype == np.bool_
    with pytest.raises(ValueError):
        s.agents.position[0, 0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.id = "other"  # type: ignore[misc]


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda s: s.replace(dt=0.2), "dt"),
        (lambda s: s.replace(sdc_index=99), "sdc_index"),
        (lambda s: s.replace(current_index=500), "current_index"),
        (lambda s: s.replace(objects_of_interest=(77,)), "objects_of_interest"),
        (lambda s: s.replace(route=np.zeros((0, 2))), "route"),
        (lambda s: s.replace(origin=np.array([np.nan, 0.0])), "origin"),
        (
            lambda s: s.replace(agents=dataclasses.replace(s.agents, heading=np.full(s.agents.heading.shape, 7.0))),
            "agents.heading",
        ),
        (
            lambda s: s.replace(agents=dataclasses.replace(s.agents, position=np.zeros((2, 3, 2)))),
            "agents.position",
        ),
        (
            lambda s: s.replace(
                agents=dataclasses.replace(s.agents, velocity=np.full(s.agents.velocity.shape, np.inf))
            ),
            "agents.velocity",
        ),
        (
            lambda s: s.replace(agents=dataclasses.replace(s.agents, valid=np.zeros(s.agents.valid.shape, bool))),
            "agents.valid",
        ),
    ],
)
def test_validation_names_the_field(change, field: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ScenarioValidationError) as info:
        change(random_scenario())
    assert info.value.field == field


def test_polyline_offsets_checked() -> None:
    with pytest.raises(ScenarioValidationError, match="offsets"):
        Polylines(points=np.zeros((3, 2)), offsets=np.array([0, 2]), ids=("a",), types=np.zeros(1), name="lanes")
    p = Polylines.from_list([np.zeros((2, 3)), np.ones((4, 2))], ["a", "b"], [1, 2])
    assert len(p) == 2 and p[1].shape == (4, 2) and p.lengths().tolist() == [2, 4]


def test_wrap_angle_range() -> None:
    x = wrap_angle(np.linspace(-20, 20, 1001))
    assert x.min() >= -np.pi and x.max() < np.pi


def test_apply_variant_replaces_future_only() -> None:
    base = random_scenario()
    f = 30
    v = AdversarialVariant(
        id="v",
        base_id=base.id,
        adversary_id=base.agents.ids[2],
        start_index=11,
        position=np.full((f, 2), 3.0),
        heading=np.zeros(f),
        velocity=np.ones((f, 2)),
    )
    out = apply_variant(base, v)
    assert out.id == "v" and out.metadata["base_id"] == base.id
    assert np.all(out.agents.position[2, 11:41] == 3.0) and out.agents.valid[2, 11:41].all()
    assert np.array_equal(out.agents.position[2, :11], base.agents.position[2, :11])
    assert np.array_equal(out.agents.position[1], base.agents.position[1])
    assert scenario_arrays_equal(base, base) == []


def test_apply_variant_rejects_mismatch() -> None:
    base = random_scenario()
    kw = dict(start_index=11, position=np.zeros((5, 2)), heading=np.zeros(5), velocity=np.zeros((5, 2)))
    with pytest.raises(ScenarioValidationError, match="base_id"):
        apply_variant(base, AdversarialVariant(id="v", base_id="other", adversary_id="101", **kw))
    with pytest.raises(ScenarioValidationError, match="SDC"):
        apply_variant(base, AdversarialVariant(id="v", base_id=base.id, adversary_id=base.sdc_id, **kw))
    with pytest.raises(ScenarioValidationError, match="no agent"):
        apply_variant(base, AdversarialVariant(id="v", base_id=base.id, adversary_id="nope", **kw))


def test_scenario_is_a_batch_friendly_value() -> None:
    s: Scenario = random_scenario()
    assert s.duration == pytest.approx(9.0) and s.route_length() > 0


def test_scenario_pickles_and_copies_as_an_immutable_value() -> None:
    import copy
    import pickle

    s = random_scenario()
    back = pickle.loads(pickle.dumps(s))
    assert scenario_arrays_equal(s, back) == [] and dict(back.metadata) == dict(s.metadata)
    assert not back.agents.position.flags.writeable
    assert copy.deepcopy(s) is s and copy.copy(s) is s


def test_variant_pickles() -> None:
    import pickle

    v = AdversarialVariant("v", "b", "7", 11, np.zeros((3, 2)), np.zeros(3), np.zeros((3, 2)), score=1.5)
    back = pickle.loads(pickle.dumps(v))
    assert back.score == 1.5 and not back.position.flags.writeable
