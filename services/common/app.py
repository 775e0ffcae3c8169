"""The FastAPI app factory every HTTP service uses, and the one place errors become HTTP codes (STYLE habit 6).

`create_app` gives each service `/healthz` (the process answers) and `/readyz` (Redis answers PING and the
service's own checks pass, else 503 naming what is not ready), JSON errors `{"detail": "<one line>"}`, a
`Server-Timing` / `X-Process-Time-Ms` header on every response, and the exception handlers:

| error | status |
|---|---|
| LibraryError "no such ..." / "... is not in the library" | 404 |
| LibraryError "already in the library ..." | 409 |
| LibraryError "... unavailable" (Redis down), RedisUnavailableError, ServiceNotReadyError | 503 |
| ScenarioFormatError, UnsafePickleError, CodecError (an unreadable upload) | 400 |
| LimitExceededError (an oversized upload) | 413 |
| request validation, ScenarioValidationError, GenerationError (K out of range, no adversary), | 422 |
| PolicyBundleError, PredictorError, any other AlignADVError | 422 |
| `extra_status` (e.g. the evaluator pool's EvaluatorUnavailableError: 503) | as given |
| anything else | 500 with the error's type only (the traceback goes to the log, never to the client) |

`require_token` guards mutating endpoints with `Authorization: Bearer <ALIGNADV_API_TOKEN>` when that
setting is set (401 otherwise). No algorithm here.
"""

from __future__ import annotations

import hmac
import logging
import time
from collections.abc import AsyncIterator, Callable, Mapping
from contextlib import AbstractAsyncContextManager, asynccontextmanager
from typing import Any

import redis
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from alignadv.curriculum.library import LibraryError
from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.redis_server import RedisUnavailableError
from alignadv.errors import (
    AlignADVError,
    CodecError,
    LimitExceededError,
    ScenarioFormatError,
    UnsafePickleError,
)
from services.common.settings import ServiceSettings

log = logging.getLogger("alignadv.services")

Check = Callable[[], str | None]
"""A readiness check: None when fine, else one line saying what is not ready."""


class ServiceNotReadyError(AlignADVError):
    """The service cannot answer yet (still starting, or a dependency it needs is down)."""


class ErrorBody(BaseModel):
    """Every error response: one line saying what was wrong with the request (or which dependency is down)."""

    detail: str


class HealthBody(BaseModel):
    status: str
    service: str


class ReadyBody(BaseModel):
    status: str
    service: str
    checks: dict[str, str]


