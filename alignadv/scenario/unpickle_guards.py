"""The constructors the restricted unpickler hands out, each checking sizes before it allocates.

A pickle calls the globals it names (REDUCE, INST/OBJ, NEWOBJ, BUILD). Even allowed ones can be
asked to allocate without bound: `bytes(8 * 10**9)`, `list(x)` of a shared 10⁵-item list repeated
10⁵ times, an array whose BUILD state reuses one memoised megabyte a million times. So the
unpickler never hands out `bytes`, `str`, `list`, `dict`, `numpy.ndarray`, ... themselves but the
guards below: each computes what the call will allocate, refuses it over `max_alloc_bytes`, and
charges it to the load's `Budget` (`max_total_bytes` over one file), raising `LimitExceededError`
before anything is built. `int`, `float`, `bool` and `complex` are bounded by Python itself and
handed out as they are. This module must never import or call anything a file names.
"""

from __future__ import annotations

import builtins
import collections
import contextvars
from collections.abc import Callable
from typing import Any

import numpy as np

from alignadv.errors import ScenarioFormatError
from alignadv.scenario.limits import ImportLimits, check_count

try:
    from numpy._core.multiarray import scalar as _SCALAR
except ImportError:  # pragma: no cover - numpy < 2
    from numpy.core.multiarray import scalar as _SCALAR  # type: ignore[no-redef]

ARRAY_KINDS = "biufcUS"
"""dtype kinds an unpickled array may have: bool, integers, floats, complex, strings (never objects)."""
_ACTIVE: contextvars.ContextVar[Budget | None] = contextvars.ContextVar("alignadv_unpickle_budget", default=None)


class Budget:
    """Bytes one load has built so far; `charge` refuses a call over the limits before it runs."""

    def __init__(self, path: str, limits: ImportLimits) -> None:
        self.path, self.limits, self.total = path, limits, 0
        self._max_alloc, self._max_total = limits.max_alloc_bytes, limits.max_total_bytes

    def charge(self, what: str, nbytes: int) -> None:
        self.total += nbytes
        if nbytes > self._max_alloc or self.total > self._max_total:  # the fast path is two comparisons
            check_count(self.path, f"{what} needs bytes", nbytes, "max_alloc_bytes", self.limits)
            check_count(self.path, "unpickled objects need bytes in all", self.total, "max_total_bytes", self.limits)

    def activate(self) -> contextvars.Token[Budget | None]:
        """Make this the budget `GuardedArray` charges (per thread / context) until `reset`."""
        return _ACTIVE.set(self)

    @staticmethod
    def reset(token: contextvars.Token[Budget | None]) -> None:
        _ACTIVE.reset(token)


_CANONICAL: dict[str, np.dtype[Any]] = {}
"""dtype.str -> a canonical dtype of an allowed kind (structured / sub-array dtypes have str '|V…')."""


def _dtype(value: Any, path: str, what: str) -> np.dtype[Any]:
    """A canonical dtype of an allowed kind (never the memoised object a later BUILD may change)."""
    if not isinstance(value, np.dtype):
        raise ScenarioFormatError(path, f"{what}: dtype is {type(value).__name__}, not a numpy dtype")
    key = value.str
    out = _CANONICAL.get(key)
    if out is None:
        if value.kind not in ARRAY_KINDS or value.hasobject or value.fields is not None or value.subdtype is not None:
            raise ScenarioFormatError(path, f"{what}: arrays of dtype {key!r} are not allowed")
        out = _CANONICAL.setdefault(key, np.dtype(key))
    return out


def _as_dtype(value: Any, path: str, what: str) -> np.dtype[Any]:
    """A dtype given as a dtype, a short type code (str / bytes) or None (float64)."""
    if value is None:
        return np.dtype(np.float64)
    if isinstance(value, np.dtype):
        return value
    if isinstance(value, str | bytes) and len(value) <= 16:
        try:
            return np.dtype(value.decode("ascii") if isinstance(value, bytes) else value)
        except (TypeError, ValueError, UnicodeDecodeError):
            pass
    raise ScenarioFormatError(path, f"{what}: {type(value).__name__} is not a dtype")


def _nbytes(shape: Any, itemsize: int, path: str, what: str) -> tuple[tuple[int, ...], int]:
    """(shape as a tuple, bytes an array of it needs); shape must be non-negative ints, at most 32 of them."""
    dims = (shape,) if type(shape) is int else shape
    if type(dims) is not tuple or len(dims) > 32:
        raise ScenarioFormatError(path, f"{what}: shape {type(shape).__name__} is not a tuple of ints")
    nbytes = itemsize
    for n in dims:
        if type(n) is not int or n < 0:
            raise ScenarioFormatError(path, f"{what}: invalid shape dimension {n!r}")
        nbytes *= n
    return dims, nbytes


_NEW = np.ndarray.__new__
_SETSTATE = np.ndarray.__setstate__
_INT8 = np.dtype(np.int8)


