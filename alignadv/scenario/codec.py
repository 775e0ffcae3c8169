"""Scenario and variant (de)serialisation: core types (`alignadv.scenario.types`) <-> protobuf bytes.

The single place where `proto/alignadv.proto` messages become core objects and back (DESIGN: one
contract per boundary); dataset folders store these bytes and processes exchange them. It lives in
the scenario layer so that data storage needs nothing above it: `alignadv.wire` (process-boundary
messages) builds on this module, never the other way round. The generated message classes are the
leaf package `alignadv.pb`.

Arrays are carried as raw little-endian bytes with dtype and shape, so `decode(encode(x))`
reproduces every array bit for bit. Decoding validates through the core types' constructors, so a
well-formed message with bad content raises `ScenarioValidationError`; undecodable bytes raise
`CodecError`. This module does no I/O (callers read and write the bytes).
"""

from __future__ import annotations

from typing import Any, TypeVar

import numpy as np
from google.protobuf.message import DecodeError, Message
from numpy.typing import NDArray

from alignadv.errors import CodecError
from alignadv.pb import alignadv_pb2 as pb
from alignadv.scenario.types import (
    AdversarialVariant,
    Agents,
    Polylines,
    RoadMap,
    Scenario,
    TrafficLights,
    Verdict,
)

SCHEMA_VERSION = 1
"""Bumped when a message changes incompatibly; decoders refuse newer versions."""

_M = TypeVar("_M", bound=Message)
_ALLOWED_DTYPES = frozenset({"<f4", "<f8", "<i1", "<i2", "<i4", "<i8", "|b1", "|i1"})


def _parse(msg: _M, data: bytes, what: str, where: str = "") -> _M:
    """`msg` filled from `data`; CodecError("<where>not <what> message: ...") on undecodable bytes."""
    try:
        msg.ParseFromString(data)
    except DecodeError as exc:
        raise CodecError(f"{where}not {what} message: {exc}") from exc
    return msg


# arrays --------------------------------------------------------------------------------------
def _array_to_pb(arr: NDArray[Any], out: pb.NDArray) -> None:
    a = np.ascontiguousarray(arr)
    if a.dtype.byteorder == ">":
        a = a.astype(a.dtype.newbyteorder("<"))
    out.dtype = a.dtype.str
    out.shape[:] = a.shape
    out.data = a.tobytes()


def _array_from_pb(msg: pb.NDArray, name: str) -> NDArray[Any]:
    if msg.dtype not in _ALLOWED_DTYPES:
        raise CodecError(f"{name}: unsupported dtype '{msg.dtype}'")
    dtype = np.dtype(msg.dtype)
    shape = tuple(int(s) for s in msg.shape)
    expected = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if len(msg.data) != expected or any(s < 0 for s in shape):
        raise CodecError(f"{name}: {len(msg.data)} bytes do not fit shape {shape} of {msg.dtype}")
    return np.frombuffer(msg.data, dtype=dtype).reshape(shape)


def _polylines_to_pb(p: Polylines, out: pb.Polylines) -> None:
    _array_to_pb(p.points, out.points)
    _array_to_pb(p.offsets, out.offsets)
    out.ids[:] = p.ids
    _array_to_pb(p.types, out.types)


def _polylines_from_pb(msg: pb.Polylines, name: str) -> Polylines:
    return Polylines(
        points=_array_from_pb(msg.points, f"{name}.points"),
        offsets=_array_from_pb(msg.offsets, f"{name}.offsets"),
        ids=tuple(msg.ids),
        types=_array_from_pb(msg.types, f"{name}.types"),
        name=name,
    )


_MAP_POLYLINES = ("lanes", "lane_outlines", "road_lines", "road_edges", "areas")
_MAP_ARRAYS = ("lane_width", "lane_speed_limit", "lane_successors", "lane_neighbors", "stop_signs")
_AGENT_ARRAYS = ("type", "position", "heading", "velocity", "size", "valid")


