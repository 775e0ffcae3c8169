"""Settings every service reads at start-up (pydantic-settings, built once in `main`, passed down).

`REDIS_URL` (also `ALIGNADV_REDIS_URL`) names the scenario library's server; `ALIGNADV_API_TOKEN`, when set,
is the bearer token every mutating endpoint requires; `ALIGNADV_LIBRARY_PREFIX` the library's key prefix;
`ALIGNADV_HOST` the bind address (127.0.0.1: never exposed by default); `ALIGNADV_MAX_UPLOAD_BYTES` the
largest upload a service accepts. Nothing else in services/ reads the environment.
"""

from __future__ import annotations

from pydantic import AliasChoices, Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

MiB = 1 << 20


class ServiceSettings(BaseSettings):
    """The shared settings (module docstring)."""

    model_config = SettingsConfigDict(env_prefix="ALIGNADV_", extra="ignore")

    redis_url: str = Field(
        default="redis://127.0.0.1:6379/0",
        validation_alias=AliasChoices("REDIS_URL", "ALIGNADV_REDIS_URL"),
        description="The scenario library's Redis server.",
    )
    api_token: SecretStr | None = Field(
        default=None, description="Bearer token of the mutating endpoints; unset: no token required."
    )
    library_prefix: str = Field(default="alignadv:", description="Key prefix of the scenario library in Redis.")
    host: str = Field(default="127.0.0.1", description="Bind address of the HTTP services.")
    max_upload_bytes: int = Field(default=20 * MiB, gt=0, description="Largest accepted upload (413 beyond).")


def get_service_settings() -> ServiceSettings:
    return ServiceSettings()
