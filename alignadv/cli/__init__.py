"""The `alignadv` command line (typer + rich).

Every command reads like a story: parse flags into config, call the core, print. Errors of the
project (`AlignADVError`) become one readable line on stderr and a non-zero exit code; commands
that report figures take `--json` and then print exactly one JSON document on stdout.
"""

from __future__ import annotations

import sys

import typer

from alignadv.cli import data as _data
from alignadv.cli import expert as _expert
from alignadv.cli import render as _render
from alignadv.cli import rl as _rl
from alignadv.errors import AlignADVError

app = typer.Typer(
    name="alignadv",
    help="AlignADV: solvable adversarial scenarios and capability-aligned curricula for driving policies.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(_data.app, name="data")
app.command("render")(_render.render)
_expert.register(app)
_rl.register(app)


def main() -> None:
    """Console-script entry point: run the app, turning project errors into one line + exit code.

    Typer/click handle usage errors themselves (exit 2 with a usage message); anything raised as an
    `AlignADVError` is printed as a single `error: ...` line on stderr with the error's exit code.
    """
    try:
        app()
    except AlignADVError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(exc.exit_code)
