"""The generator server's app (FastAPI TestClient) on a real Redis library, in-process verdicts.

Happy paths (generate, store, evict at N_max, read back as JSON and as a ScenarioNet pickle, upload) and every
bad input answering a precise 4xx with its detail, never a 500 with a traceback."""

from __future__ import annotations

import pickle
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from alignadv.curriculum.library import N_MAX
from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.redis_server import free_port
from alignadv.expert.evaluate import ExpertVerdicts
from alignadv.scenario.scenarionet_export import scenario_to_scenarionet
from alignadv.scenario.synth.generate import synthesize
from alignadv.scenario.types import Scenario
from alignadv.scenario.unpickle import restricted_loads_dict
from services.common.settings import ServiceSettings
from services.generator.config import GeneratorConfig
from services.generator.main import create_app
from tests.unit.services.conftest import service_settings

K = 4
BASE = "syn-s0-00000-intersection"  # the first of synthesize(3, seed=0)


def _client(settings: ServiceSettings) -> TestClient:
    return TestClient(create_app(settings, GeneratorConfig(evaluation="inprocess")), raise_server_exceptions=False)


@pytest.fixture
def client(settings: ServiceSettings, library: RedisLibrary) -> Iterator[TestClient]:
    with _client(settings) as c:
        yield c


def _gen(client: TestClient, base_id: str, **kw: Any) -> Any:
    return client.post("/v1/generate", json={"base_id": base_id, "k": K, **kw})


def test_health_ready_and_timing_header(client: TestClient) -> None:
    assert client.get("/healthz").json() == {"status": "ok", "service": "generator"}
    r = client.get("/readyz")
    assert r.status_code == 200, r.text
    assert r.json()["checks"] == {"redis": "ok"}
    assert float(r.headers["x-process-time-ms"]) >= 0
    assert r.headers["server-timing"].startswith("app;dur=")


def test_readyz_is_503_naming_redis_when_it_is_unreachable(library: RedisLibrary) -> None:
    with _client(service_settings(f"redis://127.0.0.1:{free_port()}/0")) as c:
        assert c.get("/healthz").status_code == 200
        r = c.get("/readyz")
    assert r.status_code == 503
    assert r.json()["detail"].startswith("generator not ready: redis: Redis unreachable (ConnectionError")


def test_generate_stores_the_variant_and_reads_it_back(client: TestClient, library: RedisLibrary,
                                                       scenes: list[Scenario]) -> None:  # fmt: skip
    base = scenes[0]
    r = _gen(client, base.id)
    assert r.status_code == 200, r.text
    doc = r.json()
    vid = doc["variant_id"]
    assert vid and vid.startswith(f"{base.id}.v")
    assert doc["base_id"] == base.id and doc["adversary_id"] in base.agents.ids
    assert doc["verdict"]["solvable"] is True and doc["reason"] in ("collision", "nearest")
    assert doc["evicted"] == [] and doc["prior"] == "log" and doc["k"] == K
    t = doc["timings"]
    assert set(t) == {"features", "forecast", "variants", "verdicts", "select", "store", "total"}
    assert t["total"] >= t["forecast"] + t["verdicts"] > 0
    assert library.variants(base.id) == (vid,)

    got = client.get(f"/v1/variants/{vid}").json()
    stored = library.scenario(vid)
    assert got["id"] == vid and got["base_id"] == base.id and got["score"] == pytest.approx(doc["score"])
    assert got["verdict"] == doc["verdict"]
    np.testing.assert_allclose(np.array(got["position"]), stored.position, rtol=1e-6)  # type: ignore[union-attr]

    r = client.get(f"/v1/variants/{vid}", params={"format": "scenarionet"})
    assert r.status_code == 200 and r.headers["content-type"] == "application/octet-stream"
    assert f"sd_{vid}.pkl" in r.headers["content-disposition"]
    sd = restricted_loads_dict(r.content, "download")
    assert sd["id"] == vid

    stats = client.get("/v1/library/stats").json()
    assert stats["splits"]["train"] == {"bases": 3, "variants": 1}
    assert stats["counters"]["generator_requests"] == 1 and stats["counters"]["generator_variants"] == 1


def test_a_variant_id_stands_for_its_base_and_the_oldest_is_evicted_beyond_n_max(
    client: TestClient, library: RedisLibrary, scenes: list[Scenario]
) -> None:
    base = scenes[1].id
    first = _gen(client, base).json()["variant_id"]
    ids = [first]
    for _ in range(N_MAX):
        doc = _gen(client, ids[-1]).json()  # a variant id: perturb its base again
        assert doc["base_id"] == base
        ids.append(doc["variant_id"])
    assert doc["evicted"] == [first]
    assert library.variants(base) == tuple(ids[1:])
    assert client.get(f"/v1/variants/{first}").status_code == 404
    assert library.counters()["generator_evicted"] == 1


