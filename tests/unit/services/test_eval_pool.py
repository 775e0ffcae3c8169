"""The evaluator pool's protocol on a real redis-server (one key prefix per test): a result is recorded once,
the client assembles [B, K] verdicts equal to the in-process experts', errors and timeouts are one-line
exceptions, and one worker loop (in this process) evaluates, deduplicates and reports bad jobs."""

from __future__ import annotations

import json
import os
import threading
import uuid
from collections.abc import Iterator
from dataclasses import fields

import numpy as np
import pytest

from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.expert.candidates import perturbed_candidates
from alignadv.expert.evaluate import ExpertVerdicts, evaluate
from alignadv.scenario.codec import decode_eval_job, decode_eval_result, encode_eval_result
from alignadv.scenario.synth.generate import synthesize
from alignadv.scenario.types import AdversarialVariant, Scenario, Verdict
from services.common.eval_pool import (
    COUNTERS,
    JOB_FIELD,
    EvalPoolClient,
    EvaluationJobError,
    EvaluatorUnavailableError,
    assemble,
    ensure_group,
    heartbeat_key,
    jobs_key,
    record_result,
    result_key,
    results_key,
)
from services.evaluator.settings import WorkerConfig
from services.evaluator.worker import Worker

Cases = tuple[list[Scenario], list[list[AdversarialVariant]]]
"""(B bases, their K candidates each)"""
V = Verdict(collision=False, route_completion=0.75, min_ttc=float("inf"), solvable=True)


@pytest.fixture
def library(redis_server) -> RedisLibrary:  # type: ignore[no-untyped-def]
    return RedisLibrary.from_url(redis_server.url, prefix=f"pool-{uuid.uuid4().hex[:8]}:")


@pytest.fixture(scope="module")
def cases() -> Cases:
    """Three synthesised bases with K = 3 perturbed candidates each."""
    scenarios = list(synthesize(3, seed=1))
    return scenarios, [perturbed_candidates(s, k=3, seed=0) for s in scenarios]


@pytest.fixture
def stocked(library: RedisLibrary, cases: Cases) -> RedisLibrary:
    for s in cases[0]:
        library.add_base(s, "train")
    return library


def _worker(lib: RedisLibrary, **kw: object) -> Worker:
    ensure_group(lib.client, lib.prefix)  # what `Worker.run` does first
    return Worker(WorkerConfig(name="u1", prefix=lib.prefix, block_ms=50, **kw), lib.client, log=lambda _: None)  # type: ignore[arg-type]


def _same(a: ExpertVerdicts, b: ExpertVerdicts) -> None:
    for f in fields(ExpertVerdicts):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name), err_msg=f.name)


@pytest.fixture
def running(stocked: RedisLibrary) -> Iterator[Worker]:
    """A worker loop in a thread of this process, stopped after the test."""
    w = _worker(stocked)
    t = threading.Thread(target=w.run, daemon=True)
    t.start()
    yield w
    w.stop()
    t.join(10)
    assert not t.is_alive()


def test_a_result_is_recorded_once(library: RedisLibrary) -> None:
    first, second = encode_eval_result("j1", [V], worker="a"), encode_eval_result("j1", [], worker="b")
    assert record_result(library.client, library.prefix, "j1", first)
    assert not record_result(library.client, library.prefix, "j1", second)
    assert library.client.get(result_key(library.prefix, "j1")) == first
    assert 0 < library.client.ttl(result_key(library.prefix, "j1")) <= 3600
    notes = library.client.xrange(results_key(library.prefix))
    assert [f[b"job_id"] for _, f in notes] == [b"j1"]


def test_assemble_gives_evaluates_arrays(cases: Cases) -> None:
    scenarios, candidates = cases
    direct = evaluate(scenarios, candidates)
    rows = [[direct.verdict(i, k) for k in range(3)] for i in range(len(scenarios))]
    out = assemble(rows, 3)
    _same(out, direct)
    assert out.route_completion.dtype == np.float32 and out.solvable.dtype == np.bool_
    assert assemble([], 0).solvable.shape == (0, 0)


