"""The embedded redis-server (alignadv.curriculum.redis_server) started from relative paths, as
`alignadv up --run-dir runs/x` does."""

from __future__ import annotations

from pathlib import Path

import pytest
import redis

from alignadv.curriculum.redis_server import EmbeddedRedis


def test_relative_data_dir_and_log_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    with EmbeddedRedis(Path("run/redis"), log_file=Path("run/logs/redis.log")) as server:
        client = redis.Redis.from_url(server.url)
        assert client.set("k", "v")
        assert client.get("k") == b"v"
    assert (tmp_path / "run/redis").is_dir()
    assert "Ready to accept connections" in (tmp_path / "run/logs/redis.log").read_text()
