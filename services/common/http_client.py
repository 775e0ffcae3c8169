"""Clients of the generator and predictor servers (used by the learner and the coordinator).

A thin `httpx` client with timeouts, retrying with exponential backoff (tenacity) on connection errors and
5xx answers; after the last try it raises one readable `ServiceUnavailableError` naming the service, the URL
and the last problem. A 4xx answer is the caller's mistake and is not retried: `ServiceRequestError` with the
server's one-line detail and status. The caller counts what it falls back on (DESIGN.md: degrade loudly).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import httpx
from tenacity import RetryCallState, Retrying, retry_if_exception, stop_after_attempt, wait_exponential

from alignadv.errors import AlignADVError


class ServiceUnavailableError(AlignADVError):
    """A service did not answer (connection refused, timed out, 5xx) after the client's retries."""


class ServiceRequestError(AlignADVError):
    """A service refused the request (4xx); `status` and the server's `detail`."""

    def __init__(self, service: str, status: int, detail: str) -> None:
        self.status, self.detail = status, detail
        super().__init__(f"{service}: HTTP {status}: {detail}")


class _Retryable(Exception):
    def __init__(self, why: str) -> None:
        super().__init__(why)


def _detail(resp: httpx.Response) -> str:
    try:
        body = resp.json()
    except ValueError:
        return resp.text[:300] or resp.reason_phrase
    return str(body.get("detail", body)) if isinstance(body, dict) else str(body)


class ServiceClient:
    """Shared plumbing: one `httpx.Client`, the bearer token, timeouts, retries (module docstring).

    timeout_s: read / write limit of one try (connect: at most 5 s); retries: tries after the first;
    backoff_s: the first wait, doubled per retry (capped at 8 s)."""

    service = "service"

    def __init__(self, base_url: str, token: str | None = None, timeout_s: float = 60.0, retries: int = 3,
                 backoff_s: float = 0.2, transport: httpx.BaseTransport | None = None) -> None:  # fmt: skip
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.base_url, self.retries, self.backoff_s = base_url.rstrip("/"), retries, backoff_s
        timeout = httpx.Timeout(timeout_s, connect=min(5.0, timeout_s))
        self._http = httpx.Client(base_url=self.base_url, headers=headers, timeout=timeout, transport=transport)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> ServiceClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _once(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        try:
            resp = self._http.request(method, path, **kwargs)
        except (httpx.ConnectError, httpx.ConnectTimeout, httpx.RemoteProtocolError, httpx.ReadError) as exc:
            raise _Retryable(f"{type(exc).__name__}: {exc}") from exc
        except httpx.TimeoutException as exc:  # the server is working on it: retrying would only pile up
            raise ServiceUnavailableError(
                f"{self.service} at {self.base_url}{path} timed out ({type(exc).__name__})"
            ) from exc
        if resp.status_code >= 500:
            raise _Retryable(f"HTTP {resp.status_code}: {_detail(resp)}")
        if resp.status_code >= 400:
            raise ServiceRequestError(self.service, resp.status_code, _detail(resp))
        return resp

    def request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        """One call with retries; ServiceUnavailableError after the last, ServiceRequestError on a 4xx."""

        def give_up(state: RetryCallState) -> None:
            exc = state.outcome.exception() if state.outcome else None
            raise ServiceUnavailableError(
                f"{self.service} unavailable at {self.base_url}{path} after {state.attempt_number} tries: {exc}"
            ) from exc

        retrying = Retrying(
            retry=retry_if_exception(lambda e: isinstance(e, _Retryable)),
            stop=stop_after_attempt(self.retries + 1),
            wait=wait_exponential(multiplier=self.backoff_s, max=8.0),
            retry_error_callback=give_up,
            reraise=False,
        )
        resp: httpx.Response = retrying(self._once, method, path, **kwargs)
        return resp

    def ready(self) -> bool:
        """Whether `/readyz` answers 200 now (one try, no retries)."""
        try:
            return self._http.get("/readyz").status_code == 200
        except httpx.HTTPError:
            return False


class GeneratorClient(ServiceClient):
    """`POST /v1/generate`, `GET /v1/variants/{id}`, `GET /v1/library/stats` (alignadv.wire.generator_api)."""

    service = "generator"

    def __init__(self, base_url: str, token: str | None = None, timeout_s: float = 120.0, **kwargs: Any) -> None:
        super().__init__(base_url, token, timeout_s, **kwargs)

    def generate(self, base_id: str, mode: str = "solvable", k: int = 32, seed: int = 0,
                 policy: str | None = None) -> dict[str, Any]:  # fmt: skip
        """A variant of library scenario `base_id` (the GenerateResponse as a dict; `variant_id` None: none)."""
        body = {"base_id": base_id, "mode": mode, "k": k, "seed": seed, "policy": policy}
        result: dict[str, Any] = self.request("POST", "/v1/generate", json=body).json()
        return result

    def generate_upload(self, scenario: bytes | str | Path, mode: str = "solvable", k: int = 32, seed: int = 0,
                        policy: str | None = None, filename: str | None = None) -> dict[str, Any]:  # fmt: skip
        """`generate` for an uploaded ScenarioNet pickle (bytes or a file path); it becomes an 'uploaded' base."""
        data = scenario if isinstance(scenario, bytes) else Path(scenario).read_bytes()
        name = filename or (Path(scenario).name if not isinstance(scenario, bytes) else "upload.pkl")
        fields = {"mode": mode, "k": str(k), "seed": str(seed)} | ({"policy": policy} if policy else {})
        files = {"file": (name, data, "application/octet-stream")}
        result: dict[str, Any] = self.request("POST", "/v1/generate", data=fields, files=files).json()
        return result

    def variant(self, variant_id: str) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", f"/v1/variants/{variant_id}").json()
        return result

    def variant_scenarionet(self, variant_id: str) -> bytes:
        """The variant applied to its base, as a ScenarioNet pickle (MetaDrive replays it)."""
        return self.request("GET", f"/v1/variants/{variant_id}", params={"format": "scenarionet"}).content

    def stats(self) -> dict[str, Any]:
        result: dict[str, Any] = self.request("GET", "/v1/library/stats").json()
        return result


class PredictorClient(ServiceClient):
    """`POST /v1/predict` (alignadv.wire.predictor_api)."""

    service = "predictor"

    def predict(self, scenario_ids: list[str] | None = None, split: str = "train", predictor: str = "history",
                policy: str | None = None) -> dict[str, Any]:  # fmt: skip
        """p̂ per scenario id (the PredictResponse as a dict: predictor, p_hat, n, seconds)."""
        body = {"scenario_ids": scenario_ids, "split": split, "predictor": predictor, "policy": policy}
        result: dict[str, Any] = self.request("POST", "/v1/predict", json=body).json()
        return result