def test_wait_returns_verdicts_and_raises_job_errors(library: RedisLibrary) -> None:
    pool = EvalPoolClient(library.client, prefix=library.prefix, timeout_s=5)
    record_result(library.client, library.prefix, "ok", encode_eval_result("ok", [V, V]))
    record_result(library.client, library.prefix, "bad", encode_eval_result("bad", [], worker="w9", error="boom"))
    assert pool.wait(["ok"]) == {"ok": [V, V]}
    with pytest.raises(EvaluationJobError, match=r"bad \(worker w9\): boom"):
        pool.wait(["ok", "bad"])


def test_wait_times_out_with_a_readable_line(library: RedisLibrary) -> None:
    pool = EvalPoolClient(library.client, prefix=library.prefix)
    line = r"2 of 2 evaluator jobs still pending after 0\.2 s; 0 evaluator workers alive"
    with pytest.raises(EvaluatorUnavailableError, match=line):
        pool.wait(["a", "b"], timeout_s=0.2)
    library.client.set(heartbeat_key(library.prefix, "w1"), "1", ex=5)
    assert pool.workers_alive() == 1
    with pytest.raises(EvaluatorUnavailableError, match="1 evaluator worker alive"):
        pool.wait(["a"], timeout_s=0.1)


def test_wait_wakes_on_a_result_written_while_blocked(library: RedisLibrary) -> None:
    pool = EvalPoolClient(library.client, prefix=library.prefix)
    timer = threading.Timer(
        0.3, record_result, (library.client, library.prefix, "late", encode_eval_result("late", [V]))
    )
    timer.start()
    assert pool.wait(["late"], timeout_s=5) == {"late": [V]}
    timer.join()


def test_worker_step_equals_in_process_evaluate(stocked: RedisLibrary, cases: Cases) -> None:
    scenarios, candidates = cases
    pool = EvalPoolClient(stocked.client, prefix=stocked.prefix, timeout_s=5)
    ids = [pool.submit(s.id, c) for s, c in zip(scenarios, candidates, strict=True)]
    report = _worker(stocked, batch=8).step()
    assert (report.jobs, report.written, report.errors, report.reclaimed) == (3, 3, 0, 0)
    got = pool.wait(ids)
    _same(assemble([got[j] for j in ids], 3), evaluate(scenarios, candidates))
    assert stocked.client.xlen(jobs_key(stocked.prefix)) == 0  # acknowledged and deleted
    assert stocked.client.hget(stocked.prefix + COUNTERS, "evaluator_jobs") == b"3"
    assert decode_eval_result(stocked.client.get(result_key(stocked.prefix, ids[0]))).attempt == 1


def test_a_job_with_a_result_is_only_acknowledged(stocked: RedisLibrary, cases: Cases) -> None:
    s, c = cases[0][0], cases[1][0]
    pool = EvalPoolClient(stocked.client, prefix=stocked.prefix)
    job = pool.submit(s.id, c)
    earlier = encode_eval_result(job, [V, V, V], worker="other")
    record_result(stocked.client, stocked.prefix, job, earlier)
    report = _worker(stocked).step()
    assert (report.jobs, report.duplicates, report.written) == (1, 1, 0)
    assert stocked.client.get(result_key(stocked.prefix, job)) == earlier
    assert stocked.client.xlen(results_key(stocked.prefix)) == 1
    assert stocked.client.xpending(jobs_key(stocked.prefix), "evaluators")["pending"] == 0


