"""Rules for the test suite itself: a broken install fails the tests instead of skipping them.

`pytest.importorskip` is only for optional extras; every package pyproject.toml requires (runtime
dependencies and the dev extras the tests run with) is imported plainly.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
IMPORT_NAMES = {"pyyaml": "yaml", "pillow": "PIL", "protobuf": "google", "grpcio-tools": "grpc_tools"}


def _required_imports() -> set[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    specs = [*project["dependencies"], *project["optional-dependencies"]["dev"]]
    names = {re.split(r"[\[<>=!~; ]", spec, maxsplit=1)[0].lower() for spec in specs}
    return {IMPORT_NAMES.get(n, n.replace("-", "_")) for n in names}


def test_no_importorskip_on_required_packages() -> None:
    required = _required_imports()
    assert {"ray", "mlflow", "torch", "gymnasium", "shapely"} <= required
    pattern = re.compile(r"importorskip\(\s*[\"']([\w.]+)[\"']")
    offenders = [
        f"{path.relative_to(ROOT)}:{n}: importorskip({m.group(1)!r}) on a required package: import it plainly"
        for path in sorted((ROOT / "tests").rglob("*.py"))
        for n, line in enumerate(path.read_text().splitlines(), 1)
        if (m := pattern.search(line)) and m.group(1).split(".")[0] in required
    ]
    assert offenders == []
