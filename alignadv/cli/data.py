"""`alignadv data ...`: import, export, synthesise, summarise and compare scenario sets."""

from __future__ import annotations

import typer

app = typer.Typer(help="Scenario data sets: import real logs, export, synthesise, summarise.", no_args_is_help=True)