def test_bad_jobs_get_error_results_and_good_ones_still_pass(stocked: RedisLibrary, cases: Cases) -> None:
    s, c = cases[0][0], cases[1][0]
    pool = EvalPoolClient(stocked.client, prefix=stocked.prefix, timeout_s=5)
    good = pool.submit(s.id, c)
    unknown = pool.submit("no_such_base", c)
    misfit = pool.submit(cases[0][1].id, c)  # candidates of another base: their adversary is not in it
    garbage = stocked.client.xadd(jobs_key(stocked.prefix), {JOB_FIELD: b"\xff not a job"})
    report = _worker(stocked, batch=8).step()
    assert (report.jobs, report.errors) == (4, 3)
    assert len(pool.wait([good])[good]) == 3
    with pytest.raises(EvaluationJobError, match="no_such_base: no such scenario"):
        pool.wait([unknown])
    with pytest.raises(EvaluationJobError, match="evaluation failed"):
        pool.wait([misfit])
    kept = decode_eval_result(stocked.client.get(result_key(stocked.prefix, garbage.decode())))
    assert kept.error.startswith("undecodable job")
    assert stocked.client.hget(stocked.prefix + COUNTERS, "evaluator_errors") == b"3"


def test_mixed_k_and_empty_jobs(stocked: RedisLibrary, cases: Cases) -> None:
    (a, b, _), (ca, cb, _) = cases
    pool = EvalPoolClient(stocked.client, prefix=stocked.prefix, timeout_s=5)
    ids = [pool.submit(a.id, ca), pool.submit(b.id, cb[:1]), pool.submit(a.id, [])]
    _worker(stocked).step()
    got = pool.wait(ids)
    assert got[ids[0]] == [evaluate([a], [ca]).verdict(0, k) for k in range(3)]
    assert got[ids[1]] == [evaluate([b], [cb[:1]]).verdict(0, 0)]
    assert got[ids[2]] == []


def test_client_evaluate_through_a_worker_loop(running: Worker, stocked: RedisLibrary, cases: Cases) -> None:
    scenarios, candidates = cases
    pool = EvalPoolClient(stocked.client, prefix=stocked.prefix, timeout_s=30)
    _same(pool.evaluate(scenarios, candidates), evaluate(scenarios, candidates))
    assert pool.workers_alive() == 1
    beat = json.loads(stocked.client.get(heartbeat_key(stocked.prefix, "u1")))
    assert beat["pid"] == os.getpid() and beat["jobs"] >= 3
    assert pool.evaluate([], []).solvable.shape == (0, 0)


def test_client_evaluate_rejects_what_the_protocol_cannot_carry(stocked: RedisLibrary, cases: Cases) -> None:
    scenarios, candidates = cases
    pool = EvalPoolClient(stocked.client, prefix=stocked.prefix)
    with pytest.raises(ValueError, match="judges variants only"):
        pool.evaluate(scenarios[:1], [[candidates[0][0], None]])
    with pytest.raises(ValueError, match="same number K"):
        pool.evaluate(scenarios[:2], [candidates[0], candidates[1][:1]])
    assert stocked.client.xlen(jobs_key(stocked.prefix)) == 0  # nothing half-submitted


def test_submit_queues_one_eval_job(stocked: RedisLibrary, cases: Cases) -> None:
    pool = EvalPoolClient(stocked.client, prefix=stocked.prefix)
    job = pool.submit(cases[0][0].id, cases[1][0])
    assert len(job) == 32 and int(job, 16) >= 0
    ((_, entry),) = stocked.client.xrange(jobs_key(stocked.prefix))
    job_id, base_id, candidates, submitted_at = decode_eval_job(entry[JOB_FIELD])
    assert (job_id, base_id, [v.id for v in candidates]) == (job, cases[0][0].id, [v.id for v in cases[1][0]])
    assert submitted_at > 0


def test_settings_and_flags(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.evaluator.main import parser
    from services.evaluator.settings import EvaluatorSettings

    monkeypatch.setenv("REDIS_URL", "redis://127.0.0.1:1/0")
    monkeypatch.setenv("ALIGNADV_LIBRARY_PREFIX", "lib:")
    args = parser(EvaluatorSettings()).parse_args(["--name", "w1"])
    assert (args.redis_url, args.prefix, args.batch, args.claim_idle_ms, args.debug_sleep_s) == (
        "redis://127.0.0.1:1/0", "lib:", 4, 15_000, 0.0)  # fmt: skip
    assert "debug-sleep" not in parser(EvaluatorSettings()).format_help()  # a test hook, not a user option
    with pytest.raises(ValueError, match="worker name"):
        WorkerConfig(name="w*")