# scenario ------------------------------------------------------------------------------------
def scenario_to_pb(s: Scenario) -> pb.Scenario:
    msg = pb.Scenario(schema_version=SCHEMA_VERSION, id=s.id, source=s.source, dt=s.dt)
    msg.current_index = s.current_index
    msg.sdc_index = s.sdc_index
    msg.agents.ids[:] = s.agents.ids
    for name in _AGENT_ARRAYS:
        _array_to_pb(getattr(s.agents, name), getattr(msg.agents, name))
    for name in _MAP_POLYLINES:
        _polylines_to_pb(getattr(s.map, name), getattr(msg.map, name))
    for name in _MAP_ARRAYS:
        _array_to_pb(getattr(s.map, name), getattr(msg.map, name))
    tl = s.traffic_lights
    msg.traffic_lights.ids[:] = tl.ids
    for name in ("lane_index", "stop_point", "state"):
        _array_to_pb(getattr(tl, name), getattr(msg.traffic_lights, name))
    _array_to_pb(s.route, msg.route)
    msg.objects_of_interest[:] = s.objects_of_interest
    msg.origin_x, msg.origin_y = float(s.origin[0]), float(s.origin[1])
    msg.metadata.update(dict(s.metadata))
    return msg


def scenario_from_pb(msg: pb.Scenario) -> Scenario:
    if msg.schema_version > SCHEMA_VERSION:
        raise CodecError(f"scenario schema version {msg.schema_version} is newer than supported {SCHEMA_VERSION}")
    agents = Agents(
        ids=tuple(msg.agents.ids),
        **{name: _array_from_pb(getattr(msg.agents, name), f"agents.{name}") for name in _AGENT_ARRAYS},
    )
    fields: dict[str, Any] = {n: _polylines_from_pb(getattr(msg.map, n), f"map.{n}") for n in _MAP_POLYLINES}
    fields.update({n: _array_from_pb(getattr(msg.map, n), f"map.{n}") for n in _MAP_ARRAYS})
    road_map = RoadMap(**fields)
    tl = msg.traffic_lights
    lights = TrafficLights(
        ids=tuple(tl.ids),
        lane_index=_array_from_pb(tl.lane_index, "traffic_lights.lane_index"),
        stop_point=_array_from_pb(tl.stop_point, "traffic_lights.stop_point"),
        state=_array_from_pb(tl.state, "traffic_lights.state"),
    )
    return Scenario(
        id=msg.id,
        source=msg.source,
        agents=agents,
        sdc_index=msg.sdc_index,
        current_index=msg.current_index,
        map=road_map,
        traffic_lights=lights,
        route=_array_from_pb(msg.route, "route"),
        objects_of_interest=tuple(msg.objects_of_interest),
        origin=np.array([msg.origin_x, msg.origin_y]),
        dt=msg.dt,
        metadata=dict(msg.metadata),
    )


def encode_scenario(s: Scenario) -> bytes:
    """Serialise a Scenario to protobuf bytes (exact round trip)."""
    return scenario_to_pb(s).SerializeToString(deterministic=True)


def decode_scenario(data: bytes) -> Scenario:
    """Parse protobuf bytes into a validated Scenario; raises CodecError on undecodable bytes."""
    msg = _parse(pb.Scenario(), data, "a Scenario")
    if not msg.id:
        raise CodecError("not a Scenario message: empty id")
    return scenario_from_pb(msg)


# variant -------------------------------------------------------------------------------------
def variant_to_pb(v: AdversarialVariant) -> pb.AdversarialVariant:
    msg = pb.AdversarialVariant(
        schema_version=SCHEMA_VERSION,
        id=v.id,
        base_id=v.base_id,
        adversary_id=v.adversary_id,
        start_index=v.start_index,
        score=v.score,
        generator_version=v.generator_version,
        sequence=v.sequence,
    )
    for name in ("position", "heading", "velocity"):
        _array_to_pb(getattr(v, name), getattr(msg, name))
    if v.verdict is not None:
        msg.verdict.CopyFrom(verdict_to_pb(v.verdict))
    return msg


def variant_from_pb(msg: pb.AdversarialVariant) -> AdversarialVariant:
    if msg.schema_version > SCHEMA_VERSION:
        raise CodecError(f"variant schema version {msg.schema_version} is newer than supported {SCHEMA_VERSION}")
    verdict = verdict_from_pb(msg.verdict) if msg.HasField("verdict") else None
    return AdversarialVariant(
        id=msg.id,
        base_id=msg.base_id,
        adversary_id=msg.adversary_id,
        start_index=msg.start_index,
        position=_array_from_pb(msg.position, "variant.position"),
        heading=_array_from_pb(msg.heading, "variant.heading"),
        velocity=_array_from_pb(msg.velocity, "variant.velocity"),
        score=msg.score,
        verdict=verdict,
        generator_version=msg.generator_version,
        sequence=msg.sequence,
    )