def error_responses(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The `responses=` of a route: its error codes documented with `ErrorBody` in the OpenAPI contract."""
    return {code: {"model": ErrorBody} for code in codes}


_BY_TYPE: tuple[tuple[type[BaseException], int], ...] = (
    (LimitExceededError, 413),
    (ScenarioFormatError, 400),
    (UnsafePickleError, 400),
    (CodecError, 400),
    (RedisUnavailableError, 503),
    (ServiceNotReadyError, 503),
)


def http_status(exc: BaseException, extra: Mapping[type[BaseException], int] | None = None) -> int:
    """The HTTP status of a project error (module docstring's table)."""
    for cls, code in (*(extra or {}).items(), *_BY_TYPE):
        if isinstance(exc, cls):
            return code
    if isinstance(exc, LibraryError):
        text = str(exc)
        if "unavailable" in text:
            return 503
        if "no such" in text or "is not in the library" in text:
            return 404
        if "already in the library" in text:
            return 409
        return 422
    return 422 if isinstance(exc, AlignADVError) else 500


def _validation_detail(exc: RequestValidationError) -> str:
    parts = []
    for err in exc.errors():
        loc = ".".join(str(x) for x in err.get("loc", ()) if x != "body") or "body"
        parts.append(f"{loc}: {err.get('msg', 'invalid')}")
    return "invalid request: " + "; ".join(parts)


class TimingMiddleware:
    """Adds `Server-Timing: app;dur=<ms>` and `X-Process-Time-Ms` to every HTTP response (pure ASGI: cheap)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        t0 = time.perf_counter()

        async def timed(message: Message) -> None:
            if message["type"] == "http.response.start":
                ms = f"{(time.perf_counter() - t0) * 1e3:.2f}"
                headers = list(message.get("headers", []))
                headers += [(b"server-timing", f"app;dur={ms}".encode()), (b"x-process-time-ms", ms.encode())]
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, timed)


def require_token(request: Request) -> None:
    """Dependency of mutating endpoints: `Authorization: Bearer <token>` when ALIGNADV_API_TOKEN is set."""
    settings: ServiceSettings = request.app.state.settings
    if settings.api_token is None:
        return
    header = request.headers.get("authorization", "")
    scheme, _, given = header.partition(" ")
    if not header or scheme.lower() != "bearer" or not given.strip():
        raise StarletteHTTPException(401, "missing bearer token: send 'Authorization: Bearer <ALIGNADV_API_TOKEN>'",
                                     headers={"WWW-Authenticate": "Bearer"})  # fmt: skip
    if not hmac.compare_digest(given.strip().encode(), settings.api_token.get_secret_value().encode()):
        raise StarletteHTTPException(401, "invalid bearer token", headers={"WWW-Authenticate": "Bearer"})


def create_app(
    *,
    service: str,
    title: str,
    description: str,
    version: str,
    settings: ServiceSettings,
    lifespan: Callable[[FastAPI], AbstractAsyncContextManager[None]] | None = None,
    extra_status: Mapping[type[BaseException], int] | None = None,
) -> FastAPI:
    """A FastAPI app with the shared routes, middleware and error handlers (module docstring).

    The service's lifespan sets `app.state.checks` ({name: Check}, Redis included) once it is ready to
    serve; until then `/readyz` answers 503 "starting"."""
    app = FastAPI(title=title, description=description, version=version, lifespan=lifespan)
    app.state.settings = settings
    app.state.service_name = service
    app.state.checks = {}
    app.state.started = False
    app.add_middleware(TimingMiddleware)
    extra = dict(extra_status or {})

    @app.exception_handler(AlignADVError)
    async def _project_error(request: Request, exc: AlignADVError) -> JSONResponse:
        code = http_status(exc, extra)
        (log.warning if code >= 500 else log.info)("%s %s -> %d: %s", request.method, request.url.path, code, exc)
        return JSONResponse({"detail": " ".join(str(exc).split())}, status_code=code)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse({"detail": _validation_detail(exc)}, status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        return JSONResponse({"detail": str(exc.detail)}, status_code=exc.status_code, headers=exc.headers)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("%s %s -> 500", request.method, request.url.path)
        return JSONResponse({"detail": f"internal error ({type(exc).__name__}); see the service log"}, 500)

    @app.get("/healthz", response_model=HealthBody, tags=["health"])
    def healthz() -> HealthBody:
        """The process answers (liveness)."""
        return HealthBody(status="ok", service=service)

    @app.get("/readyz", response_model=ReadyBody, responses=error_responses(503), tags=["health"])
    def readyz() -> ReadyBody:
        """Redis answers and the service's own checks pass (readiness); 503 naming what is not ready."""
        checks: dict[str, Check] = app.state.checks
        if not app.state.started:
            raise ServiceNotReadyError(f"{service} not ready: starting")
        results = {}
        for name, check in checks.items():
            try:
                problem = check()
            except Exception as exc:  # a failing check is a "not ready", never a 500
                problem = f"{type(exc).__name__}: {exc}"
            results[name] = problem or "ok"
        bad = [f"{n}: {p}" for n, p in results.items() if p != "ok"]
        if bad:
            raise ServiceNotReadyError(f"{service} not ready: " + "; ".join(bad))
        return ReadyBody(status="ready", service=service, checks=results)

    return app


def redis_check(client: Any) -> Check:
    """A readiness check that PINGs the library's Redis client."""

    def check() -> str | None:
        try:
            client.ping()
        except Exception as exc:
            return f"Redis unreachable ({type(exc).__name__}: {' '.join(str(exc).split())[:160]})"
        return None

    return check


def library_lifespan(
    settings: Any, setup: Callable[[FastAPI, RedisLibrary, dict[str, Check]], None]
) -> Callable[[FastAPI], AbstractAsyncContextManager[None]]:
    """The lifespan every library-backed server shares: connect the scenario library and a PING client (the
    `redis` readiness check), let `setup(app, library, checks)` build the service into `app.state`, mark the
    app started; on shutdown mark it stopped and close both connections."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        library = RedisLibrary.from_url(settings.redis_url, prefix=settings.library_prefix)
        ping = redis.Redis.from_url(settings.redis_url, socket_timeout=2, socket_connect_timeout=2)
        checks: dict[str, Check] = {"redis": redis_check(ping)}
        setup(app, library, checks)
        app.state.checks = checks
        app.state.started = True
        try:
            yield
        finally:
            app.state.started = False
            ping.close()
            library.client.close()

    return lifespan
