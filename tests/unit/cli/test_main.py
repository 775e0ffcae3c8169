"""The `alignadv` entry point: help works, usage errors and project errors exit non-zero in one line."""

from __future__ import annotations

import subprocess
import sys

import pytest
import typer

from alignadv import cli
from alignadv.errors import DatasetError


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "alignadv", *args], capture_output=True, text=True, timeout=120)


def test_help_lists_command_groups() -> None:
    out = _run("--help")
    assert out.returncode == 0
    assert "data" in out.stdout and "render" in out.stdout


def test_unknown_command_is_a_usage_error() -> None:
    out = _run("no-such-command")
    assert out.returncode == 2
    assert "No such command" in out.stderr


def test_project_error_becomes_one_line_and_exit_code(monkeypatch: pytest.MonkeyPatch, capsys) -> None:  # type: ignore[no-untyped-def]
    def boom() -> None:
        raise DatasetError("data/x is not an AlignADV dataset (no manifest.json)")

    app = typer.Typer()
    app.command("boom")(boom)
    app.command("other")(lambda: None)
    monkeypatch.setattr(cli, "app", app)
    monkeypatch.setattr(sys, "argv", ["alignadv", "boom"])
    with pytest.raises(SystemExit) as info:
        cli.main()
    assert info.value.code == DatasetError.exit_code
    err = capsys.readouterr().err
    assert err.strip() == "error: data/x is not an AlignADV dataset (no manifest.json)"
