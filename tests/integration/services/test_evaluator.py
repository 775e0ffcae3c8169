"""The evaluator pool through real processes: `python -m services.evaluator` workers on the session's real
redis-server, each test under its own key prefix.

Two workers give exactly the in-process experts' verdicts; a job for an unknown base comes back as an error, not
a hang; a worker killed with SIGKILL while it holds a job loses it to a survivor (XAUTOCLAIM), which records the
verdict once (attempt 2); a slow worker whose job was taken over finds the result already written and only
acknowledges; SIGTERM stops a worker cleanly (exit 0, heartbeat gone).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.expert.candidates import perturbed_candidates
from alignadv.expert.evaluate import ExpertVerdicts, evaluate
from alignadv.scenario.codec import decode_eval_result
from alignadv.scenario.synth.generate import synthesize
from alignadv.scenario.types import AdversarialVariant, Scenario
from services.common.eval_pool import (
    COUNTERS,
    GROUP,
    EvalPoolClient,
    EvaluationJobError,
    heartbeat_key,
    jobs_key,
    result_key,
    results_key,
)

REPO = Path(__file__).resolve().parents[3]
Cases = tuple[list[Scenario], list[list[AdversarialVariant]]]
"""(B bases, their K candidates each)"""
Spawn = Callable[..., subprocess.Popen[bytes]]


@pytest.fixture(scope="module")
def cases() -> Cases:
    scenarios = list(synthesize(3, seed=2))
    return scenarios, [perturbed_candidates(s, k=3, seed=1) for s in scenarios]


@pytest.fixture
def library(redis_server, cases: Cases) -> RedisLibrary:  # type: ignore[no-untyped-def]
    lib = RedisLibrary.from_url(redis_server.url, prefix=f"ev-{uuid.uuid4().hex[:8]}:")
    for s in cases[0]:
        lib.add_base(s, "train")
    return lib


@pytest.fixture
def spawn(redis_server, library: RedisLibrary, tmp_path: Path) -> Iterator[Spawn]:  # type: ignore[no-untyped-def]
    """Start a worker process (`spawn(name, *flags)`) and wait for its heartbeat; all are stopped at the end."""
    procs: list[subprocess.Popen[bytes]] = []

    def start(name: str, *flags: str, wait: bool = True) -> subprocess.Popen[bytes]:
        env = {**os.environ, "REDIS_URL": redis_server.url}
        cmd = [sys.executable, "-m", "services.evaluator", "--name", name, "--prefix", library.prefix,
               "--block-ms", "100", *flags]  # fmt: skip
        log = (tmp_path / f"{name}.log").open("wb")
        proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT)
        procs.append(proc)
        deadline = time.monotonic() + 30
        while wait and not library.client.exists(heartbeat_key(library.prefix, name)):
            assert proc.poll() is None, (tmp_path / f"{name}.log").read_text()
            assert time.monotonic() < deadline, f"worker {name} sent no heartbeat in 30 s"
            time.sleep(0.05)
        return proc

    yield start
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(10)


def _same(a: ExpertVerdicts, b: ExpertVerdicts) -> None:
    for f in fields(ExpertVerdicts):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


def _until(check: Callable[[], bool], what: str, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not check():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def _held_by(library: RedisLibrary, name: str) -> bool:
    info = library.client.xpending(jobs_key(library.prefix), GROUP)
    return any(c["name"] == name.encode() and c["pending"] > 0 for c in info["consumers"])


def _notifications(library: RedisLibrary, job: str) -> int:
    return sum(1 for _, f in library.client.xrange(results_key(library.prefix)) if f[b"job_id"] == job.encode())


@pytest.mark.slow
def test_two_workers_give_the_in_process_verdicts(library: RedisLibrary, cases: Cases, spawn: Spawn) -> None:
    spawn("w1", "--batch", "2")
    spawn("w2", "--batch", "2")
    pool = EvalPoolClient(library.client, prefix=library.prefix, timeout_s=40)
    assert pool.workers_alive() == 2
    scenarios, candidates = cases
    twice_s, twice_c = scenarios * 2, candidates * 2  # 6 jobs, so both workers get some
    _same(pool.evaluate(twice_s, twice_c), evaluate(twice_s, twice_c))
    counts = library.client.hgetall(library.prefix + COUNTERS)
    assert int(counts[b"evaluator_jobs"]) == 6 and int(counts.get(b"evaluator_errors", 0)) == 0
    with pytest.raises(EvaluationJobError, match="no_such_base: no such scenario in the library"):
        pool.wait([pool.submit("no_such_base", candidates[0])], timeout_s=20)


@pytest.mark.slow
def test_a_killed_workers_job_is_reclaimed_and_recorded_once(library: RedisLibrary, cases: Cases, spawn: Spawn) -> None:
    doomed = spawn("doomed", "--debug-sleep-s", "60")
    pool = EvalPoolClient(library.client, prefix=library.prefix, timeout_s=30)
    s, c = cases[0][0], cases[1][0]
    job = pool.submit(s.id, c)
    _until(lambda: _held_by(library, "doomed"), "the doomed worker to take the job")
    doomed.send_signal(signal.SIGKILL)
    doomed.wait(10)
    spawn("survivor", "--claim-idle-ms", "1000")
    verdicts = pool.wait([job])[job]
    assert verdicts == [evaluate([s], [c]).verdict(0, k) for k in range(3)]
    result = decode_eval_result(library.client.get(result_key(library.prefix, job)))
    assert (result.worker, result.attempt) == ("survivor", 2)
    assert _notifications(library, job) == 1
    assert int(library.client.hget(library.prefix + COUNTERS, "evaluator_reclaimed")) == 1
    _until(lambda: library.client.xpending(jobs_key(library.prefix), GROUP)["pending"] == 0, "the acknowledgement")


@pytest.mark.slow
def test_a_slow_worker_finds_its_job_done_and_only_acknowledges(
    library: RedisLibrary, cases: Cases, spawn: Spawn, tmp_path: Path
) -> None:
    slow = spawn("slow", "--debug-sleep-s", "20")  # long enough that the fast worker starts and claims first under load
    pool = EvalPoolClient(library.client, prefix=library.prefix, timeout_s=30)
    s, c = cases[0][1], cases[1][1]
    job = pool.submit(s.id, c)
    _until(lambda: _held_by(library, "slow"), "the slow worker to take the job")
    spawn("fast", "--claim-idle-ms", "500")
    assert pool.wait([job])[job] == [evaluate([s], [c]).verdict(0, k) for k in range(3)]
    assert decode_eval_result(library.client.get(result_key(library.prefix, job))).worker == "fast"
    _until(lambda: b"1 already done" in (tmp_path / "slow.log").read_bytes(), "the slow worker's duplicate")
    assert _notifications(library, job) == 1
    assert int(library.client.hget(library.prefix + COUNTERS, "evaluator_jobs")) == 1
    slow.send_signal(signal.SIGTERM)
    assert slow.wait(10) == 0


def test_sigterm_stops_a_worker_cleanly(library: RedisLibrary, spawn: Spawn, tmp_path: Path) -> None:
    worker = spawn("w1")
    worker.send_signal(signal.SIGTERM)
    assert worker.wait(10) == 0
    assert not library.client.exists(heartbeat_key(library.prefix, "w1"))
    assert b"evaluator w1: stopped" in (tmp_path / "w1.log").read_bytes()


def test_no_redis_url_is_one_line_and_exit_2(tmp_path: Path) -> None:
    env = {k: v for k, v in os.environ.items() if k not in ("REDIS_URL", "ALIGNADV_REDIS_URL")}
    out = subprocess.run([sys.executable, "-m", "services.evaluator", "--name", "w1"], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=60)  # fmt: skip
    assert out.returncode == 2
    assert out.stderr.strip() == "evaluator: no Redis server: pass --redis-url or set REDIS_URL"
