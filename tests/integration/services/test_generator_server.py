"""The generator server as a real process (uvicorn) on a real Redis, called over HTTP with `GeneratorClient`:
16 concurrent clients, eviction at N_max, upload and download, 4xx through the client, and the evaluator pool
(real `python -m services.evaluator` workers) as the verdict source."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest

from alignadv.curriculum.library import N_MAX
from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.redis_server import free_port
from alignadv.scenario.scenarionet_export import scenario_to_scenarionet
from alignadv.scenario.synth.generate import synthesize
from alignadv.scenario.types import Scenario
from alignadv.scenario.unpickle import restricted_loads_dict
from services.common.http_client import GeneratorClient, ServiceRequestError, ServiceUnavailableError

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[3]
K = 4
Start = Callable[..., tuple[subprocess.Popen[bytes], str]]


@pytest.fixture(scope="module")
def scenes() -> list[Scenario]:
    return synthesize(4, seed=0)


@pytest.fixture
def library(redis_server: Any, scenes: list[Scenario]) -> RedisLibrary:
    lib = RedisLibrary.from_url(redis_server.url, prefix=f"gs-{uuid.uuid4().hex[:8]}:")
    for s in scenes:
        lib.add_base(s, "train")
    return lib


@pytest.fixture
def start(redis_server: Any, library: RedisLibrary, tmp_path: Path) -> Iterator[Start]:
    """Start `python -m <module> *args` with the library's Redis and prefix; a server (`port=True`) is waited
    on until /readyz answers 200 (or `ready=False`: until it answers at all). All are stopped at the end."""
    procs: list[subprocess.Popen[bytes]] = []

    def run(module: str, *args: str, port: bool = True, ready: bool = True) -> tuple[subprocess.Popen[bytes], str]:
        env = {**os.environ, "REDIS_URL": redis_server.url, "ALIGNADV_LIBRARY_PREFIX": library.prefix}
        env.pop("ALIGNADV_API_TOKEN", None)
        url, extra = "", list(args)
        if port:
            p = free_port()
            url, extra = f"http://127.0.0.1:{p}", ["--port", str(p), *extra]
        log = tmp_path / f"{module}-{len(procs)}.log"
        proc = subprocess.Popen([sys.executable, "-m", module, *extra], cwd=REPO, env=env,
                                stdout=log.open("wb"), stderr=subprocess.STDOUT)  # fmt: skip
        procs.append(proc)
        if port:
            client = GeneratorClient(url, retries=0, timeout_s=5)
            deadline = time.monotonic() + 60
            while not (client.ready() if ready else _answers(url)):
                assert proc.poll() is None, log.read_text()
                assert time.monotonic() < deadline, f"{module} not ready in 60 s:\n{log.read_text()}"
                time.sleep(0.1)
        return proc, url

    yield run
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            p.kill()


def _answers(url: str) -> bool:
    import httpx

    try:
        return httpx.get(f"{url}/healthz", timeout=2).status_code == 200
    except httpx.HTTPError:
        return False


def test_sixteen_concurrent_clients_generate_store_and_evict(start: Start, library: RedisLibrary,
                                                             scenes: list[Scenario]) -> None:  # fmt: skip
    _, url = start("services.generator", "--evaluation", "inprocess")
    bases = [s.id for s in scenes]
    per_base = N_MAX + 1

    def one(i: int) -> dict[str, Any]:
        with GeneratorClient(url, timeout_s=120) as c:
            return c.generate(bases[i % len(bases)], k=K, seed=i)

    with ThreadPoolExecutor(16) as pool:
        docs = list(pool.map(one, range(per_base * len(bases))))
    assert all(d["variant_id"] for d in docs)
    assert len({d["variant_id"] for d in docs}) == len(docs)
    for b in bases:
        assert len(library.variants(b)) == N_MAX
    evicted = [v for d in docs for v in d["evicted"]]
    assert len(evicted) == len(bases) * (per_base - N_MAX)
    counters = library.counters()
    assert counters["generator_requests"] == len(docs) and counters["generator_evicted"] == len(evicted)

    c = GeneratorClient(url)
    vid = library.variants(bases[0])[-1]
    assert c.variant(vid)["id"] == vid
    assert restricted_loads_dict(c.variant_scenarionet(vid), "download")["id"] == vid
    assert c.stats()["splits"]["train"] == {"bases": len(bases), "variants": N_MAX * len(bases)}
    with pytest.raises(ServiceRequestError) as info:
        c.generate("nope", k=K)
    assert info.value.status == 404 and info.value.detail == "nope: no such scenario in the library"
    with pytest.raises(ServiceRequestError) as info:
        c.generate(bases[0], k=999)
    assert info.value.status == 422
    assert info.value.detail == "K = 999 is out of range (1 ... 64 raw modes of this model)"


def test_upload_over_http(start: Start, library: RedisLibrary) -> None:
    _, url = start("services.generator", "--evaluation", "inprocess")
    (s,) = synthesize(1, seed=11)
    c = GeneratorClient(url)
    doc = c.generate_upload(pickle.dumps(scenario_to_scenarionet(s), protocol=4), k=K, filename="mine.pkl")
    assert doc["uploaded"] and doc["variant_id"] and library.bases("uploaded") == (doc["base_id"],)
    with pytest.raises(ServiceRequestError) as info:
        c.generate_upload(b"garbage", k=K, filename="bad.pkl")
    assert info.value.status == 400 and info.value.detail.startswith("bad.pkl: corrupt pickle")


def test_verdicts_from_real_evaluator_workers(start: Start, library: RedisLibrary, scenes: list[Scenario]) -> None:
    _, url = start("services.generator", "--eval-timeout-s", "3", ready=False)  # default: the pool
    c = GeneratorClient(url, retries=0, timeout_s=30)
    assert not c.ready()  # no worker alive yet: /readyz names the evaluators
    with pytest.raises(ServiceUnavailableError, match="HTTP 503"):
        c.generate(scenes[0].id, k=K)
    assert library.counters()["generator_requests"] == 1
    for name in ("w1", "w2"):
        start("services.evaluator", "--name", name, "--prefix", library.prefix, "--block-ms", "100", port=False)
    deadline = time.monotonic() + 60
    while not c.ready():
        assert time.monotonic() < deadline, "generator not ready with two evaluator workers"
        time.sleep(0.2)

    def one(i: int) -> dict[str, Any]:
        with GeneratorClient(url, timeout_s=60) as client:
            return client.generate(scenes[i % len(scenes)].id, k=K, seed=i)

    with ThreadPoolExecutor(8) as pool:
        docs = list(pool.map(one, range(8)))
    assert all(d["variant_id"] and d["verdict"]["solvable"] for d in docs)
    assert all(d["timings"]["verdicts"] > 0 for d in docs)
