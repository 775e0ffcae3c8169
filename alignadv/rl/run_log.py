"""Library chatter of a job goes to the job's log file, not the terminal.

Ray/RLlib (deprecation notices, "You are running TD3 on the new API stack!", GPU hints), MLflow
and alembic (database creation) and Python warnings log through the standard `logging` module;
`library_logs_to(path)` points those loggers at one file for the duration of a job and puts them
back afterwards, so the terminal shows only what the command itself reports (its progress,
results and errors). Nothing here changes what is logged, only where it goes.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LIBRARY_LOGGERS = ("ray", "mlflow", "alembic", "py.warnings", "filelock", "urllib3", "alignadv", "gymnasium")
"""Loggers redirected to the job's log file (their children follow)."""
FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def _configured(prefixes: tuple[str, ...]) -> list[str]:
    """The prefixes plus every existing child logger that carries handlers or stops propagation
    (RLlib sets up "ray.rllib" with its own stream handler)."""
    names = list(prefixes)
    for name, logger in list(logging.root.manager.loggerDict.items()):
        if not isinstance(logger, logging.Logger) or name in prefixes:
            continue
        if any(name.startswith(p + ".") for p in prefixes) and (logger.handlers or not logger.propagate):
            names.append(name)
    return names


@contextmanager
def library_logs_to(path: str | Path) -> Iterator[Path]:
    """Send `LIBRARY_LOGGERS` (and Python warnings) to `path` (appended) until the block ends."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(target, encoding="utf-8")
    handler.setFormatter(logging.Formatter(FORMAT))
    saved = {}
    for name in _configured(LIBRARY_LOGGERS):
        logger = logging.getLogger(name)
        saved[name] = (logger.handlers[:], logger.propagate)
        is_root = name in LIBRARY_LOGGERS
        logger.handlers = [handler] if is_root else []
        logger.propagate = not is_root
    logging.captureWarnings(True)
    try:
        yield target
    finally:
        logging.captureWarnings(False)
        for name, (handlers, propagate) in saved.items():
            logger = logging.getLogger(name)
            logger.handlers, logger.propagate = handlers, propagate
        handler.close()
