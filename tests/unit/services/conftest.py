"""What the server app tests share: three synthesised scenes, per-test settings on the session's real Redis
(a fresh key prefix each), and a library holding the scenes as training bases."""

from __future__ import annotations

import uuid
from typing import Any

import pytest

from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.scenario.synth.generate import synthesize
from alignadv.scenario.types import Scenario
from services.common.settings import ServiceSettings


def service_settings(url: str, **kw: Any) -> ServiceSettings:
    """Settings for one test: Redis at `url`, a key prefix of its own, `kw` on top."""
    return ServiceSettings(redis_url=url, library_prefix=f"t-{uuid.uuid4().hex[:10]}:", **kw)


@pytest.fixture(scope="module")
def scenes() -> list[Scenario]:
    return synthesize(3, seed=0)


@pytest.fixture
def settings(redis_server: Any) -> ServiceSettings:
    return service_settings(redis_server.url)


@pytest.fixture
def library(settings: ServiceSettings, scenes: list[Scenario]) -> RedisLibrary:
    lib = RedisLibrary.from_url(settings.redis_url, prefix=settings.library_prefix)
    for s in scenes:
        lib.add_base(s, "train")
    return lib
