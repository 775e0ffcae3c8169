"""Restricted unpickler for ScenarioNet / MetaDrive scenario pickles (never plain `pickle.load`).

A pickle can name any importable callable and have the loader call it, so loading a scenario file
from outside the project with `pickle.load` is arbitrary code execution. This module's
`RestrictedUnpickler.find_class` resolves only the globals a scenario description needs (numpy
array reconstruction, a few builtins and `collections` containers, and MetaDrive's
`ScenarioDescription`, which becomes a plain `dict`) and raises `UnsafePickleError` naming the file
and the global for anything else, before the global is imported or called. It must never fall back
to the default `find_class`, and nothing else in the project may unpickle untrusted files.
"""

from __future__ import annotations

import builtins
import collections
import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from alignadv.errors import ScenarioFormatError, UnsafePickleError


def _numpy_multiarray(name: str) -> Any:
    """`numpy._core.multiarray.<name>` (numpy >= 2) with a fallback to `numpy.core` (numpy < 2)."""
    try:
        from numpy._core import multiarray
    except ImportError:  # pragma: no cover - numpy < 2
        from numpy.core import multiarray  # type: ignore[no-redef]
    return getattr(multiarray, name)


_BUILTINS = ("int", "float", "str", "list", "dict", "tuple", "set", "frozenset", "bool", "complex", "bytes")

_MULTIARRAY = ("numpy.core.multiarray", "numpy._core.multiarray")

ALLOWED_GLOBALS: dict[tuple[str, str], Any] = {
    **{(mod, name): _numpy_multiarray(name) for mod in _MULTIARRAY for name in ("_reconstruct", "scalar")},
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("collections", "defaultdict"): collections.defaultdict,
    ("collections", "OrderedDict"): collections.OrderedDict,
    **{("builtins", name): getattr(builtins, name) for name in _BUILTINS},
    ("metadrive.scenario.scenario_description", "ScenarioDescription"): dict,
}
"""(module, name) -> the object `find_class` returns; everything else is refused."""


class RestrictedUnpickler(pickle.Unpickler):
    """A `pickle.Unpickler` that resolves only `ALLOWED_GLOBALS`; `path` names the file in errors."""

    def __init__(self, file: io.BufferedIOBase | io.BytesIO, path: str) -> None:
        super().__init__(file)
        self.path = path

    def find_class(self, module: str, name: str) -> Any:
        if module == "__builtin__":  # protocol 0-2 pickles from Python 2 tools name builtins this way
            module = "builtins"
        try:
            return ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise UnsafePickleError(self.path, f"{module}.{name}") from None


def restricted_loads(data: bytes, path: str = "<bytes>") -> Any:
    """Unpickle `data` with the allow-list; raises UnsafePickleError or ScenarioFormatError."""
    try:
        return RestrictedUnpickler(io.BytesIO(data), path).load()
    except UnsafePickleError:
        raise
    except Exception as exc:  # a corrupt stream can fail in any opcode handler; report it, never crash
        raise ScenarioFormatError(path, f"corrupt pickle ({type(exc).__name__}: {exc})") from exc


def restricted_load(path: str | Path) -> dict[str, Any]:
    """Load a scenario pickle at `path` into a plain dict (top level must be a dict).

    Raises UnsafePickleError for a forbidden global, ScenarioFormatError for an unreadable,
    truncated or non-dict file.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioFormatError(str(path), f"cannot read: {exc.strerror or exc}") from exc
    obj = restricted_loads(data, str(path))
    if not isinstance(obj, dict):
        raise ScenarioFormatError(str(path), f"top level is {type(obj).__name__}, expected a dict")
    return dict(obj)
