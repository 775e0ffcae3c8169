"""Issue 11: fuzzing the importer. Random pickle opcode streams and mutated scenario files must never
run code, never raise anything but the project's error types, and never exceed the import limits.

The opcode grammar covers every opcode family the C unpickler implements (stack, memo, containers,
globals and calls, BUILD, NEWOBJ, INST/OBJ, extension codes, persistent ids, frames, length-prefixed
strings with true and lying lengths) and names allowed globals, forbidden ones and a canary
function that records every call. Examples are derandomised (the same streams every run, as CI
needs) and small; the whole module takes a few seconds.
"""

from __future__ import annotations

import pickle
import struct
import time
import tracemalloc
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from alignadv.errors import AlignADVError
from alignadv.scenario.limits import ImportLimits
from alignadv.scenario.scenarionet import read_scenarionet_bytes
from alignadv.scenario.scenarionet_export import scenario_to_scenarionet
from alignadv.scenario.types import Scenario
from alignadv.scenario.unpickle import restricted_loads
from tests.unit.scenario import canary
from tests.unit.scenario import hostile as h
from tests.unit.scenario.builders import AgentSpec, make_scenario

MiB = 1 << 20
LIMITS = ImportLimits(max_file_bytes=1 << 16, max_alloc_bytes=1 << 18, max_total_bytes=MiB, max_agents=64)
"""Tight limits, so "never exceeds the limits" is checked at a scale where a breach would show."""
FUZZ = settings(max_examples=400, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])  # fmt: skip

GLOBALS = [
    ("numpy._core.multiarray", "_reconstruct"), ("numpy.core.multiarray", "scalar"), ("numpy", "ndarray"),
    ("numpy", "dtype"), ("builtins", "list"), ("builtins", "bytes"), ("builtins", "str"), ("builtins", "int"),
    ("builtins", "dict"), ("builtins", "set"), ("builtins", "frozenset"), ("builtins", "tuple"),
    ("__builtin__", "complex"), ("collections", "defaultdict"), ("collections", "OrderedDict"),
    ("metadrive.scenario.scenario_description", "ScenarioDescription"),
    ("tests.unit.scenario.canary", "trip"), ("os", "system"), ("posix", "system"), ("builtins", "eval"),
    ("builtins", "exec"), ("builtins", "getattr"), ("builtins", "__import__"), ("subprocess", "Popen"),
    ("copyreg", "_reconstructor"), ("numpy", "load"), ("pickle", "loads"), ("torch", "load"),
]  # fmt: skip

_u8 = st.integers(0, 255)
_claim = st.sampled_from([0, 1, 7, 255, 256, 65_535, 2**31 - 1, 2**32 - 1])
_text = st.text(max_size=12)


def _counted(op: bytes, fmt: str, payload: bytes, claim: int | None) -> bytes:
    size = len(payload) if claim is None else claim
    return op + struct.pack(fmt, size % (1 << (8 * struct.calcsize(fmt)))) + payload


