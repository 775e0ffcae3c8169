"""The Scenario / AdversarialVariant codec under its process-boundary name (`alignadv.scenario.codec`).

The implementation lives in the scenario layer (dataset folders need it without importing the wire
layer); this module re-exports it so that service-side code and older callers can import the codec
from `alignadv.wire`. It must never hold a second implementation.
"""

from alignadv.scenario.codec import (
    SCHEMA_VERSION,
    decode_scenario,
    decode_variant,
    encode_scenario,
    encode_variant,
    scenario_from_pb,
    scenario_to_pb,
    variant_from_pb,
    variant_to_pb,
)

__all__ = [
    "SCHEMA_VERSION",
    "decode_scenario",
    "decode_variant",
    "encode_scenario",
    "encode_variant",
    "scenario_from_pb",
    "scenario_to_pb",
    "variant_from_pb",
    "variant_to_pb",
]
