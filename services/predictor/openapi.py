"""`python -m services.predictor.openapi [--check]`: write proto/openapi/predictor.json (services.common.openapi)."""

from __future__ import annotations

import sys

from fastapi import FastAPI

from services.common.openapi import main
from services.common.settings import ServiceSettings
from services.predictor.main import create_app


def build() -> FastAPI:
    return create_app(ServiceSettings())


if __name__ == "__main__":
    sys.exit(main("predictor", build))