TOKENS: st.SearchStrategy[bytes] = st.one_of(
    st.sampled_from(
        [
            b"(",
            b")",
            b"]",
            b"}",
            b"t",
            b"l",
            b"d",
            b"\x85",
            b"\x86",
            b"\x87",
            b"a",
            b"e",
            b"s",
            b"u",
            b"\x90",
            b"\x91",
            b"\x8f",
            b"N",
            b"\x88",
            b"\x89",
            b"0",
            b"1",
            b"2",
            b"\x94",
            b"R",
            b"b",
            b"\x81",
            b"\x92",
            b"\x93",
            b"i",
            b"o",
            b".",
            b"Q",
            b"\x80\x04",
            b"\x80\x02",
            b"\x80\x05",
            b"\x97",
            b"\x98",
        ]
    ),
    st.builds(lambda n: b"K" + bytes([n]), _u8),
    st.builds(lambda n: b"J" + struct.pack("<i", n), st.integers(-(2**31), 2**31 - 1)),
    st.builds(lambda raw: b"\x8a" + bytes([len(raw)]) + raw, st.binary(max_size=9)),
    st.builds(lambda x: b"G" + struct.pack(">d", x), st.floats(allow_nan=True)),
    st.builds(lambda s: h.unicode(s), _text),
    st.builds(lambda b, c: _counted(b"X", "<I", b, c), st.binary(max_size=8), st.none() | _claim),
    st.builds(lambda b, c: _counted(b"B", "<I", b, c), st.binary(max_size=16), st.none() | _claim),
    st.builds(lambda b, c: _counted(b"C", "<B", b, c), st.binary(max_size=8), st.none() | st.integers(0, 255)),
    st.builds(lambda b, c: _counted(b"\x8e", "<Q", b, c), st.binary(max_size=8), st.none() | _claim),
    st.builds(lambda b, c: _counted(b"\x96", "<Q", b, c), st.binary(max_size=8), st.none() | _claim),
    st.builds(lambda n: b"q" + bytes([n]), st.integers(0, 8)),
    st.builds(lambda n: b"h" + bytes([n]), st.integers(0, 8)),
    st.builds(lambda n: b"j" + struct.pack("<I", n), st.integers(0, 8)),
    st.builds(lambda n: b"\x82" + bytes([n]), _u8),
    st.builds(lambda n: b"\x95" + struct.pack("<Q", n), st.integers(0, 64)),
    st.builds(lambda g: h.stack_global(*g), st.sampled_from(GLOBALS)),
    st.builds(lambda g: b"c" + f"{g[0]}\n{g[1]}\n".encode(), st.sampled_from(GLOBALS)),
    st.builds(lambda g: b"i" + f"{g[0]}\n{g[1]}\n".encode(), st.sampled_from(GLOBALS)),
    st.builds(lambda s: b"P" + s.encode("ascii", "replace") + b"\n", _text),
    st.builds(
        lambda dt: h.call("numpy", "dtype", h.unicode(dt), h.FALSE, h.TRUE),
        st.sampled_from(["f8", "<f4", ">i8", "U", "U5", "O", "V8", "b1", "c16", "S3", "M8"]),
    ),
    st.binary(min_size=1, max_size=4),
)
_VALUE = st.one_of(
    st.builds(h.integer, st.integers(-5, 10**12)),
    st.builds(h.unicode, _text),
    st.builds(h.binbytes, st.binary(max_size=8)),
    st.sampled_from([h.EMPTY_LIST, h.NONE, h.TRUE, b")", b"}", h.MARK + h.integer(3) + h.TUPLE, h.get(0), h.get(1)]),
)
CALLS = st.builds(lambda g, args: h.call(*g, *args), st.sampled_from(GLOBALS), st.lists(_VALUE, max_size=3))
"""`module.name(args)`: what reaches the allowed globals' guards (and the refusals of the others)."""
REPEATS = st.builds(lambda unit, k: unit * k, st.sampled_from([h.get(0) + h.get(1) + h.TUPLE1 + h.REDUCE,
                                                               h.get(0) + h.get(1) + h.BUILD, h.get(0) * 2 + b"a"]),
                    st.integers(1, 300))  # fmt: skip
"""One memoised object used many times: the amplification patterns the budget must catch."""
RAW = st.lists(st.one_of(TOKENS, CALLS, REPEATS), max_size=40).map(lambda parts: h.PROTO4 + b"".join(parts) + h.STOP)
"""Anything: most such streams break the unpickler's stack machine somewhere."""
_PRELUDE = st.builds(
    lambda g, n: h.stack_global(*g) + h.MEMOIZE + h.EMPTY_LIST + h.MEMOIZE + h.MARK + h.integer(1) * n + h.APPENDS,
    st.sampled_from(GLOBALS),
    st.integers(0, 2000),
)
"""memo 0: a global, memo 1: a list of n items (what `get(0)`, `get(1)` and REPEATS refer to)."""
PROGRAMS = st.builds(
    lambda prelude, parts: h.PROTO4 + prelude + h.MARK + b"".join(parts) + h.LIST + h.STOP,
    _PRELUDE,
    st.lists(st.one_of(CALLS, _VALUE, REPEATS), max_size=12),
)
"""Well-formed lists of calls and values: these reach the guards and the budget."""
STREAMS = st.one_of(RAW, PROGRAMS)


def _load(data: bytes) -> tuple[Any, int]:
    """restricted_loads under tracemalloc: (result or the project error, bytes still held after it)."""
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    try:
        result: Any = restricted_loads(data, "fuzz.pkl", LIMITS)
    except AlignADVError as exc:  # the only kind of failure allowed
        result = exc
    held = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    return result, held


@FUZZ
@given(STREAMS)
def test_random_opcode_streams_never_run_code_and_fail_only_with_project_errors(data: bytes) -> None:
    started = time.perf_counter()
    result, held = _load(data)
    assert canary.CALLS == [], "a pickle ran the canary"
    assert held < 8 * LIMITS.max_total_bytes, f"the load holds {held / MiB:.1f} MiB"
    assert time.perf_counter() - started < 20.0  # seconds even on a loaded machine, never minutes
    assert result is not None or data  # (a stream may legitimately load to None)


def _sample_file() -> bytes:
    scenario = make_scenario([AgentSpec(position=(20.0, 3.5)), AgentSpec(position=(-15.0, 0.0))], scenario_id="fz")
    return pickle.dumps(scenario_to_scenarionet(scenario), protocol=4)


