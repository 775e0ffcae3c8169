"""The evaluator pool's Redis Streams protocol and its client (DESIGN.md "Services", "Redis layout").

A job is the K candidate variants of one library base scenario (proto `EvalJob`), added to the stream
`{prefix}eval:jobs` (field `job`) that the worker processes (`services.evaluator`) read as the consumer group
`evaluators`. A worker writes a job's verdicts (proto `EvalResult`, or its error) once, under
`{prefix}eval:result:{job_id}` (SET NX with a TTL), and in the same Lua step adds a notification
(field `job_id`) to `{prefix}eval:results`; so a job run twice (reclaimed from a worker thought dead) keeps
its first verdict and notifies once. Workers announce themselves with `{prefix}heartbeat:evaluator:{name}`
(short TTL) and count in the `{prefix}counters` hash.

`EvalPoolClient.evaluate` has the signature of `alignadv.expert.evaluate.evaluate`, so the generator takes it
as its `evaluator`. This module holds no algorithm and must never evaluate anything itself.
"""

from __future__ import annotations

import time
import uuid
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, cast

import numpy as np
import redis

from alignadv.errors import AlignADVError, CodecError
from alignadv.expert.evaluate import Candidates, ExpertVerdicts
from alignadv.scenario.codec import decode_eval_result, encode_eval_job, verdict_from_pb
from alignadv.scenario.types import AdversarialVariant, Scenario, Verdict
from services.common import heartbeat

DEFAULT_PREFIX = "alignadv:"
GROUP = "evaluators"
"""The consumer group every worker joins."""
JOB_FIELD = b"job"
"""The field of a job stream entry that holds the `EvalJob` bytes."""
RESULT_TTL_S = 3600
"""How long a result key lives (s): longer than any client waits, so a late duplicate still finds it."""
RESULTS_MAXLEN = 10_000
"""Approximate cap of the notification stream (`XADD MAXLEN ~`); results themselves live in their keys."""
HEARTBEAT_TTL_S = heartbeat.TTL_S
"""s; a worker whose heartbeat key is older than this is not counted alive (`services.common.heartbeat`: the
key `{prefix}heartbeat:evaluator:{name}` = {pid, time, ...}, the form the launcher reads for every service)."""
COUNTERS = "counters"
"""The shared counter hash (the library's `counters`): evaluator_jobs, evaluator_reclaimed, evaluator_errors."""


def jobs_key(prefix: str) -> str:
    return f"{prefix}eval:jobs"


def results_key(prefix: str) -> str:
    return f"{prefix}eval:results"


def result_key(prefix: str, job_id: str) -> str:
    return f"{prefix}eval:result:{job_id}"


def heartbeat_key(prefix: str, name: str) -> str:
    return heartbeat.key(prefix, "evaluator", name)


class EvaluatorUnavailableError(AlignADVError):
    """Jobs did not finish in time: no worker, or too few for the load (the message says which)."""

    exit_code = 20


class EvaluationJobError(AlignADVError):
    """A worker could not evaluate a job (unknown base scenario, undecodable job, candidates that do not fit)."""

    exit_code = 21


_RECORD = """
if redis.call('SET', KEYS[1], ARGV[1], 'NX', 'EX', tonumber(ARGV[2])) then
  redis.call('XADD', KEYS[2], 'MAXLEN', '~', tonumber(ARGV[3]), '*', 'job_id', ARGV[4])
  return 1
end
return 0
"""


def record_result(client: redis.Redis, prefix: str, job_id: str, result: bytes) -> bool:
    """Write a job's `EvalResult` bytes unless it already has one, and notify; True when this call wrote it.

    One Lua script: the SET NX and the notification happen together or not at all."""
    keys = [result_key(prefix, job_id), results_key(prefix)]
    args: list[Any] = [result, RESULT_TTL_S, RESULTS_MAXLEN, job_id]
    return bool(client.eval(_RECORD, 2, *keys, *args))


def ensure_group(client: redis.Redis, prefix: str) -> None:
    """Create the jobs stream and the `evaluators` group (from the stream's start) unless they exist."""
    try:
        client.xgroup_create(jobs_key(prefix), GROUP, id="0", mkstream=True)
    except redis.ResponseError as exc:
        if "BUSYGROUP" not in str(exc):
            raise


def workers_alive(client: redis.Redis, prefix: str) -> int:
    """How many workers have a live heartbeat key."""
    return sum(1 for _ in client.scan_iter(match=heartbeat_key(prefix, "*"), count=100))


@contextmanager
def _redis_errors() -> Iterator[None]:
    try:
        yield
    except redis.RedisError as exc:
        raise EvaluatorUnavailableError(f"evaluator pool: Redis unavailable ({exc})") from None


