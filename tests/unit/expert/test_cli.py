"""`alignadv expert eval`: JSON summary on real files (wired through `register`, as the app will be)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from alignadv import cli
from alignadv.cli.expert import register
from alignadv.errors import DatasetError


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
    assert isinstance(result.exception, DatasetError), result.exception
    assert str(result.exception) == f"{tmp_path / 'nope'}: no such file or folder"


def test_missing_dataset_is_one_error_line_and_the_dataset_exit_code(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Through the console entry point: exit code 6 (DatasetError), one `error:` line, nothing on stdout."""
    monkeypatch.setattr(sys, "argv", ["alignadv", "expert", "eval", str(tmp_path / "nope"), "--json"])
    with pytest.raises(SystemExit) as exit_info:
        cli.main()
    captured = capsys.readouterr()
    assert exit_info.value.code == DatasetError.exit_code
    assert captured.out == ""
    assert captured.err == f"error: {tmp_path / 'nope'}: no such file or folder\n"
