"""Process-wide settings from `ALIGNADV_*` environment variables (pydantic-settings).

This is the only module that reads the environment (STYLE habit 4). Build `Settings()` once at
start-up (CLI entry, service lifespan) and pass values down; library code takes explicit arguments.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import AliasChoices, Field
from pydantic_settings import BaseSettings, SettingsConfigDict

REPO_ROOT = Path(__file__).resolve().parents[1]
"""The source checkout this package runs from (editable install), used to resolve defaults."""


def resolve_path(path: Path) -> Path:
    """Resolve a relative path against the working directory, else against the repository root."""
    if path.is_absolute():
        return path
    here = Path.cwd() / path
    if here.exists():
        return here.resolve()
    return (REPO_ROOT / path).resolve()


class Settings(BaseSettings):
    """Settings shared by the CLI, the demo, the tests and (later) the services."""

    model_config = SettingsConfigDict(env_prefix="ALIGNADV_", extra="ignore")

    scenarionet_dir: Path = Field(
        default=Path("../shared/data/scenarionet"),
        description="Folder with the real ScenarioNet pickles (not redistributed; may be absent).",
    )
    runs_dir: Path = Field(default=Path("runs"), description="Where demo and job outputs go.")
    mlflow_tracking_uri: str | None = Field(
        default=None, description="MLflow tracking server URL; None: a sqlite store under <runs_dir>/mlruns."
    )
    ci: bool = Field(
        default=False,
        validation_alias=AliasChoices("CI", "ALIGNADV_CI"),
        description="Non-interactive mode: no prompts, no progress bars (the standard CI variable).",
    )

    def real_data_dir(self) -> Path | None:
        """The real-data folder if it exists, else None."""
        path = resolve_path(self.scenarionet_dir)
        return path if path.is_dir() else None


def get_settings() -> Settings:
    return Settings()
