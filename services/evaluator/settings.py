"""The evaluator worker's configuration: `WorkerConfig` (what one worker does) and `EvaluatorSettings` (its
environment: `REDIS_URL` or `ALIGNADV_REDIS_URL`, `ALIGNADV_LIBRARY_PREFIX`, as the other services read them), read
once at start by `main`; command-line flags override. No default server: a worker without one exits with a line."""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.eval_pool import DEFAULT_PREFIX


@dataclass(frozen=True)
class WorkerConfig:
    """One worker.

    name:          consumer name in the `evaluators` group (unique per live worker) and heartbeat key suffix.
    prefix:        Redis key prefix of the library and the pool.
    batch:         most jobs held and evaluated together per loop.
    claim_idle_ms: ms a job must sit unacknowledged with another worker before this one takes it over (longer
                   than the slowest batch, else live workers' jobs are run twice; the result is still written once).
    block_ms:      ms one XREADGROUP waits for new jobs (also bounds how late a stop signal is noticed).
    ensemble:      the rule + search expert ensemble (as `expert.evaluate`'s default), else the rule expert only.
    debug_sleep_s: test hook: seconds to hold evaluated jobs before recording them (fault tests kill -9 here).
    """

    name: str
    prefix: str = DEFAULT_PREFIX
    batch: int = 4
    claim_idle_ms: int = 15_000
    block_ms: int = 500
    ensemble: bool = True
    debug_sleep_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.name or any(c in self.name for c in " *?[]"):
            raise ValueError(f"worker name must be non-empty without spaces or glob characters, got {self.name!r}")
        if self.batch < 1 or self.claim_idle_ms < 1 or self.block_ms < 1:
            raise ValueError("batch, claim_idle_ms and block_ms must be >= 1")


class EvaluatorSettings(BaseSettings):
    """Environment of an evaluator worker process."""

    model_config = SettingsConfigDict(env_prefix="ALIGNADV_EVALUATOR_", extra="ignore")

    redis_url: str | None = Field(
        default=None,
        validation_alias=AliasChoices("REDIS_URL", "ALIGNADV_REDIS_URL"),
        description="The Redis server of the library and the job streams (redis://host:port/db).",
    )
    prefix: str = Field(
        default=DEFAULT_PREFIX,
        validation_alias=AliasChoices("ALIGNADV_LIBRARY_PREFIX", "ALIGNADV_EVALUATOR_PREFIX"),
        description="Key prefix of the library and the pool (the same variable as the other services').",
    )
