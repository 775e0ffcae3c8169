"""Worker processes that never outlive the process that started them.

A `ProcessPoolExecutor` worker blocks on its call-queue pipe; when the parent is killed (SIGKILL,
OOM killer) nobody closes that pipe, so the worker waits forever. `die_with_parent`, the pool's
initializer, starts a daemon thread in each worker that ends it (`os._exit`) within
`POLL_S` seconds of the parent's death, noticed as a change of the parent pid. No other effect.
"""

from __future__ import annotations

import os
import threading
import time

POLL_S = 0.2
"""Seconds between two checks of the parent pid."""


def _watch(parent_pid: int) -> None:
    while os.getppid() == parent_pid:
        time.sleep(POLL_S)
    os._exit(1)


def die_with_parent(parent_pid: int) -> None:
    """Pool initializer (`initargs=(os.getpid(),)`): end this worker when `parent_pid` is gone."""
    if os.getppid() != parent_pid:  # the parent died before this worker even started
        os._exit(1)
    threading.Thread(target=_watch, args=(parent_pid,), name="die-with-parent", daemon=True).start()
