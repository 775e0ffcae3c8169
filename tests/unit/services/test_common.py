"""services.common: the error -> HTTP status table, the settings' environment names, the clients' retries and
one readable error, the OpenAPI contracts (regenerated, compared with proto/openapi/*.json)."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from alignadv.curriculum.library import LibraryError
from alignadv.curriculum.redis_server import RedisUnavailableError, free_port
from alignadv.errors import (
    CodecError,
    GenerationError,
    LimitExceededError,
    PolicyBundleError,
    ScenarioFormatError,
    ScenarioValidationError,
    UnsafePickleError,
)
from alignadv.predictor import PredictorError
from services.common.app import ServiceNotReadyError, http_status
from services.common.http_client import GeneratorClient, PredictorClient, ServiceRequestError, ServiceUnavailableError
from services.common.openapi import document, path_of
from services.common.settings import ServiceSettings


class _PoolTimeout(Exception):
    pass


@pytest.mark.parametrize(
    ("exc", "code"),
    [
        (LibraryError("x: no such scenario in the library"), 404),
        (LibraryError("x: its base b is not in the library"), 404),
        (LibraryError("x: already in the library as another scenario or split"), 409),
        (LibraryError("scenario library (Redis) unavailable: Connection refused"), 503),
        (LibraryError("capacity must be >= 1, got 0"), 422),
        (ScenarioFormatError("up.pkl", "corrupt pickle"), 400),
        (UnsafePickleError("up.pkl", "posix.system"), 400),
        (CodecError("bad bytes"), 400),
        (LimitExceededError("up.pkl", "file size in bytes", 10, "max_upload_bytes", 5), 413),
        (ScenarioValidationError("id", "bad"), 422),
        (GenerationError("K = 99 is out of range"), 422),
        (PolicyBundleError("p", "missing"), 422),
        (PredictorError("unknown predictor"), 422),
        (RedisUnavailableError("down"), 503),
        (ServiceNotReadyError("starting"), 503),
        (RuntimeError("boom"), 500),
    ],
)
def test_http_status_of_each_error_kind(exc: BaseException, code: int) -> None:
    assert http_status(exc) == code


def test_extra_status_comes_first() -> None:
    assert http_status(_PoolTimeout(), {_PoolTimeout: 503}) == 503


def test_settings_read_the_documented_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("REDIS_URL", "redis://example:1/2")
    monkeypatch.setenv("ALIGNADV_API_TOKEN", "s3cret-value")
    monkeypatch.setenv("ALIGNADV_LIBRARY_PREFIX", "p:")
    s = ServiceSettings()
    assert s.redis_url == "redis://example:1/2" and s.library_prefix == "p:" and s.host == "127.0.0.1"
    assert s.api_token is not None and s.api_token.get_secret_value() == "s3cret-value"
    assert "s3cret" not in repr(s)
    monkeypatch.delenv("REDIS_URL")
    monkeypatch.delenv("ALIGNADV_API_TOKEN")
    assert ServiceSettings().api_token is None


def _transport(answers: list[httpx.Response | Exception], seen: list[httpx.Request]) -> httpx.MockTransport:
    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        answer = answers[min(len(seen), len(answers)) - 1]
        if isinstance(answer, Exception):
            raise answer
        return answer

    return httpx.MockTransport(handler)


def test_client_retries_5xx_and_connect_errors_then_succeeds() -> None:
    seen: list[httpx.Request] = []
    answers: list[httpx.Response | Exception] = [
        httpx.ConnectError("refused"), httpx.Response(503, json={"detail": "busy"}),
        httpx.Response(200, json={"variant_id": "v"}),
    ]  # fmt: skip
    c = GeneratorClient("http://gen", token="tok", backoff_s=0.001, transport=_transport(answers, seen))
    assert c.generate("base", k=4) == {"variant_id": "v"}
    assert len(seen) == 3
    assert seen[-1].headers["authorization"] == "Bearer tok"
    assert json.loads(seen[-1].content) == {"base_id": "base", "mode": "solvable", "k": 4, "seed": 0, "policy": None}


def test_client_gives_one_readable_error_after_its_retries() -> None:
    seen: list[httpx.Request] = []
    down = _transport([httpx.Response(503, json={"detail": "predictor not ready"})], seen)
    c = PredictorClient("http://pred", retries=2, backoff_s=0.001, transport=down)
    with pytest.raises(ServiceUnavailableError) as info:
        c.predict()
    assert len(seen) == 3
    assert str(info.value) == ("predictor unavailable at http://pred/v1/predict after 3 tries: "
                               "HTTP 503: predictor not ready")  # fmt: skip


def test_client_does_not_retry_a_4xx() -> None:
    seen: list[httpx.Request] = []
    c = GeneratorClient("http://gen", transport=_transport([httpx.Response(404, json={"detail": "x: no such"})], seen))
    with pytest.raises(ServiceRequestError) as info:
        c.variant("x")
    assert len(seen) == 1 and info.value.status == 404
    assert str(info.value) == "generator: HTTP 404: x: no such"


def test_client_against_a_closed_port_is_unavailable() -> None:
    c = GeneratorClient(f"http://127.0.0.1:{free_port()}", retries=1, backoff_s=0.001, timeout_s=2)
    assert c.ready() is False
    with pytest.raises(ServiceUnavailableError, match=r"generator unavailable at .* after 2 tries: ConnectError"):
        c.stats()


def documents() -> dict[str, str]:
    from services.generator.openapi import build as generator
    from services.predictor.openapi import build as predictor

    return {"generator": document(generator()), "predictor": document(predictor())}


def test_openapi_contracts_match_the_apps() -> None:
    """Fails on drift: run `python -m services.<name>.openapi` and commit proto/openapi/<name>.json."""
    for name, text in documents().items():
        path: Path = path_of(name)
        hint = f"run python -m services.{name}.openapi"
        assert path.is_file(), f"{path} missing: {hint}"
        assert path.read_text(encoding="utf-8") == text, f"{path} is stale: {hint}"


def test_openapi_documents_both_directions_and_the_error_body() -> None:
    gen = json.loads(documents()["generator"])
    body = gen["paths"]["/v1/generate"]["post"]["requestBody"]["content"]
    assert set(body) == {"application/json", "multipart/form-data"}
    assert body["application/json"]["schema"]["title"] == "GenerateRequest"
    responses = gen["paths"]["/v1/generate"]["post"]["responses"]
    assert {"200", "400", "401", "404", "413", "422", "503"} <= set(responses)
    assert responses["413"]["content"]["application/json"]["schema"] == {"$ref": "#/components/schemas/ErrorBody"}
    pred = json.loads(documents()["predictor"])
    assert {"PredictRequest", "PredictResponse", "ErrorBody"} <= set(pred["components"]["schemas"])
