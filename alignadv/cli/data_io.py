"""`alignadv data import` / `alignadv data export`: real ScenarioNet logs in, ScenarioNet pickles out.

`import --scenarionet DIR --out DATASET_DIR` reads a folder tree of ScenarioNet pickles (or a
ScenarioNet dataset) with the restricted unpickler, bounded by `ImportLimits` (`--limit
NAME=VALUE` changes one), writes an AlignADV dataset folder (the import report, refused files and
skipped windows included, goes into its manifest) and prints one row per scenario on stderr, or
exactly one JSON document on stdout with `--json`; when some files were refused and others
imported it ends with one `warning:` line and exit code `EXIT_PARTIAL` (20). `export --scenarionet
--out DIR SOURCE` writes a dataset (or a single .pb / .pkl scenario) as MetaDrive-replayable
ScenarioNet pickles. `--out` is checked before any work: it must not be (or contain, or lie in)
the source, and `--overwrite` replaces only a folder of the same kind that we wrote. The commands
only parse flags, call `alignadv.scenario` and print; a project error becomes one line and a
non-zero exit code (`alignadv.cli.main`).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from alignadv.cli.common import EXIT_PARTIAL, err_console, notice, print_json, track
from alignadv.errors import DatasetError
from alignadv.scenario.types import AgentType, Scenario

_TYPES = (
    ("veh", AgentType.VEHICLE),
    ("ped", AgentType.PEDESTRIAN),
    ("cyc", AgentType.CYCLIST),
    ("oth", AgentType.OTHER),
)


def scenario_row(s: Scenario) -> dict[str, Any]:
    """The per-scenario figures both outputs show (SDC path in metres over its valid frames)."""
    from alignadv.scenario.scenarionet import sdc_path_length

    sdc = s.sdc_index
    return {
        "id": s.id,
        "source": s.source,
        "layout": s.metadata.get("layout", ""),
        "frames": s.num_frames,
        "agents": {name: int((s.agents.type == t).sum()) for name, t in _TYPES},
        "lanes": len(s.map.lanes),
        "lights": len(s.traffic_lights),
        "sdc_path_m": round(sdc_path_length(s.agents.position[sdc], s.agents.valid[sdc]), 2),
    }


def _rows_table(rows: list[dict[str, Any]], title: str) -> Table:
    table = Table(title=title, title_justify="left", header_style="bold")
    for name in ("id", "source", "layout", "frames", *(n for n, _ in _TYPES), "lanes", "lights", "SDC path m"):
        table.add_column(name, justify="left" if name in {"id", "source", "layout"} else "right", no_wrap=True)
    for r in rows:
        counts = [str(r["agents"][n]) for n, _ in _TYPES]
        cells = [r["id"], r["source"], r["layout"], str(r["frames"]), *counts, str(r["lanes"]), str(r["lights"])]
        table.add_row(*cells, f"{r['sdc_path_m']:.1f}")
    return table


def _print_problems(report: dict[str, Any]) -> None:
    for item in report["refused"]:
        err_console.print(f"[yellow]refused[/] {item['file']}: {item['reason']}", markup=True, highlight=False)
    if report["windows_skipped"]:
        err_console.print(f"skipped {report['windows_skipped']} window(s) (SDC not moving or not valid)")


def import_command(
    scenarionet: Annotated[
        Path,
        typer.Option("--scenarionet", metavar="DIR", help="Folder of ScenarioNet *.pkl (or a ScenarioNet dataset)."),
    ],
    out: Annotated[Path, typer.Option("--out", metavar="DATASET_DIR", help="Dataset folder to write.")],
    window: Annotated[
        bool, typer.Option("--window", help="Cut long logs into 91-frame windows (10 history + 1 + 80 future).")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace DATASET_DIR if it is an AlignADV dataset.")
    ] = False,
    limit: Annotated[
        list[str] | None,
        typer.Option("--limit", metavar="NAME=VALUE", help="Change an import limit, e.g. max_agents=10000 (repeat)."),
    ] = None,
    json_output: Annotated[bool, typer.Option("--json", help="Print exactly one JSON document.")] = False,
) -> None:
    """Import real ScenarioNet scenarios (restricted unpickler) into an AlignADV dataset."""
    from alignadv.scenario.dataset import prepare_target, write_dataset
    from alignadv.scenario.limits import DEFAULT_LIMITS
    from alignadv.scenario.scenarionet import import_scenarionet

    limits = DEFAULT_LIMITS.with_overrides(limit or [])
    prepare_target(out, overwrite=overwrite, sources=[scenarionet], notice=notice)

    def progress(files: list[Path], total: int) -> Iterator[Path]:
        return track(files, total, "importing", json_output)

    result = import_scenarionet(scenarionet, window=window, progress=progress, limits=limits)
    report = {"importer": "scenarionet", "source_dir": str(scenarionet), "window": window, **result.report()}
    if not result.scenarios:
        first = f"; first: {result.refused[0][0]}: {result.refused[0][1]}" if result.refused else ""
        counts = f"{result.files} scenario file(s), {len(result.refused)} refused"
        raise DatasetError(f"nothing importable in {scenarionet} ({counts}{first})")
    manifest = write_dataset(
        out, result.scenarios, name=out.name, report=report, overwrite=overwrite, sources=[scenarionet], notice=notice
    )
    rows = [scenario_row(s) for s in result.scenarios]
    if json_output:
        doc = {"dataset": str(out), "name": manifest.name, "content_hash": manifest.content_hash, "scenarios": rows}
        print_json(doc | report | {"partial": result.partial})
    else:
        _print_problems(report)
        console = err_console if err_console.is_terminal else Console(stderr=True, width=160)
        console.print(_rows_table(rows, f"imported {len(rows)} scenario(s) from {result.files} file(s) -> {out}"))
    if result.partial:
        typer.echo(
            f"warning: partial import: {len(result.refused)} of {result.files} file(s) refused and skipped "
            f"(listed in {out / 'manifest.json'}); exit code {EXIT_PARTIAL}",
            err=True,
        )
        raise typer.Exit(EXIT_PARTIAL)


def _load_source(source: Path, json_output: bool) -> tuple[Iterable[Scenario], int]:
    """The scenarios of a dataset folder (streamed, with a progress bar) or of one .pb / .pkl file."""
    from alignadv.scenario.dataset import iter_dataset, load_scenario, read_manifest

    if source.is_dir():
        total = len(read_manifest(source).entries)
        return track(iter_dataset(source), total, "exporting", json_output), total
    return [load_scenario(source)], 1


def export_command(
    source: Annotated[Path, typer.Argument(metavar="SOURCE", help="A dataset folder, or one .pb / .pkl scenario.")],
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Folder for the ScenarioNet pickles.")],
    scenarionet: Annotated[bool, typer.Option("--scenarionet", help="Write ScenarioNet pickles (MetaDrive).")] = False,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace DIR if it is an export this project wrote.")
    ] = False,
    json_output: Annotated[bool, typer.Option("--json", help="Print exactly one JSON document.")] = False,
) -> None:
    """Export scenarios as ScenarioNet pickles (sd_<id>.pkl + dataset_summary.pkl + dataset_mapping.pkl)."""
    from alignadv.scenario.scenarionet_export import export_scenarionet

    if not scenarionet:
        raise typer.BadParameter(
            "choose an export format (only --scenarionet is supported)", param_hint="--scenarionet"
        )
    if not source.exists():
        raise DatasetError(f"{source}: no such file or folder")
    scenarios, total = _load_source(source, json_output)
    written = export_scenarionet(scenarios, out, overwrite=overwrite, sources=[source], notice=notice)
    if json_output:
        print_json(
            {"out": str(out), "format": "scenarionet", "files": [p.name for p in written], "count": len(written)}
        )
        return
    err_console.print(f"wrote {len(written)} of {total} scenario(s) as ScenarioNet pickles to {out}", highlight=False)


def register(app: typer.Typer) -> None:
    """Add `import` and `export` to the `data` group."""
    app.command("import")(import_command)
    app.command("export")(export_command)
