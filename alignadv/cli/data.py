"""`alignadv data ...`: import, export, synthesise, summarise and compare scenario sets."""

from __future__ import annotations

import typer

from alignadv.cli import data_io, data_summary, data_synth

app = typer.Typer(help="Scenario data sets: import real logs, export, synthesise, summarise.", no_args_is_help=True)
for _module in (data_io, data_summary, data_synth):
    _module.register(app)