class EvalPoolClient:
    """Submits jobs to the evaluator pool and waits for their verdicts (module docstring)."""

    def __init__(self, client: redis.Redis, prefix: str = DEFAULT_PREFIX, timeout_s: float = 60.0) -> None:
        self.client = client
        self.prefix = prefix
        self.timeout_s = timeout_s

    def submit(self, base_id: str, candidates: list[AdversarialVariant]) -> str:
        """Queue one job (the candidates of library scenario `base_id`); its job id (uuid4 hex)."""
        job_id = uuid.uuid4().hex
        self._queue([(job_id, encode_eval_job(job_id, base_id, list(candidates), time.time()))])
        return job_id

    def _queue(self, jobs: list[tuple[str, bytes]]) -> None:
        with _redis_errors():
            pipe = self.client.pipeline(transaction=False)
            for _, blob in jobs:
                pipe.xadd(jobs_key(self.prefix), {JOB_FIELD: blob})
            pipe.execute()

    def workers_alive(self) -> int:
        """How many evaluator workers have a live heartbeat (`{prefix}heartbeat:evaluator:*`)."""
        with _redis_errors():
            return workers_alive(self.client, self.prefix)

    def wait(self, job_ids: Sequence[str], timeout_s: float | None = None) -> dict[str, list[Verdict]]:
        """The verdicts of every job, in candidate order, once all have a result.

        Raises EvaluationJobError for the first job (in `job_ids` order) whose worker reported an error, and
        EvaluatorUnavailableError when some are still pending after `timeout_s` (default: the client's) or Redis
        cannot be reached."""
        with _redis_errors():
            return self._wait(job_ids, self.timeout_s if timeout_s is None else timeout_s)

    def _wait(self, job_ids: Sequence[str], timeout: float) -> dict[str, list[Verdict]]:
        deadline = time.monotonic() + timeout
        pending = list(dict.fromkeys(job_ids))
        blobs: dict[str, bytes] = {}
        last = self._last_notification()  # before the first look: no result can slip between look and block
        while True:
            if pending:
                found: list[bytes | None] = cast(Any, self.client.mget([result_key(self.prefix, j) for j in pending]))
                blobs.update({j: b for j, b in zip(pending, found, strict=True) if b is not None})
                pending = [j for j in pending if j not in blobs]
            if not pending:
                return {j: _verdicts(j, blobs[j]) for j in dict.fromkeys(job_ids)}
            left = deadline - time.monotonic()
            if left <= 0:
                alive = self.workers_alive()
                raise EvaluatorUnavailableError(
                    f"{len(pending)} of {len(set(job_ids))} evaluator jobs still pending after {timeout:.1f} s; "
                    f"{alive} evaluator worker{'s' if alive != 1 else ''} alive"
                    + ("" if alive else " (start one: python -m services.evaluator --name w1)")
                )
            block_ms = max(1, int(min(left, 0.5) * 1000))
            got: Any = self.client.xread({results_key(self.prefix): last}, block=block_ms)
            for _, entries in got or []:
                if entries:
                    last = entries[-1][0]

    def _last_notification(self) -> bytes | str:
        newest: Any = self.client.xrevrange(results_key(self.prefix), count=1)
        return bytes(newest[0][0]) if newest else "0-0"

    def evaluate(self, scenarios: Sequence[Scenario], candidates: Candidates) -> ExpertVerdicts:
        """Verdicts [B, K] for B scenarios with K candidates each, like `alignadv.expert.evaluate.evaluate`, from
        the pool: one job per scenario, submitted together, waited for together.

        Every scenario must already be in the library under this prefix (the workers read `scenario:{id}` through
        `RedisLibrary`), and every candidate must be an AdversarialVariant (the protocol carries no None = the
        unperturbed log; ValueError otherwise, as for unequal K). Raises EvaluationJobError /
        EvaluatorUnavailableError (see `wait`)."""
        b = len(scenarios)
        if len(candidates) != b:
            raise ValueError(f"{b} scenarios but {len(candidates)} candidate lists")
        k = len(candidates[0]) if b else 0
        if any(len(c) != k for c in candidates):
            raise ValueError("every scenario needs the same number K of candidates")
        jobs: list[tuple[str, bytes]] = []
        for s, cands in zip(scenarios, candidates, strict=True):
            variants = [v for v in cands if v is not None]
            if len(variants) != len(cands):
                raise ValueError(f"{s.id}: the evaluator pool judges variants only (a candidate is None)")
            job_id = uuid.uuid4().hex
            jobs.append((job_id, encode_eval_job(job_id, s.id, variants, time.time())))
        if jobs:
            self._queue(jobs)
        results = self.wait([j for j, _ in jobs])
        return assemble([results[j] for j, _ in jobs], k)


def _verdicts(job_id: str, blob: bytes) -> list[Verdict]:
    try:
        msg = decode_eval_result(blob)
    except CodecError as exc:
        raise EvaluationJobError(f"evaluator job {job_id}: unreadable result ({exc})") from None
    if msg.error:
        raise EvaluationJobError(f"evaluator job {job_id} (worker {msg.worker or '?'}): {msg.error}")
    return [verdict_from_pb(v) for v in msg.verdicts]


def assemble(rows: Sequence[Sequence[Verdict]], k: int) -> ExpertVerdicts:
    """ExpertVerdicts [B, K] from B lists of K verdicts (float fields as float32, as `evaluate` gives them)."""
    if any(len(r) != k for r in rows):
        raise EvaluationJobError(f"an evaluator result has {sorted({len(r) for r in rows})} verdicts, expected {k}")
    b = len(rows)

    def field(name: str, dtype: type) -> Any:
        return np.array([[getattr(v, name) for v in r] for r in rows], dtype=dtype).reshape(b, k)

    return ExpertVerdicts(
        collision=field("collision", np.bool_),
        route_completion=field("route_completion", np.float32),
        min_ttc=field("min_ttc", np.float32),
        solvable=field("solvable", np.bool_),
    )
