"""The learner's env hook: builds, inside the EnvRunner's process, the closed-loop sampler over the Redis
library with the generator server as its variant source (`make_sampler`, a picklable factory for RLlib)."""

from __future__ import annotations

import itertools
from typing import Any

from alignadv.curriculum.closed_loop import ClosedLoopConfig, ClosedLoopSampler
from alignadv.curriculum.redis_library import RedisLibrary
from services.common.http_client import GeneratorClient


def make_sampler(
    worker_index: int,
    *,
    redis_url: str,
    prefix: str,
    generator_url: str | None,
    token: str | None,
    config: ClosedLoopConfig,
    mode: str = "solvable",
    k: int = 32,
    seed: int = 0,
    timeout_s: float = 60.0,
) -> ClosedLoopSampler:
    """The closed-loop sampler of EnvRunner `worker_index`; `generator_url` None: the trigger never perturbs."""
    library = RedisLibrary.from_url(redis_url, prefix=prefix)
    request = None
    if generator_url:
        client = GeneratorClient(generator_url, token=token, timeout_s=timeout_s)
        serial = itertools.count()

        def request(base_id: str) -> str | None:
            reply: dict[str, Any] = client.generate(
                base_id, mode=mode, k=k, seed=seed + 1000 * worker_index + next(serial)
            )
            vid = reply.get("variant_id")
            return str(vid) if vid else None

    return ClosedLoopSampler(library, config, request_variant=request)
