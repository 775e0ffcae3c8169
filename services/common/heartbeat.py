"""Liveness of the services that have no HTTP port (evaluator workers, coordinator, learner).

Each such process sets `{prefix}heartbeat:{service}:{name}` with a short TTL every few seconds; the launcher's
health wait and status table read them (`alive`). HTTP services answer `/healthz` instead.
"""

from __future__ import annotations

import contextlib
import json
import os
import threading
import time
from collections.abc import Callable
from typing import Any

import redis

TTL_S = 10


def key(prefix: str, service: str, name: str) -> str:
    return f"{prefix}heartbeat:{service}:{name}"


def beat(client: redis.Redis, prefix: str, service: str, name: str, **status: Any) -> None:
    """One heartbeat (JSON status: pid, time and what the caller adds)."""
    doc = {"pid": os.getpid(), "time": time.time(), **status}
    client.set(key(prefix, service, name), json.dumps(doc), ex=TTL_S)


def alive(client: redis.Redis, prefix: str, service: str) -> dict[str, dict[str, Any]]:
    """Name -> last status of every live process of `service`."""
    out: dict[str, dict[str, Any]] = {}
    for k in client.scan_iter(match=key(prefix, service, "*")):
        raw = client.get(k)
        if raw is not None:
            out[k.decode().rsplit(":", 1)[-1]] = json.loads(raw)
    return out


class Heartbeat:
    """A daemon thread beating every `every_s` with the status `status()` returns (errors are retried)."""

    def __init__(self, client: redis.Redis, prefix: str, service: str, name: str, every_s: float = 2.0,
                 status: Callable[[], dict[str, Any]] | None = None) -> None:  # fmt: skip
        self.client, self.prefix, self.service, self.name, self.every_s = client, prefix, service, name, every_s
        self.status: Callable[[], dict[str, Any]] = status or dict
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"heartbeat-{service}", daemon=True)

    def start(self) -> Heartbeat:
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.is_set():
            with contextlib.suppress(redis.RedisError):  # Redis restarting: beat again next time
                beat(self.client, self.prefix, self.service, self.name, **self.status())
            self._stop.wait(self.every_s)

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(redis.RedisError):
            self.client.delete(key(self.prefix, self.service, self.name))