class GuardedArray(np.ndarray):
    """`numpy.ndarray` as the restricted unpickler builds it: size checks before every allocation.

    `__setstate__` (the pickle BUILD step that fills an array) checks the dtype and charges
    shape × itemsize to the active `Budget` first; `__reduce__` pickles it as a plain ndarray.
    """

    def __new__(cls, shape: Any = (0,), dtype: Any = None) -> GuardedArray:
        budget = _ACTIVE.get()
        path = budget.path if budget else "<pickle>"
        dt = _dtype(_as_dtype(dtype, path, "ndarray()"), path, "ndarray()")
        dims, nbytes = _nbytes(shape, dt.itemsize, path, "ndarray()")
        if budget is not None:
            budget.charge("ndarray()", nbytes)
        return super().__new__(cls, dims, dt)

    def __setstate__(self, state: Any) -> None:
        budget = _ACTIVE.get()
        if budget is None:
            return _SETSTATE(self, state)
        if type(state) is not tuple or len(state) not in (4, 5):
            raise ScenarioFormatError(budget.path, "array state is not a 4- or 5-tuple")
        # the array gets its own canonical dtype: numpy lets a later BUILD resize a shared string dtype
        dt = _dtype(state[-3], budget.path, "array state")
        _, nbytes = _nbytes(state[-4], dt.itemsize, budget.path, "array state")
        budget.charge("array data", nbytes)
        return _SETSTATE(self, (*state[:-3], dt, *state[-2:]))

    def __reduce__(self) -> Any:
        return np.asarray(self).__reduce__()


class DescriptionDict(dict):
    """MetaDrive's `ScenarioDescription` (a dict subclass) as loaded: a dict whose copy is charged."""

    def __init__(self, *args: Any) -> None:
        budget = _ACTIVE.get()
        if budget is not None and args:
            budget.charge("ScenarioDescription()", 64 * _length(args[0], budget.path, "ScenarioDescription()"))
        super().__init__(*args)

    def __reduce__(self) -> Any:
        return (dict, (dict(self),))


def _length(value: Any, path: str, what: str) -> int:
    try:
        return len(value)
    except TypeError:
        raise ScenarioFormatError(path, f"{what}: argument {type(value).__name__} has no length") from None


def _text_cost(value: Any, path: str, what: str) -> int:
    if isinstance(value, str | bytes | bytearray):
        return 4 * len(value) + 64
    if isinstance(value, int | float | bool | complex) or value is None:
        return 64
    raise ScenarioFormatError(path, f"{what}: argument {type(value).__name__} is not text or a number")


def guarded_globals(budget: Budget) -> dict[tuple[str, str], Any]:
    """(module, name) -> the object `find_class` returns, for the allow-list (see the module docstring)."""
    path = budget.path

    def container(real: type, per_item: int) -> Callable[..., Any]:
        def build(*args: Any) -> Any:
            if args:
                budget.charge(f"{real.__name__}()", per_item * _length(args[0], path, f"{real.__name__}()") + 64)
            return real(*args)

        return build

    def make_bytes(value: Any = b"", *rest: Any) -> bytes:
        if isinstance(value, int) and not isinstance(value, bool):
            cost = value
        else:
            cost = _length(value, path, "bytes()") * (4 if isinstance(value, str) else 1)
        budget.charge("bytes()", max(cost, 0))
        return builtins.bytes(value, *rest)

    def make_str(value: Any = "", *rest: Any) -> str:
        budget.charge("str()", _text_cost(value, path, "str()"))
        return builtins.str(value, *rest)

    def make_dtype(spec: Any, align: Any = False, copy: Any = True) -> np.dtype[Any]:
        if not isinstance(spec, str) or len(spec) > 16:
            raise ScenarioFormatError(path, f"numpy.dtype(): spec {type(spec).__name__} is not a short type code")
        out = np.dtype(spec, bool(align), True)  # always a copy: a later BUILD may only change this one
        if out.kind not in ARRAY_KINDS:
            raise ScenarioFormatError(path, f"numpy.dtype(): dtype {spec!r} is not allowed")
        budget.charge("numpy.dtype()", 256)
        return out

    def reconstruct(cls: Any, shape: Any, dtype: Any) -> GuardedArray:
        if cls is not GuardedArray:
            raise ScenarioFormatError(path, "numpy _reconstruct(): class is not numpy.ndarray")
        if shape == (0,) and dtype == b"b":  # what numpy's own pickles always ask for: an empty stub
            return _NEW(GuardedArray, (0,), _INT8)
        return GuardedArray.__new__(GuardedArray, shape, dtype)

    def scalar(dtype: Any, *args: Any) -> Any:
        dt = _dtype(dtype, path, "numpy scalar()")
        budget.charge("numpy scalar()", dt.itemsize + 64)
        return _SCALAR(dt, *args)

    builders = {
        "list": container(builtins.list, 8),
        "tuple": container(builtins.tuple, 8),
        "set": container(builtins.set, 64),
        "frozenset": container(builtins.frozenset, 64),
        "dict": container(builtins.dict, 64),
    }
    real_types: dict[Any, Any] = {f: getattr(builtins, n) for n, f in builders.items()}
    real_types |= {make_bytes: builtins.bytes, make_str: builtins.str}

    def defaultdict(factory: Any = None, *args: Any) -> collections.defaultdict[Any, Any]:
        if args:
            budget.charge("defaultdict()", 64 * _length(args[0], path, "defaultdict()") + 64)
        return collections.defaultdict(real_types.get(factory, factory), *args)

    out: dict[tuple[str, str], Any] = {
        ("numpy", "ndarray"): GuardedArray,
        ("numpy", "dtype"): make_dtype,
        ("collections", "defaultdict"): defaultdict,
        ("collections", "OrderedDict"): container(collections.OrderedDict, 64),
        ("metadrive.scenario.scenario_description", "ScenarioDescription"): DescriptionDict,
        **{("builtins", n): getattr(builtins, n) for n in ("int", "float", "bool", "complex")},
        **{("builtins", n): f for n, f in builders.items()},
        ("builtins", "bytes"): make_bytes,
        ("builtins", "str"): make_str,
    }
    for module in ("numpy.core.multiarray", "numpy._core.multiarray"):  # numpy < 2 / >= 2 paths
        out[(module, "_reconstruct")] = reconstruct
        out[(module, "scalar")] = scalar
    return out
