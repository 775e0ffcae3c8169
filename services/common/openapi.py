"""Each HTTP service's OpenAPI as its contract file `proto/openapi/<service>.json` (drift-checked by a test).

`python -m services.generator.openapi [--check]` and `python -m services.predictor.openapi [--check]` write
(or, with --check, compare) their file through `main` here; the apps are built without starting them (no
Redis, no model): routes and models only. This module imports no service (services.common is below them).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "proto" / "openapi"


def document(app: Any) -> str:
    """The app's OpenAPI JSON text, deterministic (sorted keys, trailing newline)."""
    return json.dumps(app.openapi(), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def path_of(name: str) -> Path:
    return OUT / f"{name}.json"


def main(name: str, build: Callable[[], Any], argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=f"python -m services.{name}.openapi", description=__doc__)
    parser.add_argument("--check", action="store_true", help="exit 1 when the file differs; write nothing")
    args = parser.parse_args(argv)
    text, path = document(build()), path_of(name)
    if args.check:
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            print(f"stale: {path.relative_to(ROOT)} (run python -m services.{name}.openapi)", file=sys.stderr)
            return 1
        return 0
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    print(f"wrote {path.relative_to(ROOT)}")
    return 0
