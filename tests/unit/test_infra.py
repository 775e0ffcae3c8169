"""docker-compose.yml and infra/Dockerfile are consistent with what runs locally (no Docker here).

The compose file must parse, build from infra/Dockerfile, and run commands that exist in this
checkout; environment variables must be settings the package actually reads.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from alignadv.settings import Settings

ROOT = Path(__file__).resolve().parents[2]


def _compose() -> dict:  # type: ignore[type-arg]
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_compose_services_build_from_our_dockerfile() -> None:
    services = _compose()["services"]
    assert {"demo", "cli"} <= set(services)
    for name, svc in services.items():
        assert svc["build"]["dockerfile"] == "infra/Dockerfile", name
        assert (ROOT / svc["build"]["context"] / svc["build"]["dockerfile"]).is_file()


def test_compose_environment_names_real_settings() -> None:
    known = {f"ALIGNADV_{name.upper()}" for name in Settings.model_fields} | {"CI"}
    for name, svc in _compose()["services"].items():
        assert set(svc["environment"]) <= known, f"{name}: unknown variables {set(svc['environment']) - known}"


def test_compose_demo_entrypoint_is_importable_locally() -> None:
    entry = _compose()["services"]["demo"]["entrypoint"]
    assert entry[:2] == ["python", "-m"]
    out = subprocess.run([sys.executable, "-c", f"import importlib; importlib.import_module('{entry[2]}')"])
    assert out.returncode == 0


def test_dockerfile_copies_what_the_package_needs() -> None:
    text = (ROOT / "infra" / "Dockerfile").read_text()
    for needed in ("pyproject.toml", "alignadv", "proto", "torch==2.13.0", "ENTRYPOINT"):
        assert needed in text, needed
    assert "ALIGNADV_SCENARIONET_DIR" in text
