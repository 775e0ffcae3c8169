"""The import contracts of pyproject.toml (`lint-imports`, run by `make lint`) catch what they promise.

A copy of the package with planted violations (an upward import, a cycle, a service framework, torch
in the data layer, an import of services/) must break each contract and name the offending line;
the unmodified copy must keep them all. A second check keeps the contracts complete as packages
land: an optional package (generator, predictor) that exists must be named in the frameworks
contract itself, not only through its wildcard, and a services/ folder must be a root package with
its services independent of each other.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")
OPTIONAL_CORE = ("generator", "predictor")  # must never import service frameworks once they exist

PLANTED = '''"""Planted import violations (tests/unit/test_import_contracts.py)."""

import ray
import services.generator
import torch

from alignadv.sim import core
'''


def _lint(tree: Path) -> subprocess.CompletedProcess[str]:
    assert LINT_IMPORTS.is_file(), f"{LINT_IMPORTS} missing: `make setup` installs import-linter (dev extras)"
    env = os.environ | {"PYTHONPATH": str(tree)}
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache"], cwd=tree, env=env, capture_output=True, text=True, timeout=300, check=False
    )


def _n_contracts() -> int:
    return len(_config()["tool"]["importlinter"]["contracts"])


def _copy_project(tmp_path: Path) -> Path:
    tree = tmp_path / "tree"
    shutil.copytree(ROOT / "alignadv", tree / "alignadv", ignore=shutil.ignore_patterns("__pycache__"))
    if (ROOT / "services").is_dir():
        shutil.copytree(ROOT / "services", tree / "services", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tree / "pyproject.toml")
    return tree


def test_unmodified_copy_keeps_every_contract(tmp_path: Path) -> None:
    out = _lint(_copy_project(tmp_path))
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"Contracts: {_n_contracts()} kept, 0 broken." in out.stdout


def test_planted_violations_break_each_contract_naming_the_line(tmp_path: Path) -> None:
    tree = _copy_project(tmp_path)
    (tree / "alignadv" / "scenario" / "_planted.py").write_text(PLANTED)
    (tree / "services" / "common" / "_planted.py").write_text("import services.learner\n")
    (tree / "services" / "generator" / "_planted.py").write_text("import services.predictor\n")
    out = _lint(tree)
    text = out.stdout
    assert out.returncode == 1, text + out.stderr
    # a new contract needs a planted violation of its own here
    assert f"Contracts: 0 kept, {_n_contracts()} broken." in text, text.split("Broken contracts")[0]
    for line in (
        "alignadv.scenario is not allowed to import alignadv.sim:",
        "- alignadv.scenario._planted -> alignadv.sim.core (l.7)",
        "- .scenario -> .sim (1 import)",  # the acyclic contract names the cycle-breaking dependency
        "alignadv.scenario._planted -> ray (l.3)",
        "alignadv.scenario._planted -> torch (l.5)",
        "alignadv.scenario._planted -> services.generator (l.4)",
        "services.common._planted -> services.learner (l.1)",
        "services.generator._planted -> services.predictor (l.1)",
    ):
        assert line in text, f"missing from lint-imports output: {line!r}"


# ---------------------------------------------------------------------------------------------
# completeness as packages land


def contract_gaps(root: Path, config: dict[str, Any]) -> list[str]:
    """One line per missing contract entry for the packages that exist under `root`."""
    linter = config["tool"]["importlinter"]
    contracts = {c["id"]: c for c in linter["contracts"]}
    gaps = []
    sources = set(contracts["no-service-frameworks"]["source_modules"])
    for name in OPTIONAL_CORE:
        if (root / "alignadv" / name / "__init__.py").is_file() and f"alignadv.{name}" not in sources:
            gaps.append(
                f"alignadv/{name} exists: replace 'alignadv.{name}.**' by 'alignadv.{name}' in the "
                "no-service-frameworks contract (pyproject.toml)"
            )
    services = root / "services"
    if services.is_dir():
        if "services" not in linter["root_packages"]:
            gaps.append("services/ exists: add 'services' to [tool.importlinter] root_packages (pyproject.toml)")
        found = {f"services.{p.name}" for p in services.iterdir() if (p / "__init__.py").is_file() or p.suffix == ".py"}
        found -= {"services.__init__.py", "services.common"}  # shared code; its own contract keeps it below them
        independent = [set(c["modules"]) for c in contracts.values() if c["type"] == "independence"]
        if found and not any(found <= group for group in independent):
            gaps.append(
                f"services/ holds {sorted(found)}: add an independence contract over all of them (pyproject.toml)"
            )
    return gaps


def _config() -> dict[str, Any]:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_contracts_cover_the_packages_that_exist() -> None:
    assert contract_gaps(ROOT, _config()) == []


def test_contract_gaps_names_a_new_core_package_and_services(tmp_path: Path) -> None:
    for pkg in ("alignadv/predictor", "services/generator", "services/evaluator"):
        (tmp_path / pkg).mkdir(parents=True)
        (tmp_path / pkg / "__init__.py").write_text("")
    config = _config()
    linter = config["tool"]["importlinter"]
    linter["root_packages"] = [p for p in linter["root_packages"] if p != "services"]
    linter["contracts"] = [c for c in linter["contracts"] if not c["id"].startswith("services")]
    frameworks = next(c for c in linter["contracts"] if c["id"] == "no-service-frameworks")
    frameworks["source_modules"] = [m for m in frameworks["source_modules"] if m != "alignadv.predictor"]
    frameworks["source_modules"].append("alignadv.predictor.**")  # the wildcard alone, as before the package
    assert contract_gaps(tmp_path, config) == [
        "alignadv/predictor exists: replace 'alignadv.predictor.**' by 'alignadv.predictor' in the "
        "no-service-frameworks contract (pyproject.toml)",
        "services/ exists: add 'services' to [tool.importlinter] root_packages (pyproject.toml)",
        "services/ holds ['services.evaluator', 'services.generator']: add an independence contract over all "
        "of them (pyproject.toml)",
    ]
