"""The generator and predictor servers under load (issue 15): latency, throughput, HTTP + Redis overhead.

Real processes: an embedded redis-server (AOF on), `python -m services.generator --evaluation inprocess`
(the recorded fine-tuned model, K = 32, solvable mode) and `python -m services.predictor`, called over HTTP
with `GeneratorClient` / `PredictorClient`. Scenarios: the test split of the default synthesised set (those
with an adversary candidate), stored as library bases.

- /v1/generate, 16 concurrent clients: p50 / p99 latency and requests/s (the server runs the experts in
  process, one verdict batch at a time: two cores);
- the overhead of HTTP + Redis at p50: one client calling /v1/generate on each scenario in turn vs calling
  the core `generate()` directly in this process on the same scenarios (same model, K, mode, prior), in the
  same run (target <= 15 % at p50); the server's own `timings.total` splits the overhead into server-side
  (library reads and the variant's store) and transport (HTTP, JSON, client);
- /v1/predict (history and static over the whole split), 16 concurrent clients: p50 / p99, requests/s.

Nothing is asserted about time (benchmarks/run.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import torch

from alignadv.curriculum.library import Outcome
from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.redis_server import EmbeddedRedis, free_port
from alignadv.generator.features import adversary_of
from alignadv.generator.generate import generate
from alignadv.generator.train import load_model
from alignadv.scenario.synth.default_set import synth_split
from services.common.http_client import GeneratorClient, PredictorClient

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "results/generation/finetuned/finetuned.pt"
CLIENTS = 16
TORCH_THREADS = 1
"""torch intra-op threads in this process and in the servers (OMP_NUM_THREADS): the same on both sides of the
overhead figure; one, because two processes' spinning OpenMP pools on two cores make every forecast erratic."""
PREFIX = "bench:"


def _ms(xs: list[float]) -> dict[str, float]:
    a = np.asarray(xs) * 1e3
    return {"p50": round(float(np.percentile(a, 50)), 1), "p99": round(float(np.percentile(a, 99)), 1),
            "mean": round(float(a.mean()), 1)}  # fmt: skip


def _server(module: str, url: str, log: Path, *args: str) -> tuple[subprocess.Popen[bytes], str]:
    port = free_port()
    env = {**os.environ, "REDIS_URL": url, "ALIGNADV_LIBRARY_PREFIX": PREFIX, "OMP_NUM_THREADS": str(TORCH_THREADS)}
    env.pop("ALIGNADV_API_TOKEN", None)
    proc = subprocess.Popen([sys.executable, "-m", module, "--port", str(port), "--log-level", "warning", *args],
                            cwd=ROOT, env=env, stdout=log.open("wb"), stderr=subprocess.STDOUT)  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    probe = GeneratorClient(base, retries=0, timeout_s=5)
    deadline = time.monotonic() + 120
    while not probe.ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{module} did not become ready:\n{log.read_text()[-2000:]}")
        time.sleep(0.1)
    return proc, base


def _load(n: int, clients: int, call: Callable[[int], Any]) -> tuple[list[float], float, list[Any]]:
    """n calls spread over `clients` threads: (per-call seconds, wall seconds, results)."""

    def timed(i: int) -> tuple[float, Any]:
        t0 = time.perf_counter()
        out = call(i)
        return time.perf_counter() - t0, out

    t0 = time.perf_counter()
    with ThreadPoolExecutor(clients) as pool:
        rows = list(pool.map(timed, range(n)))
    return [r[0] for r in rows], time.perf_counter() - t0, [r[1] for r in rows]


