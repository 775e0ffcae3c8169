"""The `alignadv` command line (typer + rich).

Every command reads like a story: parse flags into config, call the core, print. Errors of the
project (`AlignADVError`) become one readable line on stderr and a non-zero exit code; commands
that report figures take `--json` and then print exactly one JSON document on stdout.
"""

from __future__ import annotations

import sys

import typer

from alignadv.cli import data as _data
from alignadv.cli import render as _render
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


def main() -> None:
    """Console-script entry point: run the app, turning project errors into one line + exit code."""
    try:
        app(standalone_mode=False)
    except AlignADVError as exc:
        typer.echo(f"error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except typer.Abort:
        typer.echo("aborted", err=True)
        sys.exit(130)
    except (typer.BadParameter, typer.Exit) as exc:  # pragma: no cover - typer handles display
        raise exc
    except Exception as exc:  # click usage errors come through here in non-standalone mode
        import click

        if isinstance(exc, click.ClickException):
            exc.show()
            sys.exit(exc.exit_code)
        raise
