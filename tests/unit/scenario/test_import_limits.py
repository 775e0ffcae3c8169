"""Issue 11, case 3 and 4: imports are bounded before they allocate, and every bad file is one error naming it.

Each hostile file is a few bytes to a few MB that used to reach gigabytes, minutes or a traceback;
each must now fail fast with `LimitExceededError` (naming the file and the limit) or
`ScenarioFormatError`, while tracemalloc shows the load never came near the amount asked for.
"""

from __future__ import annotations

import pickle
import struct
import time
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from alignadv.errors import LimitExceededError, ScenarioFormatError
from alignadv.scenario.limits import DEFAULT_LIMITS, ImportLimits
from alignadv.scenario.scenarionet import read_scenarionet_file
from alignadv.scenario.scenarionet_log import parse_source_dict
from alignadv.scenario.unpickle import restricted_load, restricted_loads
from tests.unit.scenario import hostile as h

MiB = 1 << 20


SLACK = 10.0
"""Time bounds are nominal (unloaded machine) × SLACK: the machine is shared, and what matters is
seconds instead of the minutes (or gigabytes) these files used to take; memory bounds are exact."""


@contextmanager
def bounded(max_seconds: float, max_bytes: int) -> Iterator[None]:
    """The block runs within `max_seconds` × SLACK and allocates at most `max_bytes` at its peak (tracemalloc)."""
    tracemalloc.start()
    started = time.perf_counter()
    try:
        yield
    finally:
        seconds = time.perf_counter() - started
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    assert seconds < max_seconds * SLACK, f"took {seconds:.1f} s"
    assert peak < max_bytes, f"peak allocation {peak / MiB:.0f} MiB"


def refused(path: Path, limit: str, limits: ImportLimits = DEFAULT_LIMITS) -> LimitExceededError:
    with pytest.raises(LimitExceededError) as info:
        read_scenarionet_file(path, limits)
    assert info.value.path == str(path) and info.value.limit == limit
    assert str(path) in str(info.value) and limit in str(info.value) and "\n" not in str(info.value)
    return info.value


@pytest.mark.parametrize(
    "size",
    [h.integer(8 * 10**9), h.call("builtins", "int", b"G" + struct.pack(">d", 8e9))],
    ids=["int", "int-of-float"],
)
def test_a_44_byte_pickle_asking_for_8_gb_is_refused_before_allocating(tmp_path: Path, size: bytes) -> None:
    path = tmp_path / "bomb.pkl"
    path.write_bytes(h.PROTO4 + h.call("builtins", "bytes", size) + h.STOP)
    assert len(path.read_bytes()) < 64
    with bounded(1.0, 4 * MiB):
        error = refused(path, "max_alloc_bytes")
    assert error.value == 8 * 10**9


def test_shared_tracks_are_refused_by_the_agent_limit_in_seconds(tmp_path: Path) -> None:
    sd = h.sd_dict()
    track = next(iter(sd["tracks"].values()))
    sd["tracks"] = {str(i): track for i in range(100_000)}  # one memoised track, 10⁵ references: ~1.3 MB
    path = h.write_pickle(tmp_path / "tracks.pkl", sd)
    assert path.stat().st_size < 2 * MiB
    with bounded(5.0, 64 * MiB):
        error = refused(path, "max_agents")
    assert error.value == 100_000


def test_a_huge_sample_rate_is_refused_before_the_time_grid_is_built(tmp_path: Path) -> None:
    sd = h.sd_dict()
    del sd["metadata"]["ts"]
    sd["metadata"]["sample_rate"] = 1e4  # 91 frames 10⁴ s apart: 9·10⁶ frames at 10 Hz (9.7 GiB of tracks)
    with bounded(2.0, 16 * MiB):
        error = refused(h.write_pickle(tmp_path / "rate.pkl", sd), "max_frames")
    assert error.value > 9_000_000


def test_timestamps_spanning_hours_are_refused(tmp_path: Path) -> None:
    sd = h.sd_dict()
    sd["metadata"]["ts"] = np.arange(91, dtype=np.float64) * 3600.0
    refused(h.write_pickle(tmp_path / "ts.pkl", sd), "max_frames")


def _nested(depth: int) -> list[Any]:
    value: list[Any] = [0.0, 0.0]
    for _ in range(depth):
        value = [value]
    return value


def test_deeply_nested_position_lists_are_refused_not_a_recursion_error() -> None:
    sd = h.sd_dict()  # (pickle itself cannot write 10⁵ levels; the parsed dict is what the loader returns)
    next(iter(sd["tracks"].values()))["state"]["position"] = _nested(100_000)
    with bounded(5.0, 64 * MiB), pytest.raises(LimitExceededError, match="max_depth") as info:
        parse_source_dict(sd, "deep.pkl")
    assert info.value.path == "deep.pkl"


