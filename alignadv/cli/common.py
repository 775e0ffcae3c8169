"""Helpers shared by CLI commands: consoles, progress bars that respect CI, JSON output."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from alignadv.settings import get_settings

T = TypeVar("T")

err_console = Console(stderr=True)
"""Human-facing output goes to stderr, so stdout stays clean for --json."""

EXIT_PARTIAL = 20
"""Exit code of a command that did its job but skipped some inputs (a directory import with refused files)."""


def notice(line: str) -> None:
    """One `note:` line on stderr (e.g. a stale temporary folder of a killed run that was cleaned)."""
    err_console.print(f"note: {line}", highlight=False, markup=False, soft_wrap=True)


def progress_enabled(json_output: bool = False) -> bool:
    """Progress bars only on an interactive terminal, never in CI or with --json."""
    return not json_output and not get_settings().ci and sys.stderr.isatty()


def track(items: Iterable[T], total: int, description: str, json_output: bool = False) -> Iterator[T]:
    """Iterate with a rich progress bar on stderr when `progress_enabled`."""
    if not progress_enabled(json_output):
        yield from items
        return
    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, console=err_console, transient=True) as progress:
        task = progress.add_task(description, total=total)
        for item in items:
            yield item
            progress.advance(task)


def print_json(document: Any) -> None:
    """Print exactly one JSON document on stdout."""
    sys.stdout.write(json.dumps(document, indent=2, sort_keys=True, default=_default) + "\n")
    sys.stdout.flush()


def _default(obj: Any) -> Any:
    from pathlib import Path

    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
