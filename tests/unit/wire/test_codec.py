"""Codec round trips are exact; bad bytes and bad content raise project errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alignadv.errors import CodecError, ScenarioValidationError
from alignadv.pb import alignadv_pb2 as pb
from alignadv.scenario.codec import decode_scenario, decode_variant, encode_scenario, encode_variant, scenario_to_pb
from alignadv.scenario.types import AdversarialVariant, Scenario, Verdict, scenario_arrays_equal

from .conftest import random_scenario


def test_scenario_round_trip_is_bit_exact(scenario: Scenario) -> None:
    back = decode_scenario(encode_scenario(scenario))
    assert scenario_arrays_equal(scenario, back, atol=0.0) == []
    assert back.metadata["note"] == "ünïcode ok"
    assert back.origin.tolist() == [4321.125, -1234.5]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 12), t=st.integers(11, 120))
def test_round_trip_random_shapes(seed: int, n: int, t: int) -> None:
    s = random_scenario(seed, n=n, t=t)
    assert scenario_arrays_equal(s, decode_scenario(encode_scenario(s))) == []


def test_encoding_is_deterministic(scenario: Scenario) -> None:
    assert encode_scenario(scenario) == encode_scenario(decode_scenario(encode_scenario(scenario)))


def test_variant_round_trip_with_and_without_verdict() -> None:
    v = AdversarialVariant(
        id="v1",
        base_id="b",
        adversary_id="7",
        start_index=11,
        position=np.arange(160, dtype=np.float32).reshape(80, 2),
        heading=np.linspace(-3, 3, 80),
        velocity=np.ones((80, 2)),
        score=0.75,
        verdict=Verdict(collision=False, route_completion=0.93, min_ttc=float("inf"), solvable=True),
        generator_version="dpo-3",
        sequence=42,
    )
    back = decode_variant(encode_variant(v))
    assert back.verdict == v.verdict
    assert np.array_equal(back.position, v.position) and back.sequence == 42 and back.score == 0.75
    bare = decode_variant(encode_variant(AdversarialVariant("v2", "b", "7", 11, v.position, v.heading, v.velocity)))
    assert bare.verdict is None


def test_garbage_bytes_raise_codec_error() -> None:
    with pytest.raises(CodecError):
        decode_scenario(b"\xff\xfe not a protobuf")
    with pytest.raises(CodecError, match="empty id"):
        decode_scenario(b"")


def test_truncated_array_raises_codec_error(scenario: Scenario) -> None:
    msg = scenario_to_pb(scenario)
    msg.agents.position.data = msg.agents.position.data[:-4]
    with pytest.raises(CodecError, match=r"agents\.position"):
        decode_scenario(msg.SerializeToString())


def test_bad_content_raises_validation_error_naming_field(scenario: Scenario) -> None:
    msg = scenario_to_pb(scenario)
    msg.dt = 0.5
    with pytest.raises(ScenarioValidationError, match=r"^dt"):
        decode_scenario(msg.SerializeToString())


def test_newer_schema_refused(scenario: Scenario) -> None:
    msg = scenario_to_pb(scenario)
    msg.schema_version = 99
    with pytest.raises(CodecError, match="newer"):
        decode_scenario(msg.SerializeToString())


def test_disallowed_dtype_refused(scenario: Scenario) -> None:
    msg = scenario_to_pb(scenario)
    msg.route.dtype = "|O"
    with pytest.raises(CodecError, match="unsupported dtype"):
        decode_scenario(msg.SerializeToString())


def test_message_type_exists() -> None:
    assert pb.Scenario.DESCRIPTOR.full_name == "alignadv.v1.Scenario"
