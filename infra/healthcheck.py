"""Container health check of the services without an HTTP port (docker-compose.yml: evaluator, coordinator, learner).

Exit 0 while the process's heartbeat key `{prefix}heartbeat:{service}:{name}` (services/common/heartbeat.py, TTL
10 s) exists in Redis, else 1 with one line; Redis and the prefix come from the services' own settings (REDIS_URL,
ALIGNADV_LIBRARY_PREFIX). The name is the process's `--name` (in compose: the evaluator's is the container's
$HOSTNAME; the coordinator's and learner's their defaults). The HTTP services (generator, predictor, MLflow)
are checked with urllib one-liners instead. It never prints the Redis URL (a managed Redis's carries a password).

    python infra/healthcheck.py evaluator "$HOSTNAME"
    python infra/healthcheck.py coordinator coordinator-0
"""

from __future__ import annotations

import argparse
import sys

import redis

from services.common.heartbeat import key
from services.common.settings import ServiceSettings

TIMEOUT_S = 3.0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python infra/healthcheck.py", description=__doc__.split("\n\n")[0])
    p.add_argument("service", help="heartbeat service: evaluator, coordinator, learner")
    p.add_argument("name", help="heartbeat name: the process's --name")
    args = p.parse_args(argv)
    settings = ServiceSettings()
    beat = key(settings.library_prefix, args.service, args.name)
    try:
        client = redis.Redis.from_url(settings.redis_url, socket_timeout=TIMEOUT_S, socket_connect_timeout=TIMEOUT_S)
        alive = bool(client.exists(beat))
    except redis.RedisError as exc:
        print(f"unhealthy: Redis unavailable ({type(exc).__name__})")
        return 1
    if not alive:
        print(f"unhealthy: no heartbeat {beat}")
        return 1
    print(f"healthy: {beat}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