def run(quick: bool = False) -> dict[str, Any]:
    if not MODEL.is_file():
        return {"skipped": f"{MODEL.relative_to(ROOT)} missing (the recorded fine-tuned generator)"}
    torch.set_num_threads(TORCH_THREADS)
    model = load_model(MODEL)
    scenes = [s for s in synth_split(480, 0, "test") if adversary_of(s, model.fcfg) is not None]
    scenes = scenes[: 8 if quick else 32]
    n_load = 32 if quick else 96
    with tempfile.TemporaryDirectory(prefix="bench-services-") as tmp:
        redis = EmbeddedRedis(Path(tmp) / "redis").start()
        procs: list[subprocess.Popen[bytes]] = []
        try:
            lib = RedisLibrary.from_url(redis.url, prefix=PREFIX)
            for s in scenes:
                lib.add_base(s, "train")
            rng = np.random.default_rng(0)
            for s in scenes:
                for _ in range(10):
                    lib.record_outcome(
                        s.id, Outcome(crash=False, route_completion=1.0, success=bool(rng.random() < 0.6))
                    )
            gen_proc, gen_url = _server(
                "services.generator", redis.url, Path(tmp) / "gen.log", "--evaluation", "inprocess"
            )
            pred_proc, pred_url = _server("services.predictor", redis.url, Path(tmp) / "pred.log")
            procs += [gen_proc, pred_proc]
            gen = GeneratorClient(gen_url, timeout_s=300)
            k = model.cfg.k

            # warm-up both sides on every scenario (numba kernels, torch's per-shape kernels, connections)
            for s in scenes:
                generate([s], model, "solvable", k=k)
                gen.generate(s.id, k=k)

            # one at a time, in alternating blocks (direct pass, HTTP pass, twice): never both at once, so an
            # idle process's spinning torch threads do not steal the two cores from the other side's timing
            direct, http, server_total = [], [], []
            for _ in range(2):
                for s in scenes:
                    t0 = time.perf_counter()
                    generate([s], model, "solvable", k=k)
                    direct.append(time.perf_counter() - t0)
                time.sleep(0.5)
                for s in scenes:
                    t0 = time.perf_counter()
                    doc = gen.generate(s.id, k=k)
                    http.append(time.perf_counter() - t0)
                    server_total.append(doc["timings"]["total"])
                time.sleep(0.5)
            d50, h50, s50 = (float(np.median(x)) for x in (direct, http, server_total))
            overhead = h50 / d50 - 1.0

            def one_gen(i: int) -> dict[str, Any]:
                return gen.generate(scenes[i % len(scenes)].id, k=k, seed=i)

            lat, wall, docs = _load(n_load, CLIENTS, one_gen)
            stored = sum(bool(d["variant_id"]) for d in docs)

            pred = PredictorClient(pred_url, timeout_s=60)
            predict: dict[str, Any] = {}
            for name in ("history", "static"):
                pred.predict(predictor=name)  # warm-up (static scores are cached in the server)
                plat, pwall, pdocs = _load(n_load * 4, CLIENTS, lambda i, name=name: pred.predict(predictor=name))
                predict[name] = {"latency_ms": _ms(plat), "requests_per_s": round(len(plat) / pwall, 1),
                                 "ids_per_request": pdocs[0]["n"]}  # fmt: skip
        finally:
            for p in procs:
                p.terminate()
            for p in procs:
                try:
                    p.wait(15)
                except subprocess.TimeoutExpired:
                    p.kill()
            redis.stop()
    rps = len(lat) / wall
    hist = predict["history"]
    return {
        "model": str(MODEL.relative_to(ROOT)),
        "k": k,
        "mode": "solvable (experts in the server process)",
        "torch_threads": TORCH_THREADS,
        "scenarios": len(scenes),
        "clients": CLIENTS,
        "generate": {
            "requests": len(lat),
            "latency_ms": _ms(lat),
            "requests_per_s": round(rps, 2),
            "variants_stored": stored,
        },
        "overhead": {
            "direct_generate_ms": _ms(direct),
            "http_generate_ms": _ms(http),
            "server_total_ms": _ms(server_total),
            "p50_overhead": round(overhead, 3),
            "p50_server_side_ms": round((s50 - d50) * 1e3, 1),
            "p50_transport_ms": round((h50 - s50) * 1e3, 1),
            "target": 0.15,
            "met": overhead <= 0.15,
        },
        "predict": predict,
        "headline": (
            f"/v1/generate (K = {k}, solvable) under {CLIENTS} clients: p50 {np.percentile(lat, 50) * 1e3:.0f} ms, "
            f"p99 {np.percentile(lat, 99) * 1e3:.0f} ms, {rps:.1f} req/s; HTTP + Redis overhead at p50 "
            f"{overhead * 100:+.1f} % vs generate() (target 15 %); /v1/predict history over {hist['ids_per_request']} "
            f"ids: p50 {hist['latency_ms']['p50']:.1f} ms, {hist['requests_per_s']:.0f} req/s"
        ),
    }
