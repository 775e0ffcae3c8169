"""The predictor server's app: settings in, the library connected in the lifespan, routes mounted.

`create_app(settings)` builds everything from arguments; `python -m services.predictor` runs it under uvicorn.
No work at import.
"""

from __future__ import annotations

from fastapi import FastAPI

from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.predictor import PREDICTORS
from services.common.app import Check, library_lifespan
from services.common.app import create_app as create_service_app
from services.common.settings import ServiceSettings
from services.predictor.api import router
from services.predictor.service import PredictorService

DESCRIPTION = (
    "Success prediction p̂(π, φ̃) over the scenario library (paper §4.3) from a registry of predictors "
    f"({', '.join(sorted(PREDICTORS))}); the coordinator turns p̂ into sampling weights W = 1 − p̂."
)


def create_app(settings: ServiceSettings) -> FastAPI:
    def setup(app: FastAPI, library: RedisLibrary, checks: dict[str, Check]) -> None:
        app.state.service = PredictorService(library)

    app = create_service_app(
        service="predictor", title="AlignADV predictor", description=DESCRIPTION, version="1",
        settings=settings, lifespan=library_lifespan(settings, setup),
    )  # fmt: skip
    app.include_router(router)
    return app
