"""`python -m services.generator.openapi [--check]`: write proto/openapi/generator.json (services.common.openapi)."""

from __future__ import annotations

import sys

from fastapi import FastAPI

from services.common.openapi import main
from services.common.settings import ServiceSettings
from services.generator.config import GeneratorConfig
from services.generator.main import create_app


def build() -> FastAPI:
    """The app as the contract sees it (in-process evaluation: no pool needed to build it)."""
    return create_app(ServiceSettings(), GeneratorConfig(evaluation="inprocess"))


if __name__ == "__main__":
    sys.exit(main("generator", build))