def test_shared_nested_lists_that_expand_to_gigabytes_are_refused(tmp_path: Path) -> None:
    row = [0.0] * 1000
    sd = h.sd_dict()
    next(iter(sd["tracks"].values()))["state"]["position"] = [[row] * 1000] * 1000  # 10⁹ floats = 7.45 GiB
    path = h.write_pickle(tmp_path / "wide.pkl", sd)
    assert path.stat().st_size < MiB
    with bounded(5.0, 64 * MiB):
        refused(path, "max_list_items")


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("length", float("inf"), "length: inf is not a finite integer"),
        ("length", 10**9, "max_frames"),
        ("length", "many", "length: expected an integer"),
        ("current_time_index", float("inf"), "current_time_index: inf is not a finite integer"),
        ("current_time_index", float("nan"), "current_time_index: nan is not a finite integer"),
    ],
)
def test_non_finite_and_huge_counts_are_one_line_errors(tmp_path: Path, key: str, value: Any, message: str) -> None:
    sd = h.sd_dict()
    (sd if key == "length" else sd["metadata"])[key] = value
    path = h.write_pickle(tmp_path / "count.pkl", sd)
    with pytest.raises((ScenarioFormatError, LimitExceededError), match=message) as info:
        read_scenarionet_file(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_an_empty_map_is_refused(tmp_path: Path) -> None:
    sd = h.sd_dict()
    sd["map_features"] = {}
    with pytest.raises(ScenarioFormatError, match="map_features has no lanes"):
        read_scenarionet_file(h.write_pickle(tmp_path / "nomap.pkl", sd))


def test_map_points_are_counted_before_they_are_packed(tmp_path: Path) -> None:
    sd = h.sd_dict()
    lane = next(f for f in sd["map_features"].values() if f["type"].startswith("LANE"))
    lane["polyline"] = np.zeros((10_000, 3), np.float32)
    sd["map_features"] = {str(i): lane for i in range(2_000)}  # one memoised 10⁴-point lane, 2·10³ times
    with bounded(5.0, 64 * MiB):
        error = refused(h.write_pickle(tmp_path / "map.pkl", sd), "max_map_points")
    assert error.allowed == DEFAULT_LIMITS.max_map_points


@pytest.mark.parametrize(
    ("limits", "limit"),
    [
        (ImportLimits(max_file_bytes=1000), "max_file_bytes"),
        (ImportLimits(max_agents=2), "max_agents"),
        (ImportLimits(max_frames=50), "max_frames"),
        (ImportLimits(max_map_points=5), "max_map_points"),
        (ImportLimits(max_alloc_bytes=1000), "max_alloc_bytes"),
    ],
)
def test_every_limit_is_configurable(tmp_path: Path, limits: ImportLimits, limit: str) -> None:
    path = h.write_pickle(tmp_path / "ok.pkl", h.sd_dict())
    assert read_scenarionet_file(path).id == "hostile-0"  # within the defaults
    refused(path, limit, limits)


def test_limit_overrides_parse_and_refuse_nonsense() -> None:
    assert DEFAULT_LIMITS.with_overrides(["max_agents=10_000", "max-frames=5"]).max_frames == 5
    for spec, message in (("bogus=1", "NAME=VALUE"), ("max_agents", "NAME=VALUE"), ("max_agents=x", "not an integer"),
                          ("max_agents=0", "greater than 0")):  # fmt: skip
        with pytest.raises(ScenarioFormatError, match=message):
            DEFAULT_LIMITS.with_overrides([spec])


def _list_copies(copies: int) -> bytes:
    """A 10⁴-item list memoised once, then `list(it)` called `copies` times (each call ~5 bytes)."""
    items = h.EMPTY_LIST + h.MEMOIZE + h.MARK + h.integer(7) * 10_000 + h.APPENDS
    copy = h.get(0) + h.get(1) + h.TUPLE1 + h.REDUCE
    return h.PROTO4 + h.stack_global("builtins", "list") + h.MEMOIZE + items + h.MARK + copy * copies + h.LIST + h.STOP


def test_copies_of_a_shared_list_are_charged_to_the_total_budget() -> None:
    data = _list_copies(5_000)  # 5·10³ copies of 10⁴ references: 400 MB from 75 kB
    assert len(data) < 100_000
    limits = ImportLimits(max_total_bytes=32 * MiB)
    with bounded(5.0, 64 * MiB), pytest.raises(LimitExceededError, match="max_total_bytes"):
        restricted_loads(data, "copies.pkl", limits)
    assert len(restricted_loads(_list_copies(3), "few.pkl", limits)) == 3  # a few copies are fine


def _array_builds(count: int, nbytes: int) -> bytes:
    """`count` byte-swapped float64 arrays all filled (BUILD) from ONE memoised `nbytes` state."""
    dtype = h.call("numpy", "dtype", h.unicode(">f8"), h.FALSE, h.TRUE) + h.MEMOIZE
    shape = h.MARK + h.integer(nbytes // 8) + h.TUPLE + h.MEMOIZE
    data = np.arange(nbytes // 8, dtype=">f8").tobytes()
    state = h.MARK + h.integer(1) + h.get(1) + h.get(0) + h.FALSE + h.binbytes(data) + h.TUPLE + h.MEMOIZE
    one = h.call("numpy._core.multiarray", "_reconstruct", h.stack_global("numpy", "ndarray"), h.get(1), b"C\x01b")
    one += h.get(2) + h.BUILD
    body = dtype + h.POP + shape + h.POP + state + h.POP  # all three stay in the memo
    return h.PROTO4 + body + h.MARK + one * count + h.LIST + h.STOP


def test_arrays_filled_from_one_shared_state_are_charged_each_time() -> None:
    ok = restricted_loads(_array_builds(2, 4096), "two.pkl")
    assert len(ok) == 2 and ok[0].shape == (512,) and ok[1].tolist() == list(range(512))
    data = _array_builds(1_000, MiB)  # 1000 byte-swapped copies of one 1 MiB state: 1 GB from 1 MB
    with bounded(10.0, 80 * MiB), pytest.raises(LimitExceededError, match="max_total_bytes"):
        restricted_loads(data, "swapped.pkl", ImportLimits(max_total_bytes=32 * MiB))


def test_a_dtype_changed_after_its_array_was_built_does_not_resize_the_array() -> None:
    """numpy lets BUILD resize a string dtype in place; the loaded array keeps its own dtype."""
    dtype = h.call("numpy", "dtype", h.unicode("U"), h.FALSE, h.TRUE) + h.MEMOIZE

    def dtype_state(itemsize: int) -> bytes:
        return (
            h.MARK
            + h.integer(3)
            + h.unicode("<")
            + h.NONE * 3
            + h.integer(itemsize)
            + h.integer(4)
            + h.integer(8)
            + h.TUPLE
        )

    array = h.call("numpy._core.multiarray", "_reconstruct", h.stack_global("numpy", "ndarray"),
                   h.MARK + h.integer(0) + h.TUPLE, b"C\x01b")  # fmt: skip
    fill = h.MARK + h.integer(1) + h.MARK + h.integer(2) + h.TUPLE + h.get(0) + h.FALSE
    fill += h.binbytes("ab".encode("utf-32-le") + "cd".encode("utf-32-le")) + h.TUPLE + h.BUILD
    data = h.PROTO4 + dtype + dtype_state(8) + h.BUILD + array + fill + h.get(0) + dtype_state(4000) + h.BUILD
    data += h.TUPLE2 + h.STOP
    loaded, _ = restricted_loads(data, "resize.pkl")
    assert loaded.dtype.itemsize == 8 and loaded.nbytes == 16 and list(loaded) == ["ab", "cd"]


@pytest.mark.parametrize(
    "payload",
    [
        h.PROTO4 + h.call("numpy", "dtype", h.unicode("O"), h.FALSE, h.TRUE) + h.STOP,
        h.PROTO4 + h.call("numpy", "ndarray", h.MARK + h.integer(10**10) + h.TUPLE) + h.STOP,
        h.PROTO4
        + h.call("numpy._core.multiarray", "_reconstruct", h.stack_global("builtins", "dict"), h.NONE, h.NONE)
        + h.STOP,
        h.PROTO4 + h.call("builtins", "str", h.EMPTY_LIST) + h.STOP,
    ],
    ids=["object-dtype", "ndarray-10e10", "reconstruct-non-array", "str-of-container"],
)
def test_allowed_globals_cannot_be_misused(payload: bytes) -> None:
    with bounded(1.0, 4 * MiB), pytest.raises((ScenarioFormatError, LimitExceededError)) as info:
        restricted_loads(payload, "misuse.pkl")
    assert "misuse.pkl" in str(info.value)


def test_an_oversized_file_is_refused_before_it_is_read(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = h.write_pickle(tmp_path / "big.pkl", {"id": "x", "blob": b"\x00" * 5000})
    read: list[Path] = []
    real_read: Callable[[Path], bytes] = Path.read_bytes
    monkeypatch.setattr(Path, "read_bytes", lambda self: read.append(self) or real_read(self))
    with pytest.raises(LimitExceededError, match="max_file_bytes"):
        restricted_load(path, ImportLimits(max_file_bytes=4096))
    assert read == []


def test_pickle_protocol_detail_is_stable() -> None:
    """The opcode helpers above produce what `pickle` itself would (guards against a test typo)."""
    assert restricted_loads(h.PROTO4 + h.call("builtins", "list", h.MARK + h.integer(1) + h.integer(2) + h.TUPLE)
                            + h.STOP) == [1, 2]  # fmt: skip
    assert pickle.loads(h.PROTO4 + h.integer(2**40) + h.STOP) == 2**40
