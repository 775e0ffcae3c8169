"""The generator server's app: settings and config in, the model loaded once in the lifespan, routes mounted.

`create_app(settings, config)` builds everything from arguments (tests pass their own Redis prefix and
`evaluation="inprocess"`); `python -m services.generator` runs it under uvicorn. No work at import.
"""

from __future__ import annotations

import logging
from typing import Any

import redis
from fastapi import FastAPI

from alignadv.curriculum.redis_library import RedisLibrary
from services.common.app import Check, library_lifespan
from services.common.app import create_app as create_service_app
from services.common.settings import ServiceSettings
from services.generator.api import router
from services.generator.config import GeneratorConfig
from services.generator.service import GeneratorService

log = logging.getLogger("alignadv.services.generator")
DESCRIPTION = (
    "Adversarial scenario generation (paper §4.2): K candidate futures of a scenario's adversary, the "
    "experts' solvability verdicts (evaluator pool), CAT's choice against the ego prior; the chosen variant "
    "is stored in the scenario library (N_max = 5 per base, oldest evicted)."
)


def _pool(client: redis.Redis, settings: ServiceSettings, config: GeneratorConfig) -> tuple[Any, Check]:
    """The evaluator pool's `evaluate` (the signature of `expert.evaluate.evaluate`) and its readiness check."""
    from services.common.eval_pool import EvalPoolClient

    pool = EvalPoolClient(client, settings.library_prefix, config.eval_timeout_s)

    def check() -> str | None:
        return None if pool.workers_alive() > 0 else "no evaluator worker alive (start python -m services.evaluator)"

    return pool.evaluate, check


def create_app(settings: ServiceSettings, config: GeneratorConfig) -> FastAPI:
    extra: dict[type[BaseException], int] = {}
    if config.evaluation == "pool":  # no verdict from the pool in time: 503
        from services.common.eval_pool import EvaluatorUnavailableError

        extra[EvaluatorUnavailableError] = 503

    def setup(app: FastAPI, library: RedisLibrary, checks: dict[str, Check]) -> None:
        evaluator: Any = None
        if config.evaluation == "pool":
            evaluator, checks["evaluators"] = _pool(library.client, settings, config)
        svc = GeneratorService.load(library, config, evaluator, settings.max_upload_bytes)
        log.info("generator ready: model %s (K = %d of %d raw modes), evaluation %s", config.model, svc.model.cfg.k,
                 svc.model.cfg.raw_modes, config.evaluation)  # fmt: skip
        app.state.service = svc

    app = create_service_app(
        service="generator", title="AlignADV generator", description=DESCRIPTION, version="1",
        settings=settings, lifespan=library_lifespan(settings, setup), extra_status=extra,
    )  # fmt: skip
    app.include_router(router)
    return app
