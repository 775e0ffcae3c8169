"""Restricted unpickler for ScenarioNet / MetaDrive scenario pickles (never plain `pickle.load`).

A pickle can name any importable callable and have the loader call it, so loading a scenario file
from outside the project with `pickle.load` is arbitrary code execution. This module's
`RestrictedUnpickler.find_class` resolves only the globals a scenario description needs (numpy
array reconstruction, a few builtins and `collections` containers, and MetaDrive's
`ScenarioDescription`, which becomes a plain `dict`) and raises `UnsafePickleError` naming the file
and the global for anything else, before the global is imported or called. It must never fall back
to the default `find_class`, and nothing else in the project may unpickle untrusted files.

Even allowed globals can be asked to allocate without bound, so what `find_class` hands out are
the size-checking guards of `unpickle_guards.py`, charged to one `Budget` per load (`ImportLimits`:
`max_alloc_bytes` per call, `max_total_bytes` per file); files over `max_file_bytes` are refused
before they are read. (The C unpickler reserves memory for a length-prefixed bytes opcode before
reading it; a claim beyond the file's end fails at once, the untouched reservation is never
committed, and every byte actually stored is bounded by the file size.)
"""

from __future__ import annotations

import io
import os
import pickle
from pathlib import Path
from typing import Any

from alignadv.errors import AlignADVError, ScenarioFormatError, UnsafePickleError
from alignadv.scenario.limits import DEFAULT_LIMITS, ImportLimits, check_count, describe_exception
from alignadv.scenario.unpickle_guards import Budget, DescriptionDict, guarded_globals

ALLOWED_GLOBALS: frozenset[tuple[str, str]] = frozenset(guarded_globals(Budget("<allow-list>", DEFAULT_LIMITS)))
"""The (module, name) pairs `find_class` resolves (to their guards); everything else is refused."""


class RestrictedUnpickler(pickle.Unpickler):
    """A `pickle.Unpickler` that resolves only `ALLOWED_GLOBALS`; `path` names the file in errors."""

    def __init__(self, file: io.BufferedIOBase | io.BytesIO, path: str, limits: ImportLimits = DEFAULT_LIMITS) -> None:
        super().__init__(file)
        self.path = path
        self.budget = Budget(path, limits)
        self._globals = guarded_globals(self.budget)

    def find_class(self, module: str, name: str) -> Any:
        if module == "__builtin__":  # protocol 0-2 pickles from Python 2 tools name builtins this way
            module = "builtins"
        try:
            return self._globals[(module, name)]
        except KeyError:
            raise UnsafePickleError(self.path, f"{module}.{name}") from None

    def persistent_load(self, pid: Any) -> Any:
        raise ScenarioFormatError(self.path, "persistent ids are not allowed")

    def load(self) -> Any:
        token = self.budget.activate()
        try:
            return super().load()
        finally:
            self.budget.reset(token)


def restricted_loads(data: bytes, path: str = "<bytes>", limits: ImportLimits = DEFAULT_LIMITS) -> Any:
    """Unpickle `data` with the allow-list and limits.

    Raises UnsafePickleError (forbidden global), LimitExceededError (over a limit) or
    ScenarioFormatError (anything else wrong with the stream); never anything else.
    """
    check_count(path, "file size in bytes", len(data), "max_file_bytes", limits)
    try:
        obj = RestrictedUnpickler(io.BytesIO(data), path, limits).load()
    except AlignADVError:
        raise
    except Exception as exc:  # a corrupt stream can fail in any opcode handler; report it, never crash
        raise ScenarioFormatError(path, f"corrupt pickle ({describe_exception(exc)})") from exc
    return dict(obj) if type(obj) is DescriptionDict else obj


def restricted_loads_dict(data: bytes, path: str = "<bytes>", limits: ImportLimits = DEFAULT_LIMITS) -> dict[str, Any]:
    """`restricted_loads` for a scenario description: the top level must be a dict."""
    obj = restricted_loads(data, path, limits)
    if not isinstance(obj, dict):
        raise ScenarioFormatError(path, f"top level is {type(obj).__name__}, expected a dict")
    return dict(obj)


def restricted_load(path: str | Path, limits: ImportLimits = DEFAULT_LIMITS) -> dict[str, Any]:
    """Load a scenario pickle at `path` into a plain dict (top level must be a dict).

    Raises UnsafePickleError for a forbidden global, LimitExceededError for a file over a limit,
    ScenarioFormatError for an unreadable, truncated or non-dict file.
    """
    path = Path(path)
    try:
        size = os.stat(path).st_size
        check_count(str(path), "file size in bytes", size, "max_file_bytes", limits)
        data = path.read_bytes()
    except OSError as exc:
        raise ScenarioFormatError(str(path), f"cannot read: {exc.strerror or exc}") from exc
    return restricted_loads_dict(data, str(path), limits)