def test_replay_and_no_allowed_candidate_answer_200_without_a_variant(
    client: TestClient, library: RedisLibrary, scenes: list[Scenario]
) -> None:
    doc = _gen(client, scenes[0].id, mode="replay").json()
    assert doc["variant_id"] is None and doc["reason"] == "replay mode: the base is played as logged"

    def unsolvable(scenarios: Any, candidates: Any) -> ExpertVerdicts:
        shape = (len(scenarios), len(candidates[0]))
        return ExpertVerdicts(np.ones(shape, bool), np.zeros(shape, np.float32), np.ones(shape, np.float32),
                              np.zeros(shape, bool))  # fmt: skip

    client.app.state.service.evaluator = unsolvable  # type: ignore[attr-defined]
    r = _gen(client, scenes[0].id)
    assert r.status_code == 200
    doc = r.json()
    assert (
        doc["variant_id"] is None and doc["verdict"] is None and doc["reason"] == "no allowed candidate (none allowed)"
    )
    assert library.variants(scenes[0].id) == ()
    assert library.counters()["generator_no_candidate"] == 1


def test_vanilla_mode_has_no_verdict_and_the_library_prior_is_used(
    client: TestClient, library: RedisLibrary, scenes: list[Scenario]
) -> None:
    s = scenes[2]
    trace = np.concatenate([s.agents.position[s.sdc_index], s.agents.heading[s.sdc_index][:, None]], axis=1)
    library.push_ego_trajectory(s.id, trace.astype(np.float32))
    doc = _gen(client, s.id, mode="vanilla").json()
    assert doc["prior"] == "library" and doc["verdict"] is None and doc["variant_id"]
    assert doc["timings"]["verdicts"] < 1e-3


@pytest.mark.parametrize(
    ("body", "detail"),
    [
        ({"base_id": "nope"}, "nope: no such scenario in the library"),
        ({"base_id": BASE, "k": 65}, "K = 65 is out of range (1 ... 64 raw modes of this model)"),
        ({"base_id": BASE, "k": 0}, "invalid request: k: Input should be greater than or equal to 1"),
        ({"base_id": BASE, "mode": "wild"}, "invalid request: mode: Input should be 'replay', 'vanilla' or 'solvable'"),
        ({"base_id": BASE, "extra": 1}, "invalid request: extra: Extra inputs are not permitted"),
        ({"k": 3}, "invalid request: base_id: Field required"),
        ({"base_id": BASE, "policy": "/no/such/bundle"}, "/no/such/bundle"),
    ],
)  # fmt: skip
def test_bad_json_requests_are_4xx_with_detail(client: TestClient, body: dict[str, Any], detail: str) -> None:
    r = client.post("/v1/generate", json=body)
    assert r.status_code == (404 if body.get("base_id") == "nope" else 422), r.text
    assert detail in r.json()["detail"]
    assert "Traceback" not in r.text


