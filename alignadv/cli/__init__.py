"""The `alignadv` command line (typer + rich).

Every command reads like a story: parse flags into config, call the core, print. Errors of the
project (`AlignADVError`) become one readable line on stderr and a non-zero exit code; commands
that report figures take `--json` and then print exactly one JSON document on stdout.
"""

from __future__ import annotations

import sys
from typing import Annotated, Any

import typer
import typer.core

try:  # typer >= 0.2x carries its own copy of click
    from typer._click import exceptions as _cli_errors
except ImportError:  # pragma: no cover - older typer on the real click
    from click import exceptions as _cli_errors  # type: ignore[no-redef]

from alignadv.cli import data as _data
from alignadv.cli import expert as _expert
from alignadv.cli import generator as _generator
from alignadv.cli import predictor as _predictor
from alignadv.cli import render as _render
from alignadv.cli import rl as _rl
from alignadv.cli import up as _up
from alignadv.errors import AlignADVError

_option_type = typer.core.TyperOption.display_type_rich


def _flag_type(self: typer.core.TyperOption, ctx: Any) -> str | None:
    """No '<bool>' after an on/off flag in the rich help (typer's plain help omits it too)."""
    if self.is_flag and not self.count:
        return None
    return _option_type(self, ctx)


typer.core.TyperOption.display_type_rich = _flag_type  # type: ignore[method-assign]


def version_text() -> str:
    """'alignadv <version>' of the installed package."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"alignadv {version('alignadv')}"
    except PackageNotFoundError:  # pragma: no cover - running from a source tree without an install
        return "alignadv (not installed)"


app = typer.Typer(
    name="alignadv",
    help="AlignADV: solvable adversarial scenarios and capability-aligned curricula for driving policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _show_version(value: bool) -> None:
    if value:
        typer.echo(version_text())
        raise typer.Exit(0)


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", help="Print the version and exit.", is_eager=True, callback=_show_version)
    ] = False,
) -> None:
    """AlignADV: solvable adversarial scenarios and capability-aligned curricula for driving policies."""


app.add_typer(_data.app, name="data")
app.command("render")(_render.render)
_expert.register(app)
_generator.register(app)
_predictor.register(app)
_rl.register(app)
_up.register(app)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main() -> None:
    """Console-script entry point: run the app; every failure is one `error: ...` line on stderr.

    Exit codes: 0 success; `EXIT_PARTIAL` (20) a directory import that skipped some files; 2 a
    usage error (unknown option, bad value); an `AlignADVError`'s own `exit_code` (3-14, see
    `alignadv.errors`); 1 an operating-system error (permission denied, disk full); 130 interrupted.
    Nothing prints a traceback: a failure that is none of these is a bug and keeps its traceback.
    """
    try:
        code = app(standalone_mode=False)
    except _cli_errors.NoArgsIsHelpError as exc:
        typer.echo(exc.ctx.get_help() if exc.ctx else "", err=True)
        sys.exit(2)
    except _cli_errors.UsageError as exc:
        hint = f" (see '{exc.ctx.command_path} --help')" if exc.ctx else ""
        typer.echo(f"error: {_one_line(exc.format_message())}{hint}", err=True)
        sys.exit(exc.exit_code)
    except _cli_errors.ClickException as exc:
        typer.echo(f"error: {_one_line(exc.format_message())}", err=True)
        sys.exit(exc.exit_code)
    except AlignADVError as exc:
        typer.echo(f"error: {_one_line(str(exc))}", err=True)
        sys.exit(exc.exit_code)
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        typer.echo(f"error: {where}{_one_line(exc.strerror or str(exc))}", err=True)
        sys.exit(1)
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("error: interrupted", err=True)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)
