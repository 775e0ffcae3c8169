"""Import limits: how much a scenario file from outside may ask for, checked before it is allocated.

A scenario file is untrusted input (soon uploaded over the network): a 44-byte pickle can ask for
8 GB, 1 MB of shared references can expand into 10⁵ tracks, a `sample_rate` can ask for a 9 GiB
time grid. `ImportLimits` bounds every quantity the importer allocates from a file — file size,
agents, frames (source and resampled), map points, nesting depth of point lists, the size of any
one allocation and the total the unpickler may build — and each check runs *before* the array or
object is created, raising `LimitExceededError` that names the file, the limit and the value.
The helpers here (`numeric_array`, `text`) are how the importer turns untrusted values into arrays
and strings: bounded, iterative, never recursing into the input. This module never does I/O.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from alignadv.errors import LimitExceededError, ScenarioFormatError

MiB = 1 << 20


class ImportLimits(BaseModel):
    """Bounds on one imported file (defaults: ~50× the largest real Waymo / nuScenes file)."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)

    max_file_bytes: int = Field(default=256 * MiB, gt=0)
    """Size of one scenario file (a .pkl or .pb; the largest real file is 4 MB)."""
    max_agents: int = Field(default=4096, gt=0)
    """Tracks (agents and static objects) of one scenario (real: ≤ 226)."""
    max_frames: int = Field(default=20_000, gt=0)
    """Frames of one log, at the source rate and after resampling to 10 Hz (20 000 = 33 min)."""
    max_map_points: int = Field(default=2_000_000, gt=0)
    """Points over all map polylines and polygons (real: ≤ 64 k)."""
    max_depth: int = Field(default=8, gt=0)
    """Nesting depth of a list value the importer converts (a polyline as lists is depth 2)."""
    max_list_items: int = Field(default=1_000_000, gt=0)
    """Items of one list value the importer converts to an array, shared references counted each
    time (a list costs a Python step per item; real files have ≤ 64 k in all)."""
    max_alloc_bytes: int = Field(default=256 * MiB, gt=0)
    """Bytes of any one array or object built from the file (checked before it is allocated)."""
    max_total_bytes: int = Field(default=512 * MiB, gt=0)
    """Bytes the unpickler may build in all from one file (shared references count each time)."""

    def with_overrides(self, specs: list[str]) -> ImportLimits:
        """This set with `NAME=VALUE` overrides (e.g. "max_agents=10000"); raises ScenarioFormatError."""
        changes: dict[str, int] = {}
        for spec in specs:
            name, sep, value = spec.partition("=")
            name = name.strip().replace("-", "_")
            if not sep or name not in type(self).model_fields:
                names = ", ".join(type(self).model_fields)
                raise ScenarioFormatError("--limit", f"'{spec}' is not NAME=VALUE with NAME one of {names}")
            try:
                changes[name] = int(value.strip().replace("_", ""))
            except ValueError:
                raise ScenarioFormatError("--limit", f"'{spec}': {value!r} is not an integer") from None
        try:
            return type(self).model_validate(self.model_dump() | changes)
        except ValidationError as exc:
            first = exc.errors()[0]
            raise ScenarioFormatError("--limit", f"{first['loc'][0]}: {first['msg']}") from None


DEFAULT_LIMITS = ImportLimits()


def check_count(path: str, what: str, value: int, limit: str, limits: ImportLimits) -> None:
    """Raise LimitExceededError when `value` > `limits.<limit>`."""
    allowed = int(getattr(limits, limit))
    if value > allowed:
        raise LimitExceededError(path, what, int(value), limit, allowed)


def check_alloc(path: str, what: str, shape: tuple[int, ...], itemsize: int, limits: ImportLimits) -> None:
    """Refuse, before allocating, an array of `shape` × `itemsize` bytes over `max_alloc_bytes`."""
    count = 1
    for n in shape:
        if n < 0:
            raise ScenarioFormatError(path, f"{what}: negative dimension in shape {shape}")
        count *= int(n)
    check_count(path, f"{what} ({'×'.join(map(str, shape)) or '1'} × {itemsize} B) needs bytes",
                count * int(itemsize), "max_alloc_bytes", limits)  # fmt: skip


_NUMBER = (int, float, bool, np.integer, np.floating, np.bool_)
_PLAIN_NUMBERS = frozenset({int, float, bool, np.float64, np.float32, np.int64, np.int32, np.bool_})


