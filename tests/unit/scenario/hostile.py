"""Hostile and broken scenario inputs for the data-safety tests (issue 11), built in memory.

`sd_dict(id)` is a valid ScenarioNet dict (our exporter's output for a hand-built scenario) that a
test then breaks; `op` helpers assemble raw pickle opcode streams for payloads `pickle.dumps`
cannot produce (memo reuse, BUILD on shared objects, allocation requests).
"""

from __future__ import annotations

import pickle
import struct
from pathlib import Path
from typing import Any

from alignadv.scenario.scenarionet_export import scenario_to_scenarionet
from tests.unit.scenario.builders import make_scenario


def sd_dict(scenario_id: str = "hostile-0", **kwargs: Any) -> dict[str, Any]:
    """A valid ScenarioNet scenario description (layout A), ready to be broken by a test."""
    return scenario_to_scenarionet(make_scenario(scenario_id=scenario_id, **kwargs))


def write_pickle(path: Path, obj: object, protocol: int = 4) -> Path:
    path.write_bytes(pickle.dumps(obj, protocol=protocol))
    return path


def unicode(text: str) -> bytes:
    """SHORT_BINUNICODE / BINUNICODE of `text`."""
    raw = text.encode()
    return (b"\x8c" + bytes([len(raw)]) if len(raw) < 256 else b"X" + struct.pack("<I", len(raw))) + raw


def binbytes(data: bytes) -> bytes:
    """BINBYTES of `data`."""
    return b"B" + struct.pack("<I", len(data)) + data


def integer(value: int) -> bytes:
    """BININT (32-bit) or LONG1 of `value`."""
    if -(2**31) <= value < 2**31:
        return b"J" + struct.pack("<i", value)
    raw = value.to_bytes((value.bit_length() + 8) // 8, "little", signed=True)
    return b"\x8a" + bytes([len(raw)]) + raw


def stack_global(module: str, name: str) -> bytes:
    return unicode(module) + unicode(name) + b"\x93"


PROTO4 = b"\x80\x04"
MARK, TUPLE, TUPLE1, TUPLE2, TUPLE3 = b"(", b"t", b"\x85", b"\x86", b"\x87"
REDUCE, BUILD, MEMOIZE, STOP, LIST, APPENDS, EMPTY_LIST = b"R", b"b", b"\x94", b".", b"l", b"e", b"]"
NONE, FALSE, TRUE, POP = b"N", b"\x89", b"\x88", b"0"


def get(index: int) -> bytes:
    """BINGET / LONG_BINGET of memo `index`."""
    return b"h" + bytes([index]) if index < 256 else b"j" + struct.pack("<I", index)


def call(module: str, name: str, *args: bytes) -> bytes:
    """`module.name(*args)` as STACK_GLOBAL + MARK args TUPLE + REDUCE."""
    return stack_global(module, name) + MARK + b"".join(args) + TUPLE + REDUCE
