"""The predictor server's app (FastAPI TestClient) on a real Redis library: baselines, whole splits, 4xx."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient

from alignadv.curriculum.library import Outcome
from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.samplers import static_score
from alignadv.scenario.types import AdversarialVariant, Scenario
from services.common.settings import ServiceSettings
from services.predictor.main import create_app
from tests.unit.services.conftest import service_settings


def _variant(s: Scenario, vid: str) -> AdversarialVariant:
    f = 5
    return AdversarialVariant(id=vid, base_id=s.id, adversary_id=s.agents.ids[1], start_index=s.current_index + 1,
                              position=np.zeros((f, 2)), heading=np.zeros(f), velocity=np.zeros((f, 2)))  # fmt: skip


@pytest.fixture
def library(settings: ServiceSettings, scenes: list[Scenario]) -> RedisLibrary:
    """The shared scenes as bases, plus one variant and four outcomes of the first."""
    lib = RedisLibrary.from_url(settings.redis_url, prefix=settings.library_prefix)
    for s in scenes:
        lib.add_base(s, "train")
    lib.add_variant(_variant(scenes[0], f"{scenes[0].id}.v1"))
    for ok in (True, False, True, True):
        lib.record_outcome(scenes[0].id, Outcome(crash=not ok, route_completion=1.0 if ok else 0.3, success=ok))
    return lib


@pytest.fixture
def client(settings: ServiceSettings, library: RedisLibrary) -> Iterator[TestClient]:
    with TestClient(create_app(settings), raise_server_exceptions=False) as c:
        yield c


def test_health_and_ready(client: TestClient) -> None:
    assert client.get("/healthz").json() == {"status": "ok", "service": "predictor"}
    assert client.get("/readyz").json()["checks"] == {"redis": "ok"}


def test_history_over_the_whole_split_includes_variants(client: TestClient, scenes: list[Scenario]) -> None:
    r = client.post("/v1/predict", json={})
    assert r.status_code == 200, r.text
    doc = r.json()
    assert doc["predictor"] == "history" and doc["n"] == 4 and doc["seconds"] >= 0
    assert doc["p_hat"] == {scenes[0].id: 0.75, f"{scenes[0].id}.v1": 0.5, scenes[1].id: 0.5, scenes[2].id: 0.5}


def test_static_on_listed_ids(client: TestClient, library: RedisLibrary, scenes: list[Scenario]) -> None:
    ids = [scenes[1].id, f"{scenes[0].id}.v1"]
    doc = client.post("/v1/predict", json={"predictor": "static", "scenario_ids": ids}).json()
    assert list(doc["p_hat"]) == ids
    assert doc["p_hat"][ids[0]] == pytest.approx(1 / static_score(scenes[1]))
    v = library.scenario(ids[1])
    assert doc["p_hat"][ids[1]] == pytest.approx(1 / static_score(v, scenes[0]))
    assert library.counters()["predictor_requests"] == 1


def test_an_empty_split_predicts_nothing(client: TestClient) -> None:
    assert client.post("/v1/predict", json={"split": "test"}).json()["p_hat"] == {}


@pytest.mark.parametrize(
    ("body", "status", "detail"),
    [
        ({"predictor": "oracle"}, 422, "unknown predictor 'oracle' (known: "),
        ({"scenario_ids": ["nope", "syn-s0-00000-intersection"]}, 404,
         "no such scenario in split 'train' of the library: nope"),
        ({"scenario_ids": ["syn-s0-00000-intersection"], "split": "test"}, 404,
         "no such scenario in split 'test' of the library: syn-s0-00000-intersection"),
        ({"scenario_ids": "abc"}, 422, "invalid request: scenario_ids: Input should be a valid list"),
        ({"split": ""}, 422, "invalid request: split: String should have at least 1 character"),
        ({"policies": 1}, 422, "invalid request: policies: Extra inputs are not permitted"),
    ],
)  # fmt: skip
def test_bad_requests_are_4xx_with_detail(client: TestClient, body: dict[str, Any], status: int, detail: str) -> None:
    r = client.post("/v1/predict", json=body)
    assert r.status_code == status, r.text
    assert r.json()["detail"].startswith(detail)


def test_bearer_token_guards_predict_when_set(redis_server: Any) -> None:
    with TestClient(create_app(service_settings(redis_server.url, api_token="tok"))) as c:
        r = c.post("/v1/predict", json={})
        assert r.status_code == 401 and r.json()["detail"].startswith("missing bearer token")
        assert c.post("/v1/predict", json={}, headers={"Authorization": "Bearer tok"}).status_code == 200


def test_capability_reads_contexts_and_a_variant_falls_back_to_its_base(
    client: TestClient, library: RedisLibrary, scenes: list[Scenario], tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    from alignadv.curriculum.context import episode_context
    from alignadv.sim.sampler import EpisodeRecord
    from tests.unit.predictor.test_dataset import BUNDLES, _tiny_model

    monkeypatch.setenv("ALIGNADV_CAPABILITY_MODEL", str(_tiny_model(tmp_path / "m.pt")))
    rng = np.random.default_rng(0)
    t = 30
    record = EpisodeRecord(scenario_id=scenes[0].id, base_id=scenes[0].id, metrics={},
                           ego_xy=np.zeros((t, 2), np.float32), ego_heading=np.zeros(t, np.float32),
                           ttc=rng.uniform(0.5, 5, t).astype(np.float32),
                           obs=rng.uniform(-1, 1, (t, 112)).astype(np.float32))  # fmt: skip
    library.set_context(scenes[0].id, episode_context(record))
    body = {"predictor": "capability", "policy": str(BUNDLES[0].parent)}  # the run folder: its bundle/ is no step
    r = client.post("/v1/predict", json=body)
    assert r.status_code == 422 and "no policy bundle at" in r.json()["detail"]
    r = client.post("/v1/predict", json={"predictor": "capability", "policy": str(BUNDLES[0])})
    assert r.status_code == 200, r.text
    p = r.json()["p_hat"]
    assert p[f"{scenes[0].id}.v1"] == pytest.approx(p[scenes[0].id])  # the variant reads its base's context
    assert p[scenes[1].id] == 0.5 and p[scenes[2].id] == 0.5  # never played: the prior
    assert p[scenes[0].id] != 0.5
    r = client.post("/v1/predict", json={"predictor": "capability"})
    assert r.status_code == 422 and "needs a policy" in r.json()["detail"]
