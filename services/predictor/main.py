"""The predictor server's app: settings in, the library connected in the lifespan, routes mounted.

`create_app(settings)` builds everything from arguments; `python -m services.predictor` runs it under uvicorn.
No work at import.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import redis
from fastapi import FastAPI

from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.predictor import PREDICTORS
from services.common.app import create_app as create_service_app
from services.common.app import redis_check
from services.common.settings import ServiceSettings
from services.predictor.api import router
from services.predictor.service import PredictorService

DESCRIPTION = (
    "Success prediction p̂(π, φ̃) over the scenario library (paper §4.3) from a registry of predictors "
    f"({', '.join(sorted(PREDICTORS))}); the coordinator turns p̂ into sampling weights W = 1 − p̂."
)


def create_app(settings: ServiceSettings) -> FastAPI:
    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        library = RedisLibrary.from_url(settings.redis_url, prefix=settings.library_prefix)
        ping = redis.Redis.from_url(settings.redis_url, socket_timeout=2, socket_connect_timeout=2)
        app.state.service = PredictorService(library)
        app.state.checks = {"redis": redis_check(ping)}
        app.state.started = True
        try:
            yield
        finally:
            app.state.started = False
            ping.close()
            library.client.close()

    app = create_service_app(
        service="predictor", title="AlignADV predictor", description=DESCRIPTION, version="1",
        settings=settings, lifespan=lifespan,
    )  # fmt: skip
    app.include_router(router)
    return app
