"""Importing the package and its core layers stays light: no heavy framework is pulled in by accident.

Each import runs in a fresh interpreter (a subprocess), so modules imported by other tests cannot
hide a regression. Heavy frameworks belong to the edges: gymnasium to `sim.envs` and
`envs_registration`, torch / ray / mlflow to `rl`, fastapi / redis to the services.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("gymnasium", "torch", "ray", "mlflow", "fastapi", "redis")

PROBE = """
import json, sys
import {module}
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))
"""


def _heavy_after_import(module: str) -> list[str]:
    out = subprocess.run(
        [sys.executable, "-c", PROBE.format(module=module, heavy=HEAVY)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert out.returncode == 0, f"import {module} failed: {out.stderr.strip().splitlines()[-1:]}"
    return list(json.loads(out.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize(
    "module",
    [
        "alignadv",
        "alignadv.scenario",
        "alignadv.scenario.types",
        "alignadv.scenario.codec",
        "alignadv.scenario.dataset",
        "alignadv.scenario.quality",
        "alignadv.scenario.synth.generate",
        "alignadv.geometry",
        "alignadv.sim.core",
        "alignadv.expert.evaluate",
    ],
)
def test_core_imports_no_heavy_framework(module: str) -> None:
    assert _heavy_after_import(module) == [], f"import {module} pulled in heavy frameworks"


def test_env_registration_is_explicit_and_works() -> None:
    """`import alignadv` registers nothing; `import alignadv.envs_registration` registers the env."""
    code = (
        "import alignadv, gymnasium\n"
        "before = 'AlignADV-Scenario-v0' in gymnasium.registry\n"
        "import alignadv.envs_registration\n"
        "spec = gymnasium.spec('AlignADV-Scenario-v0')\n"
        "print(before, spec.entry_point, spec.vector_entry_point)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [
        "False",
        "alignadv.sim.envs:AlignADVScenarioEnv",
        "alignadv.sim.envs:AlignADVVectorEnv",
    ]