def test_unreadable_json_and_content_type_are_4xx(client: TestClient) -> None:
    r = client.post("/v1/generate", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["detail"].startswith("invalid request: ")
    r = client.post("/v1/generate", content=b"x", headers={"content-type": "text/plain"})
    assert r.status_code == 400
    assert r.json()["detail"] == "request: content type 'text/plain': send application/json or multipart/form-data"


def test_unknown_variant_and_a_base_are_404(client: TestClient, scenes: list[Scenario]) -> None:
    r = client.get("/v1/variants/nope")
    assert r.status_code == 404 and r.json()["detail"] == "nope: no such scenario in the library"
    r = client.get(f"/v1/variants/{scenes[0].id}")
    assert r.status_code == 404 and r.json()["detail"] == f"{scenes[0].id}: no such variant (it is a base scenario)"
    assert client.get("/v1/variants/nope", params={"format": "csv"}).status_code == 422


def _pickle(s: Scenario) -> bytes:
    return pickle.dumps(scenario_to_scenarionet(s), protocol=4)


def test_upload_of_a_scenarionet_pickle_becomes_an_uploaded_base(client: TestClient, library: RedisLibrary) -> None:
    (s,) = synthesize(1, seed=7)
    files = {"file": ("scene.pkl", _pickle(s), "application/octet-stream")}
    r = client.post("/v1/generate", files=files, data={"k": str(K), "mode": "solvable"})
    assert r.status_code == 200, r.text
    doc = r.json()
    assert doc["uploaded"] is True and doc["variant_id"]
    assert library.bases("uploaded") == (doc["base_id"],)
    assert library.variants(doc["base_id"]) == (doc["variant_id"],)
    assert library.counters()["generator_uploads"] == 1


class _Evil:
    def __reduce__(self) -> tuple[Any, ...]:
        import os

        return (os.system, ("true",))


@pytest.mark.parametrize(
    ("data", "status", "detail"),
    [
        (b"not a pickle at all", 400, "scene.pkl: corrupt pickle"),
        (pickle.dumps(_Evil()), 400, "scene.pkl: refused to unpickle forbidden global 'posix.system'"),
        (pickle.dumps([1, 2]), 400, "scene.pkl: top level is list, expected a dict"),
        (pickle.dumps({"id": "x"}), 400, "scene.pkl: "),
    ],
)
def test_malformed_uploads_are_400_with_the_parsers_line(client: TestClient, data: bytes, status: int,
                                                         detail: str) -> None:  # fmt: skip
    r = client.post("/v1/generate", files={"file": ("scene.pkl", data)}, data={"k": str(K)})
    assert r.status_code == status, r.text
    assert r.json()["detail"].startswith(detail)


def test_upload_without_file_or_with_bad_fields_is_4xx(client: TestClient) -> None:
    r = client.post("/v1/generate", files={"other": ("x", b"x")})
    assert r.status_code == 400
    assert r.json()["detail"] == "upload: multipart body has no 'file' part (one ScenarioNet pickle)"
    r = client.post("/v1/generate", files={"file": ("x.pkl", b"x")}, data={"k": "many"})
    assert r.status_code == 422
    assert (
        r.json()["detail"]
        == "invalid request: k: Input should be a valid integer, unable to parse string as an integer"
    )


def test_oversized_upload_is_413(redis_server: Any, library: RedisLibrary) -> None:
    settings = service_settings(redis_server.url, max_upload_bytes=1000)
    with _client(settings) as c:
        r = c.post("/v1/generate", files={"file": ("big.pkl", b"x" * 2000)})
        assert r.status_code == 413
        assert (
            r.json()["detail"] == "big.pkl: file size in bytes 1,001 exceeds the import limit max_upload_bytes = 1,000"
        )
        r = c.post("/v1/generate", files={"file": ("huge.pkl", b"x" * 200_000)})
        assert r.status_code == 413
        assert "exceeds the import limit max_upload_bytes = 1,000" in r.json()["detail"]


def test_bearer_token_guards_generate_when_set(redis_server: Any, scenes: list[Scenario]) -> None:
    settings = service_settings(redis_server.url, api_token="s3cret")
    lib = RedisLibrary.from_url(settings.redis_url, prefix=settings.library_prefix)
    lib.add_base(scenes[0], "train")
    with _client(settings) as c:
        r = c.post("/v1/generate", json={"base_id": scenes[0].id, "k": K})
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"
        assert r.json()["detail"] == "missing bearer token: send 'Authorization: Bearer <ALIGNADV_API_TOKEN>'"
        r = c.post("/v1/generate", json={"base_id": scenes[0].id, "k": K}, headers={"Authorization": "Bearer wrong"})
        assert r.status_code == 401 and r.json()["detail"] == "invalid bearer token"
        r = c.post("/v1/generate", json={"base_id": scenes[0].id, "k": K}, headers={"Authorization": "Bearer s3cret"})
        assert r.status_code == 200, r.text
        assert c.get("/v1/library/stats").status_code == 200  # reads need no token
        assert c.get("/readyz").status_code == 200


def test_an_unexpected_error_is_a_500_without_traceback(client: TestClient, scenes: list[Scenario]) -> None:
    def broken(scenarios: Any, candidates: Any) -> ExpertVerdicts:
        raise RuntimeError("secret internals")

    client.app.state.service.evaluator = broken  # type: ignore[attr-defined]
    r = _gen(client, scenes[0].id)
    assert r.status_code == 500
    assert r.json() == {"detail": "internal error (RuntimeError); see the service log"}


def test_a_policy_bundle_is_rolled_out_for_the_ego_prior(client: TestClient, scenes: list[Scenario]) -> None:
    doc = _gen(client, scenes[0].id, policy="results/experts/e1/bundle").json()
    assert doc["prior"] == "policy" and doc["variant_id"]
