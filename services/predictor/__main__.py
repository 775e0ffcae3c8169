"""`python -m services.predictor --host 127.0.0.1 --port 8002`: the predictor server under uvicorn
(REDIS_URL, ALIGNADV_* settings from the environment)."""

from __future__ import annotations

import argparse
import logging

import uvicorn

from services.common.settings import get_service_settings
from services.predictor.main import create_app


def main(argv: list[str] | None = None) -> None:
    settings = get_service_settings()
    parser = argparse.ArgumentParser(prog="python -m services.predictor", description=__doc__)
    parser.add_argument("--host", default=settings.host, help="bind address (default ALIGNADV_HOST or 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8002)
    parser.add_argument("--log-level", default="info")
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level=args.log_level)


if __name__ == "__main__":
    main()
