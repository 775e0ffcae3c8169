"""The predictor server as a real process (uvicorn) on a real Redis, called with `PredictorClient` by 16
concurrent clients; 4xx through the client; the client's readable error once the server is gone."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from alignadv.curriculum.library import Outcome
from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.redis_server import free_port
from alignadv.scenario.synth.generate import synthesize
from services.common.http_client import PredictorClient, ServiceRequestError, ServiceUnavailableError

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[3]


def test_predictor_server_under_sixteen_clients(redis_server: Any, tmp_path: Path) -> None:
    lib = RedisLibrary.from_url(redis_server.url, prefix=f"ps-{uuid.uuid4().hex[:8]}:")
    scenes = synthesize(4, seed=0)
    for s in scenes:
        lib.add_base(s, "train")
    for ok in (True, True, False, True):
        lib.record_outcome(scenes[0].id, Outcome(crash=not ok, route_completion=1.0, success=ok))
    port = free_port()
    env = {**os.environ, "REDIS_URL": redis_server.url, "ALIGNADV_LIBRARY_PREFIX": lib.prefix,
           "ALIGNADV_API_TOKEN": "tok"}  # fmt: skip
    log = tmp_path / "predictor.log"
    proc = subprocess.Popen([sys.executable, "-m", "services.predictor", "--port", str(port)], cwd=REPO, env=env,
                            stdout=log.open("wb"), stderr=subprocess.STDOUT)  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    try:
        client = PredictorClient(url, token="tok", retries=0)
        deadline = time.monotonic() + 60
        while not client.ready():
            assert proc.poll() is None, log.read_text()
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)

        def one(i: int) -> dict[str, Any]:
            with PredictorClient(url, token="tok") as c:
                return c.predict(predictor="history" if i % 2 else "static")

        with ThreadPoolExecutor(16) as pool:
            docs = list(pool.map(one, range(32)))
        history = [d for d in docs if d["predictor"] == "history"]
        assert all(d["p_hat"] == history[0]["p_hat"] for d in history)
        assert history[0]["p_hat"][scenes[0].id] == 0.75 and history[0]["p_hat"][scenes[1].id] == 0.5
        assert all(d["n"] == 4 and all(0 < p <= 1 for p in d["p_hat"].values()) for d in docs)
        assert lib.counters()["predictor_requests"] == 32

        with pytest.raises(ServiceRequestError) as info:
            PredictorClient(url, retries=0).predict()
        assert info.value.status == 401
        with pytest.raises(ServiceRequestError) as info:
            client.predict(scenario_ids=["nope"])
        assert info.value.status == 404
        assert info.value.detail == "no such scenario in split 'train' of the library: nope"
    finally:
        proc.terminate()
        proc.wait(15)
    with pytest.raises(ServiceUnavailableError, match=r"predictor unavailable at .* after 3 tries: ConnectError"):
        PredictorClient(url, token="tok", retries=2, backoff_s=0.01).predict()
