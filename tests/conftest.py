"""Shared fixtures. Real ScenarioNet files are found through settings (never copied into the repo);
tests that need them skip, with that reason, when the folder is absent."""

from __future__ import annotations

from pathlib import Path

import pytest

from alignadv.settings import get_settings


@pytest.fixture(scope="session")
def real_data_dir() -> Path:
    path = get_settings().real_data_dir()
    if path is None:
        pytest.skip(
            f"real ScenarioNet data not found at {get_settings().scenarionet_dir} (set ALIGNADV_SCENARIONET_DIR)"
        )
    return path


@pytest.fixture(scope="session")
def real_files(real_data_dir: Path) -> list[Path]:
    files = sorted(real_data_dir.rglob("*.pkl"))
    if not files:
        pytest.skip(f"no .pkl files under {real_data_dir}")
    return files
