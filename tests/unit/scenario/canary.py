"""A function that records every call: the fuzz suite names it in pickles, and it must never run."""

from __future__ import annotations

CALLS: list[tuple[object, ...]] = []


def trip(*args: object) -> None:
    CALLS.append(args)
