"""`python -m services.generator --host 127.0.0.1 --port 8001 [--model PATH] [--evaluation pool|inprocess]
[--eval-timeout-s 60]`: the generator server under uvicorn (REDIS_URL, ALIGNADV_* settings from the environment)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

import uvicorn

from services.common.settings import get_service_settings
from services.generator.config import FINETUNED, GeneratorConfig
from services.generator.main import create_app


def main(argv: list[str] | None = None) -> None:
    settings = get_service_settings()
    parser = argparse.ArgumentParser(prog="python -m services.generator", description=__doc__)
    parser.add_argument("--host", default=settings.host, help="bind address (default ALIGNADV_HOST or 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8001)
    parser.add_argument("--model", type=Path, default=FINETUNED, help="generator checkpoint (default: fine-tuned)")
    parser.add_argument("--evaluation", choices=("pool", "inprocess"), default="pool",
                        help="verdicts from the evaluator pool (default) or the experts in this process")  # fmt: skip
    parser.add_argument("--eval-timeout-s", type=float, default=60.0, help="wait for the pool's verdicts")
    parser.add_argument("--log-level", default="info")
    args = parser.parse_args(argv)
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    config = GeneratorConfig(model=args.model, evaluation=args.evaluation, eval_timeout_s=args.eval_timeout_s)
    uvicorn.run(create_app(settings, config), host=args.host, port=args.port, log_level=args.log_level)


if __name__ == "__main__":
    main()
