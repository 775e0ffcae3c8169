"""The evaluator worker's entry point: parse flags over `EvaluatorSettings`, connect, run `Worker` until SIGTERM
or SIGINT (it finishes the batch in hand, exits 0).

`--debug-sleep-s` (hidden from `--help`) is a test hook: the worker holds its evaluated jobs that long before
recording them, so a fault test can kill -9 it while it owns jobs.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from types import FrameType

import redis

from alignadv.curriculum.redis_library import RedisLibrary
from services.common.eval_pool import GROUP
from services.evaluator.settings import EvaluatorSettings, WorkerConfig
from services.evaluator.worker import Worker

EXIT_CONFIG = 2
EXIT_REDIS = 15


def parser(settings: EvaluatorSettings) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m services.evaluator",
        description=f"One evaluator worker: reads jobs from the Redis stream <prefix>eval:jobs as a member of the "
        f"consumer group '{GROUP}', runs the experts' batched verdicts, writes each job's result once under "
        "<prefix>eval:result:<job_id>, and takes over jobs a dead worker left pending. Stop with SIGTERM/Ctrl-C.",
    )
    p.add_argument("--name", required=True, help="consumer name, unique among the live workers (e.g. w1)")
    p.add_argument("--redis-url", default=settings.redis_url,
                   help="Redis server, redis://host:port/db (default: $REDIS_URL)")  # fmt: skip
    p.add_argument("--prefix", default=settings.prefix, help="key prefix of the library and the pool (%(default)s)")
    p.add_argument("--batch", type=int, default=4, help="most jobs evaluated together per loop (%(default)s)")
    p.add_argument("--claim-idle-ms", type=int, default=15_000,
                   help="take over jobs unacknowledged this long by another worker, ms (%(default)s); "
                   "keep it above the slowest batch")  # fmt: skip
    p.add_argument("--block-ms", type=int, default=500, help="how long one read waits for new jobs, ms (%(default)s)")
    p.add_argument("--ensemble", action=argparse.BooleanOptionalAction, default=True,
                   help="rule + search expert ensemble, as expert.evaluate's default (%(default)s)")  # fmt: skip
    p.add_argument("--debug-sleep-s", type=float, default=0.0, help=argparse.SUPPRESS)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser(EvaluatorSettings()).parse_args(argv)
    if not args.redis_url:
        print("evaluator: no Redis server: pass --redis-url or set REDIS_URL", file=sys.stderr)
        return EXIT_CONFIG
    try:
        config = WorkerConfig(
            name=args.name, prefix=args.prefix, batch=args.batch, claim_idle_ms=args.claim_idle_ms,
            block_ms=args.block_ms, ensemble=args.ensemble, debug_sleep_s=args.debug_sleep_s,
        )  # fmt: skip
    except ValueError as exc:
        print(f"evaluator: {exc}", file=sys.stderr)
        return EXIT_CONFIG
    client = RedisLibrary.from_url(args.redis_url, prefix=args.prefix).client
    worker = Worker(config, client)

    def _stop(signum: int, frame: FrameType | None) -> None:
        worker.stop()

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    t0 = time.monotonic()
    try:
        worker.run()
    except redis.RedisError as exc:
        print(f"evaluator {args.name}: Redis at {args.redis_url} unavailable: {exc}", file=sys.stderr)
        return EXIT_REDIS
    print(f"evaluator {args.name}: ran {time.monotonic() - t0:.1f} s", file=sys.stderr)
    return 0
