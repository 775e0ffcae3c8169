"""`alignadv expert eval`: JSON summary on real files (wired through `register`, as the app will be)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from alignadv.cli.expert import register


def _app() -> typer.Typer:
    app = typer.Typer()
    register(app)

    @app.callback()
    def _root() -> None:
        """Test root (a group, so `expert` stays a sub-command)."""

    return app


@pytest.mark.realdata
def test_eval_json_on_real_files(real_data_dir: Path) -> None:
    result = CliRunner().invoke(_app(), ["expert", "eval", str(real_data_dir), "--rule-only", "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert doc["pairs"] == doc["scenarios"] >= 1
    assert 0.0 <= doc["rule_solvable_rate"] <= 1.0


def test_missing_dataset_is_a_dataset_error(tmp_path: Path) -> None:
    result = CliRunner().invoke(_app(), ["expert", "eval", str(tmp_path / "nope"), "--json"])
    assert result.exit_code != 0
