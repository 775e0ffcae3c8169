"""One evaluator worker: reads jobs of the `evaluators` consumer group, runs the experts batched, writes verdicts.

Each loop: heartbeat; XAUTOCLAIM the jobs other consumers left pending longer than `claim_idle_ms` (a dead
worker's), then XREADGROUP up to `batch` new ones; evaluate every held job in one `expert.evaluate` call per
candidate count K; record each result once (`eval_pool.record_result`, SET NX), XACK and XDEL the entry. A job
that already has a result is only acknowledged (it ran elsewhere). A job that cannot be evaluated gets an
`EvalResult` with `error` set: the worker never crashes on a job and never drops one silently. The verdicts are
`alignadv.expert.evaluate`'s; this module only moves bytes.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import redis

from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.expert.evaluate import evaluate
from alignadv.scenario.codec import decode_eval_job, encode_eval_result
from alignadv.scenario.types import AdversarialVariant, Scenario, Verdict
from services.common import heartbeat
from services.common.eval_pool import (
    COUNTERS,
    GROUP,
    JOB_FIELD,
    ensure_group,
    heartbeat_key,
    jobs_key,
    record_result,
    result_key,
)
from services.evaluator.settings import WorkerConfig


@dataclass
class Job:
    """One stream entry held by this worker: its decoded job, or the reason it could not be read."""

    entry_id: bytes
    attempt: int
    job_id: str = ""
    base_id: str = ""
    candidates: list[AdversarialVariant] = field(default_factory=list)
    base: Scenario | None = None
    verdicts: list[Verdict] | None = None
    error: str = ""


@dataclass
class BatchReport:
    """What one loop did (logged as one line)."""

    jobs: int = 0
    written: int = 0  # results this worker recorded
    duplicates: int = 0  # jobs that already had a result (only acknowledged)
    reclaimed: int = 0
    errors: int = 0
    seconds: float = 0.0


class Worker:
    """The worker loop over one Redis server and prefix (module docstring); `stop()` ends it after the batch."""

    def __init__(self, config: WorkerConfig, client: redis.Redis, log: Callable[[str], None] | None = None) -> None:
        self.config = config
        self.client = client
        self.library = RedisLibrary(client, prefix=config.prefix)
        self.log = log or (lambda line: print(line, file=sys.stderr, flush=True))
        self._stopping = False
        self._claim_cursor: bytes | str = "0-0"
        self._jobs_done = 0

    def stop(self) -> None:
        self._stopping = True

    def run(self) -> None:
        """Loop until `stop()`; the heartbeat key goes with the worker."""
        ensure_group(self.client, self.config.prefix)
        self.log(f"evaluator {self.config.name}: ready on {jobs_key(self.config.prefix)} (group {GROUP})")
        outage = False
        while not self._stopping:
            try:
                report = self.step()
            except redis.RedisError as exc:  # Redis restarting or unreachable: held jobs stay pending, retry
                if not outage:
                    self.log(f"evaluator {self.config.name}: Redis unavailable ({exc}); retrying every 1 s")
                outage = True
                time.sleep(1.0)
                continue
            if outage:
                ensure_group(self.client, self.config.prefix)
                outage = False
            if report.jobs:
                self.log(
                    f"evaluator {self.config.name}: {report.jobs} jobs in {report.seconds:.2f} s ({report.written} "
                    f"recorded, {report.reclaimed} reclaimed, {report.duplicates} already done, {report.errors} errors)"
                )
        with contextlib.suppress(redis.RedisError):  # else it expires on its own
            self.client.delete(heartbeat_key(self.config.prefix, self.config.name))
        self.log(f"evaluator {self.config.name}: stopped")

    def heartbeat(self) -> None:
        """Set `{prefix}heartbeat:evaluator:{name}` = JSON {pid, time, jobs}, TTL `HEARTBEAT_TTL_S`."""
        heartbeat.beat(self.client, self.config.prefix, "evaluator", self.config.name, jobs=self._jobs_done)

    # one loop ----------------------------------------------------------------------------------
    def step(self) -> BatchReport:
        """Heartbeat, take up to `batch` jobs (reclaimed first), evaluate and record them."""
        self.heartbeat()
        try:
            jobs = self._reclaim()
            reclaimed = len(jobs)
            if len(jobs) < self.config.batch:
                jobs += self._read(self.config.batch - len(jobs), block=not jobs)
        except redis.ResponseError as exc:
            if "NOGROUP" not in str(exc):
                raise
            ensure_group(self.client, self.config.prefix)  # not made yet, or lost with a Redis without its AOF
            return BatchReport()
        if not jobs:
            return BatchReport()
        t0 = time.perf_counter()
        done = self._already_done(jobs)
        todo = [j for j in jobs if j.entry_id not in done]
        self._evaluate(todo)
        if self.config.debug_sleep_s > 0:  # test hook: hold the jobs (fault tests kill -9 the worker here)
            time.sleep(self.config.debug_sleep_s)
        written = 0
        for j in todo:
            blob = encode_eval_result(j.job_id or j.entry_id.decode(), j.verdicts or [], worker=self.config.name,
                                      seconds=time.perf_counter() - t0, error=j.error, attempt=j.attempt)  # fmt: skip
            written += record_result(self.client, self.config.prefix, j.job_id or j.entry_id.decode(), blob)
        errors = sum(1 for j in todo if j.error)
        pipe = self.client.pipeline(transaction=True)
        ids = [j.entry_id for j in jobs]
        pipe.xack(jobs_key(self.config.prefix), GROUP, *ids)
        pipe.xdel(jobs_key(self.config.prefix), *ids)
        pipe.hincrby(self._k(COUNTERS), "evaluator_jobs", written)
        pipe.hincrby(self._k(COUNTERS), "evaluator_reclaimed", reclaimed)
        pipe.hincrby(self._k(COUNTERS), "evaluator_errors", errors)
        pipe.execute()
        self._jobs_done += len(jobs)
        self.heartbeat()
        duplicates = len(done) + len(todo) - written  # ran elsewhere: before we looked, or while we evaluated
        return BatchReport(len(jobs), written, duplicates, reclaimed, errors, time.perf_counter() - t0)

    def _k(self, name: str) -> str:
        return self.config.prefix + name

    def _reclaim(self) -> list[Job]:
        """Entries pending longer than `claim_idle_ms` with another consumer (or with this one before a restart)."""
        reply: Any = self.client.xautoclaim(jobs_key(self.config.prefix), GROUP, self.config.name,
                                       min_idle_time=self.config.claim_idle_ms, start_id=self._claim_cursor,
                                       count=self.config.batch)  # fmt: skip
        self._claim_cursor = reply[0]
        entries = [(eid, fields) for eid, fields in reply[1] if eid is not None]
        if not entries:
            return []
        pipe = self.client.pipeline(transaction=False)
        for eid, _ in entries:
            pipe.xpending_range(jobs_key(self.config.prefix), GROUP, min=eid, max=eid, count=1)
        pending = pipe.execute()
        attempts = [int(p[0]["times_delivered"]) if p else 2 for p in pending]
        return [self._job(eid, fields, n) for (eid, fields), n in zip(entries, attempts, strict=True)]

    def _read(self, count: int, block: bool) -> list[Job]:
        reply: Any = self.client.xreadgroup(GROUP, self.config.name, {jobs_key(self.config.prefix): ">"}, count=count,
                                       block=self.config.block_ms if block else None)  # fmt: skip
        return [self._job(eid, fields, 1) for _, entries in reply or [] for eid, fields in entries]

    @staticmethod
    def _job(entry_id: bytes, fields: dict[bytes, bytes] | None, attempt: int) -> Job:
        job = Job(entry_id, attempt)
        blob = (fields or {}).get(JOB_FIELD)
        if blob is None:
            job.error = f"stream entry {entry_id.decode()} has no '{JOB_FIELD.decode()}' field"
            return job
        try:
            job.job_id, job.base_id, job.candidates, _ = decode_eval_job(blob)
        except Exception as exc:  # bad bytes of any kind become the job's error, never the worker's crash
            job.error = f"undecodable job: {exc}"
        return job

    def _already_done(self, jobs: list[Job]) -> set[bytes]:
        keyed = [j for j in jobs if j.job_id]
        if not keyed:
            return set()
        pipe = self.client.pipeline(transaction=False)
        for j in keyed:
            pipe.exists(result_key(self.config.prefix, j.job_id))
        return {j.entry_id for j, n in zip(keyed, pipe.execute(), strict=True) if n}

    # evaluation --------------------------------------------------------------------------------
    def _evaluate(self, jobs: list[Job]) -> None:
        """Fill each job's verdicts or error: load the bases, then one `evaluate` call per candidate count K
        (one call in the usual case); a failing call is retried job by job so one bad job fails alone."""
        for j in jobs:
            if j.error:
                continue
            try:
                base = self.library.scenario(j.base_id)
            except Exception as exc:
                j.error = str(exc)
                continue
            if not isinstance(base, Scenario):
                j.error = f"{j.base_id}: is a variant, not a base scenario"
                continue
            j.base = base
        by_k: dict[int, list[Job]] = {}
        for j in jobs:
            if not j.error:
                by_k.setdefault(len(j.candidates), []).append(j)
        for group in by_k.values():
            try:
                self._run(group)
            except Exception:
                for j in group:
                    try:
                        self._run([j])
                    except Exception as exc:
                        j.error = f"evaluation failed: {type(exc).__name__}: {exc}"

    def _run(self, jobs: list[Job]) -> None:
        k = len(jobs[0].candidates)
        if k == 0:
            for j in jobs:
                j.verdicts = []
            return
        bases: list[Any] = [j.base for j in jobs]
        out = evaluate(bases, [j.candidates for j in jobs], ensemble=self.config.ensemble)
        for i, j in enumerate(jobs):
            j.verdicts = [out.verdict(i, c) for c in range(k)]
