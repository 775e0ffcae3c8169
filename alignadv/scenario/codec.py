"""Scenario and variant (de)serialisation; the implementation lives in `alignadv.wire.codec`."""

from alignadv.wire.codec import decode_scenario, decode_variant, encode_scenario, encode_variant

__all__ = ["decode_scenario", "decode_variant", "encode_scenario", "encode_variant"]