def encode_variant(v: AdversarialVariant) -> bytes:
    """Serialise an AdversarialVariant to protobuf bytes (exact round trip)."""
    return variant_to_pb(v).SerializeToString(deterministic=True)


def decode_variant(data: bytes) -> AdversarialVariant:
    """Parse protobuf bytes into a validated AdversarialVariant; raises CodecError."""
    msg = _parse(pb.AdversarialVariant(), data, "an AdversarialVariant")
    if not msg.id:
        raise CodecError("not an AdversarialVariant message: empty id")
    return variant_from_pb(msg)


# evaluator jobs ------------------------------------------------------------------------------
def verdict_to_pb(v: Verdict) -> pb.Verdict:
    return pb.Verdict(collision=v.collision, route_completion=v.route_completion, min_ttc=v.min_ttc,
                      solvable=v.solvable)  # fmt: skip


def verdict_from_pb(msg: pb.Verdict) -> Verdict:
    return Verdict(collision=msg.collision, route_completion=msg.route_completion, min_ttc=msg.min_ttc,
                   solvable=msg.solvable)  # fmt: skip


def encode_eval_job(job_id: str, base_id: str, candidates: list[AdversarialVariant], submitted_at: float) -> bytes:
    """An evaluator-pool job (proto `EvalJob`): the K candidates of one library base scenario."""
    msg = pb.EvalJob(job_id=job_id, base_id=base_id, submitted_at=submitted_at)
    for v in candidates:
        msg.candidates.append(variant_to_pb(v))
    return msg.SerializeToString(deterministic=True)


def decode_eval_job(data: bytes) -> tuple[str, str, list[AdversarialVariant], float]:
    """(job_id, base_id, candidates, submitted_at) of an `EvalJob`; raises CodecError."""
    msg = _parse(pb.EvalJob(), data, "an EvalJob")
    if not msg.job_id or not msg.base_id:
        raise CodecError("not an EvalJob message: empty job_id or base_id")
    return msg.job_id, msg.base_id, [variant_from_pb(c) for c in msg.candidates], msg.submitted_at


def encode_eval_result(job_id: str, verdicts: list[Verdict], worker: str = "", seconds: float = 0.0,
                       error: str = "", attempt: int = 1) -> bytes:  # fmt: skip
    """The verdicts of one job in candidate order (proto `EvalResult`), or its error."""
    msg = pb.EvalResult(job_id=job_id, worker=worker, seconds=seconds, error=error, attempt=attempt)
    for v in verdicts:
        msg.verdicts.append(verdict_to_pb(v))
    return msg.SerializeToString(deterministic=True)


def decode_eval_result(data: bytes) -> pb.EvalResult:
    """The `EvalResult` message (its verdicts via `verdict_from_pb`); raises CodecError."""
    msg = _parse(pb.EvalResult(), data, "an EvalResult")
    if not msg.job_id:
        raise CodecError("not an EvalResult message: empty job_id")
    return msg


def encode_array(arr: NDArray[Any]) -> bytes:
    """One array as an `NDArray` message (bit-exact)."""
    msg = pb.NDArray()
    _array_to_pb(np.asarray(arr), msg)
    return msg.SerializeToString(deterministic=True)


def decode_array(data: bytes, name: str = "array") -> NDArray[Any]:
    msg = _parse(pb.NDArray(), data, "an NDArray", f"{name}: ")
    return _array_from_pb(msg, name)


def encode_array_map(arrays: dict[str, NDArray[Any]]) -> bytes:
    """Named arrays (proto `ArrayMap`): a rollout context."""
    msg = pb.ArrayMap()
    for k, v in arrays.items():
        _array_to_pb(np.asarray(v), msg.arrays[k])
    return msg.SerializeToString(deterministic=True)


def decode_array_map(data: bytes) -> dict[str, NDArray[Any]]:
    msg = _parse(pb.ArrayMap(), data, "an ArrayMap")
    return {k: _array_from_pb(v, k) for k, v in msg.arrays.items()}