SAMPLE = _sample_file()


@st.composite
def mutated(draw: st.DrawFn, original: bytes) -> bytes:
    """`original` with 1-4 random edits: flipped bytes, a cut, an inserted token, a copied slice."""
    data = bytearray(original)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "cut", "insert", "copy", "set"]))
        pos = draw(st.integers(0, len(data) - 1)) if data else 0
        if kind == "flip":
            data[pos] ^= draw(st.integers(1, 255))
        elif kind == "cut":
            del data[pos : pos + draw(st.integers(1, 64))]
        elif kind == "insert":
            data[pos:pos] = draw(TOKENS)
        elif kind == "copy":
            end = min(len(data), pos + draw(st.integers(1, 256)))
            data[draw(st.integers(0, len(data))) : 0] = data[pos:end]
        else:
            data[pos] = draw(st.sampled_from(list(b"()]}tlds.RbhjqKJX\x8c\x93\x94\x85\x86\x87")))
    return bytes(data)


def _check_scenario_file(data: bytes) -> None:
    started = time.perf_counter()
    try:
        scenario: Scenario | AlignADVError = read_scenarionet_bytes(data, "mutated.pkl", LIMITS)
    except AlignADVError as exc:
        scenario = exc
    assert canary.CALLS == []
    if isinstance(scenario, Scenario):  # what got through is within the limits
        assert scenario.num_agents <= LIMITS.max_agents and scenario.num_frames <= LIMITS.max_frames
        assert len(scenario.map.lanes.points) <= LIMITS.max_map_points
    else:
        assert "mutated.pkl" in str(scenario) and "\n" not in str(scenario)
    assert time.perf_counter() - started < 30.0


def test_the_unmutated_sample_imports() -> None:
    assert read_scenarionet_bytes(SAMPLE, "sample.pkl", LIMITS).id == "fz"


@settings(FUZZ, max_examples=250)
@given(mutated(SAMPLE))
def test_mutated_scenario_files_fail_only_with_project_errors(data: bytes) -> None:
    _check_scenario_file(data)


def _paths(obj: Any, prefix: tuple[Any, ...] = (), depth: int = 0) -> list[tuple[Any, ...]]:
    """Key paths into nested dicts / lists of the sample (arrays are leaves)."""
    out = [prefix] if prefix else []
    if depth < 6 and isinstance(obj, dict):
        for k, v in obj.items():
            out += _paths(v, (*prefix, k), depth + 1)
    elif depth < 6 and isinstance(obj, list) and obj and not isinstance(obj[0], float):
        out += _paths(obj[0], (*prefix, 0), depth + 1)
    return out


SAMPLE_DICT = pickle.loads(SAMPLE)  # our own trusted test data
PATHS = _paths(SAMPLE_DICT)
HOSTILE: st.SearchStrategy[Any] = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
    st.text(max_size=20),
    st.binary(max_size=10),
    st.none(),
    st.booleans(),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=6),
    st.dictionaries(st.text(max_size=5), st.integers(), max_size=3),
    st.sampled_from(
        [
            np.full(3, np.inf),
            np.zeros((2, 2, 2)),
            np.array(["a", "b"]),
            np.zeros(0),
            np.ones((91, 7)),
            [[1.0] * 3] * 3,
            (1, 2),
            {1, 2},
            -1,
            10**9,
            float("nan"),
        ]
    ),
)


@settings(FUZZ, max_examples=300)
@given(st.lists(st.tuples(st.sampled_from(PATHS), HOSTILE), min_size=1, max_size=3))
def test_hostile_values_anywhere_in_a_scenario_fail_only_with_project_errors(edits: list[tuple[Any, Any]]) -> None:
    raw = pickle.loads(SAMPLE)
    for path, value in edits:
        node = raw
        try:
            for key in path[:-1]:
                node = node[key]
            node[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue  # an earlier edit replaced part of this path
    _check_scenario_file(pickle.dumps(raw, protocol=4))


@pytest.mark.realdata
def test_mutated_real_files_fail_only_with_project_errors(real_files: list[Path]) -> None:
    original = min(real_files, key=lambda p: p.stat().st_size).read_bytes()  # the 415 kB Waymo file
    limits = LIMITS.model_copy(update={"max_file_bytes": 1 << 21, "max_agents": 512, "max_total_bytes": 64 * MiB,
                                       "max_alloc_bytes": 16 * MiB})  # fmt: skip

    @settings(FUZZ, max_examples=40)
    @given(mutated(original))
    def check(data: bytes) -> None:
        try:
            read_scenarionet_bytes(data, "real.pkl", limits)
        except AlignADVError as exc:
            assert "real.pkl" in str(exc)
        assert canary.CALLS == []

    check()
