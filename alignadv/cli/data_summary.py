"""`alignadv data summary DATASET_DIR`: what is in a scenario set, and how much interaction.

One row per scenario (id, source / road family, frames, duration, agents by type, lanes, lights,
vehicles within 20 m of the SDC future path, the adversary candidate and its distance, SDC path
length) and a totals block; the numbers are `alignadv.scenario.stats` (definitions there). With
`--json`, exactly one JSON document on stdout and nothing else.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.table import Table

from alignadv.cli.common import print_json, track

_COLUMNS = (
    ("id", "left"),
    ("source / family", "left"),
    ("frames", "right"),
    ("dur s", "right"),
    ("veh", "right"),
    ("ped", "right"),
    ("cyc", "right"),
    ("oth", "right"),
    ("lanes", "right"),
    ("lights", "right"),
    ("veh ≤20 m", "right"),
    ("candidate", "left"),
    ("cand m", "right"),
    ("SDC path m", "right"),
)


def _short(agent_id: str, width: int = 14) -> str:
    """Cut long ids (nuScenes: 32 hex digits) for the table; --json has them whole."""
    return agent_id if len(agent_id) <= width else agent_id[: width - 1] + "…"


def _metres(value: float) -> str:
    return f"{value:.1f}" if math.isfinite(value) else "–"


def _scenario_table(rows: list[Any]) -> Table:
    table = Table(title="scenarios", title_justify="left", header_style="bold")
    for name, justify in _COLUMNS:
        table.add_column(name, justify=justify, no_wrap=True)  # type: ignore[arg-type]
    for r in rows:
        candidate = "–" if r.adversary_id is None else _short(r.adversary_id)
        candidate += " *" if r.adversary_from_interest else ""
        table.add_row(
            r.scenario_id,
            f"{r.source} / {r.road_family}",
            str(r.num_frames),
            f"{r.duration_s:.1f}",
            str(r.num_vehicles),
            str(r.num_pedestrians),
            str(r.num_cyclists),
            str(r.num_other),
            str(r.num_lanes),
            str(r.num_traffic_lights),
            str(r.vehicles_near_path),
            candidate,
            _metres(r.adversary_path_distance_m),
            _metres(r.sdc_path_length_m),
        )
    return table


def _fmt(value: float | None, unit: str = "") -> str:
    return "–" if value is None else f"{value:.1f}{unit}"


def _totals_table(totals: dict[str, Any]) -> Table:
    table = Table(title="totals", title_justify="left", show_header=False, box=None, padding=(0, 2))
    table.add_column(style="bold")
    table.add_column()
    families = ", ".join(f"{k} {v}" for k, v in totals["road_families"].items()) or "–"
    sources = ", ".join(f"{k} {v}" for k, v in totals["sources"].items()) or "–"
    radius = totals["near_path_radius_m"]
    by_type = " / ".join(_fmt(totals[f"mean_{k}"]) for k in ("vehicles", "pedestrians", "cyclists"))
    for key, value in (
        ("scenarios", str(totals["num_scenarios"])),
        ("road families", families),
        ("sources", sources),
        ("mean agents", _fmt(totals["mean_agents"])),
        ("mean vehicles / peds / cyclists", by_type),
        ("total duration", _fmt(totals["total_duration_s"], " s")),
        (f"with a vehicle ≤{radius:.0f} m of SDC path", _fmt(totals["pct_vehicle_near_path"], " %")),
        (f"candidate ≤{radius:.0f} m of SDC path", _fmt(totals["pct_candidate_near_path"], " %")),
        ("candidate from objects_of_interest", _fmt(totals["pct_candidate_from_interest"], " %")),
        ("mean SDC path", _fmt(totals["mean_sdc_path_length_m"], " m")),
    ):  # fmt: skip
        table.add_row(key, value)
    return table


def summary_document(dataset_dir: Path, json_output: bool = False) -> dict[str, Any]:
    """Read a dataset and compute its summary: {dataset, name, content_hash, scenarios, totals}.

    `scenarios` are `InteractionStats` (use `.to_dict()` for JSON); a progress bar shows on an
    interactive stderr unless `json_output`.
    """
    from alignadv.scenario.dataset import iter_dataset, read_manifest
    from alignadv.scenario.stats import interaction_stats, summarize

    manifest = read_manifest(dataset_dir)
    scenarios = iter_dataset(dataset_dir)
    rows = [interaction_stats(s) for s in track(scenarios, len(manifest.entries), "summarising", json_output)]
    return {
        "dataset": str(dataset_dir),
        "name": manifest.name,
        "content_hash": manifest.content_hash,
        "scenarios": rows,
        "totals": summarize(rows),
    }


def print_summary(dataset_dir: Path, console: Console | None = None) -> dict[str, Any]:
    """Print the summary tables of a dataset (stdout by default); returns `summary_document`."""
    doc = summary_document(dataset_dir)
    if console is None:
        console = Console()
        if not console.is_terminal:
            console = Console(width=200)
    rows = doc["scenarios"]
    console.print(f"[bold]{doc['name']}[/bold]  {dataset_dir}  ({len(rows)} scenarios, * = from objects_of_interest)")
    console.print(_scenario_table(rows))
    console.print(_totals_table(doc["totals"]))
    return doc


def summary(
    dataset_dir: Annotated[
        Path, typer.Argument(metavar="DATASET_DIR", help="A dataset folder (manifest.json + scenarios/).")
    ],
    json_output: Annotated[bool, typer.Option("--json", help="Print exactly one JSON document.")] = False,
) -> None:
    """Summarise a dataset: per-scenario interaction statistics and totals."""
    if not json_output:
        print_summary(dataset_dir)
        return
    doc = summary_document(dataset_dir, json_output=True)
    print_json(doc | {"scenarios": [r.to_dict() for r in doc["scenarios"]]})


def register(app: typer.Typer) -> None:
    """Add `summary` to the `data` group."""
    app.command("summary")(summary)
