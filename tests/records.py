"""Compare a run with a recorded JSON file under results/, or rewrite it under `pytest --record`.

Recorded figures change only through that explicit flag, never as a side effect of `make test`.
Numbers compare with a relative tolerance (1e-6), everything else exactly; a difference is reported
as one line per differing key.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def _flatten(doc: Any, prefix: str = "") -> dict[str, Any]:
    """{"a.b[0].c": value} for every leaf of a JSON document; lists also record their length."""
    if isinstance(doc, dict):
        out: dict[str, Any] = {}
        for key, val in doc.items():
            out |= _flatten(val, f"{prefix}.{key}" if prefix else str(key))
        return out
    if isinstance(doc, list):
        out = {f"{prefix}.len": len(doc)}
        for i, val in enumerate(doc):
            out |= _flatten(val, f"{prefix}[{i}]")
        return out
    return {prefix: doc}


def _same(a: Any, b: Any) -> bool:
    numbers = (int, float)
    if isinstance(a, numbers) and isinstance(b, numbers) and not isinstance(a, bool) and not isinstance(b, bool):
        return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9)
    return bool(a == b)


def differences(run: Any, recorded: Any) -> list[str]:
    """One line per key whose value differs between `run` and `recorded` (missing keys included)."""
    new, old = _flatten(run), _flatten(recorded)
    lines = []
    for key in sorted(new.keys() | old.keys()):
        if key not in old:
            lines.append(f"{key}: {new[key]!r} (not recorded)")
        elif key not in new:
            lines.append(f"{key}: recorded {old[key]!r}, missing in this run")
        elif not _same(new[key], old[key]):
            lines.append(f"{key}: {new[key]!r} (recorded {old[key]!r})")
    return lines


def check_record(doc: Any, path: Path, *, record: bool, how: str) -> None:
    """Rewrite `path` with `doc` when `record`, else assert that `doc` matches it; `how` says how to re-record."""
    if record:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(doc, indent=2) + "\n")
        return
    assert path.is_file(), f"{path} is not recorded yet: {how}"
    diff = differences(doc, json.loads(path.read_text()))
    assert not diff, f"{path} differs from this run ({how} if the change is intended):\n" + "\n".join(diff[:20])