def _list_extent(value: Any, where: str, path: str, limits: ImportLimits, itemsize: int) -> None:
    """Walk nested lists/tuples iteratively: depth ≤ max_depth, items ≤ max_list_items and
    items × itemsize ≤ max_alloc_bytes, leaves numbers. Shared references count every time
    (np.asarray would copy each), and every node's size is checked before its items are looked at,
    so the walk costs at most max_list_items steps.
    """
    stack: list[tuple[Any, int]] = [(value, 1)]
    items = 0
    while stack:
        node, depth = stack.pop()
        check_count(path, f"{where}: list nesting depth", depth, "max_depth", limits)
        items += len(node)
        check_count(path, f"{where}: list items", items, "max_list_items", limits)
        check_count(path, f"{where}: nested lists need bytes", items * itemsize, "max_alloc_bytes", limits)
        if set(map(type, node)) <= _PLAIN_NUMBERS:  # a row of numbers: nothing to descend into (C speed)
            continue
        for item in node:
            if isinstance(item, list | tuple):
                stack.append((item, depth + 1))
            elif isinstance(item, np.ndarray) and item.dtype.kind in "biuf":
                items += item.size
            elif not isinstance(item, _NUMBER):
                raise ScenarioFormatError(path, f"{where}: not numeric ({type(item).__name__} in a list)")


def numeric_array(value: Any, dtype: Any, where: str, path: str, limits: ImportLimits) -> NDArray[Any]:
    """An untrusted value (array, nested lists of numbers, or a number) as an array of `dtype`.

    Checks the result's size against `max_alloc_bytes` before converting; nested lists are walked
    (bounded, see `_list_extent`); anything else (dicts, strings, objects) is a ScenarioFormatError.
    """
    itemsize = _ITEMSIZE.get(dtype) or np.dtype(dtype).itemsize
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "biuf":
            raise ScenarioFormatError(path, f"{where}: array of dtype {value.dtype} is not numeric")
        if value.size * itemsize > limits.max_alloc_bytes:  # (the common case costs one comparison)
            check_alloc(path, where, value.shape, itemsize, limits)
    elif isinstance(value, list | tuple):
        _list_extent(value, where, path, limits, itemsize)
    elif not isinstance(value, _NUMBER) and value is not None:
        raise ScenarioFormatError(path, f"{where}: expected numbers, got {type(value).__name__}")
    try:
        return np.asarray(value, dtype=dtype)
    except (TypeError, ValueError, OverflowError) as exc:
        raise ScenarioFormatError(path, f"{where}: not a numeric array ({' '.join(str(exc).split())[:200]})") from exc


_ITEMSIZE: dict[Any, int] = {np.float64: 8, np.float32: 4, np.int64: 8, np.int32: 4, np.int8: 1, np.bool_: 1}

MAX_TEXT = 10_000
"""Characters of one text value (an id, a type name, a metadata entry) taken from a file."""


def text(value: Any, where: str, path: str) -> str:
    """A scalar from a file (str, int, float, bool, numpy scalar) as a str of at most MAX_TEXT characters.

    Containers are refused: `str()` of a shared or deeply nested structure can take unbounded time.
    """
    if type(value) is str and len(value) <= MAX_TEXT:  # the common case
        return value
    if isinstance(value, np.generic | np.ndarray) and np.ndim(value) == 0:
        value = value.item()
    if isinstance(value, bytes):
        value = value.decode("utf-8", errors="replace")
    if not isinstance(value, str | int | float | bool):
        raise ScenarioFormatError(path, f"{where}: expected a name or number, got {type(value).__name__}")
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 64:
        raise ScenarioFormatError(path, f"{where}: integer of {value.bit_length()} bits")
    out = str(value)
    if len(out) > MAX_TEXT:
        raise ScenarioFormatError(path, f"{where}: {len(out):,} characters (more than {MAX_TEXT:,})")
    return out


def as_int(value: Any, where: str, path: str) -> int:
    """A finite integral number from a file (int, integral float or numpy scalar) as int."""
    if isinstance(value, np.generic) and np.ndim(value) == 0:
        value = value.item()
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioFormatError(path, f"{where}: expected an integer, got {type(value).__name__}")
    if isinstance(value, float) and (not np.isfinite(value) or value != int(value)):
        raise ScenarioFormatError(path, f"{where}: {value!r} is not a finite integer")
    if abs(int(value)) > 2**62:
        raise ScenarioFormatError(path, f"{where}: {int(value)} is out of range")
    return int(value)


def describe_exception(exc: BaseException, width: int = 300) -> str:
    """`type: message` of an unexpected exception on one line, at most `width` characters; never raises
    (the message of an exception about hostile data can itself be unprintable or deeply nested)."""
    try:
        text = str(exc)
    except Exception:  # a __str__ that fails must not replace the error being reported
        text = "(message could not be printed)"
    return f"{type(exc).__name__}: {' '.join(text.split())[:width]}"
