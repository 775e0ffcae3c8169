"""`alignadv data synth` and `alignadv data compare`: the synthesised default set and its realism.

`synth --n 480 --seed 0 --out DATASET_DIR` builds the procedural data set (`alignadv.scenario.synth`),
deterministic by seed, and writes it with a stratified train/test split (382/98 for n = 480 by
default; `--train/--test` or `--test-fraction`) and a report (configuration, family counts,
data-quality totals, interaction statistics, wall time) in the manifest. `compare SYNTH_DIR
REAL_DIR` computes the realism features of both sets (`alignadv.scenario.realism`), writes
realism.json / realism.md / realism_histograms.png (plus the data-quality rates of both sets) under
`--out` (default `<runs_dir>/data/compare`; the recorded report in results/data/ changes only with an
explicit `--out results/data`), and prints the Wasserstein table. Commands only parse flags, call the
core and print; with `--json` exactly one JSON document goes to stdout. Bad arguments exit non-zero
with one line, and `--out` is checked (`dataset.prepare_target`) before any synthesis starts.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from alignadv.cli.common import err_console, notice, print_json, track
from alignadv.errors import DatasetError

MAX_SCENARIOS = 1_000_000
"""Upper bound of `--n` (≈ 20 GB of scenarios; the paper's set is 480)."""

SynthDir = Annotated[Path, typer.Argument(metavar="SYNTH_DIR", help="Synthesised dataset folder.")]
RealDir = Annotated[Path, typer.Argument(metavar="REAL_DIR", help="Imported real dataset folder.")]
SynthSplit = Annotated[str | None, typer.Option("--split", help="Use only this split of SYNTH_DIR.")]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print exactly one JSON document.")]


def parse_families(spec: str | None) -> dict[str, float] | None:
    """'intersection=2,straight=1' -> {'intersection': 2.0, 'straight': 1.0}; None keeps the defaults."""
    if spec is None:
        return None
    out: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in spec.split(","))):
        name, _, weight = part.partition("=")
        try:
            out[name.strip()] = float(weight) if weight else 1.0
        except ValueError:
            raise typer.BadParameter(
                f"weight of '{name}' is not a number: '{weight}'", param_hint="--families"
            ) from None
    if not out:
        raise typer.BadParameter("no family given", param_hint="--families")
    return out


def _synth_report(
    rows: list[Any], cfg: Any, seconds: float, workers: int, splits: dict[str, list[str]]
) -> dict[str, Any]:
    from dataclasses import asdict

    from alignadv.scenario.quality import summarize_quality
    from alignadv.scenario.stats import summarize
    from alignadv.scenario.synth.generate import GENERATOR_VERSION

    config = {k: (dict(v) if k == "family_weights" else v) for k, v in asdict(cfg).items()}
    return {
        "generator": GENERATOR_VERSION,
        "config": config,
        "workers": workers,
        "synthesis_seconds": round(seconds, 2),
        "scenarios_per_second": round(len(rows) / seconds, 2) if seconds > 0 else None,
        "split_sizes": {k: len(v) for k, v in splits.items()},
        "quality": summarize_quality(r.quality for r in rows),
        "interaction": summarize(r.stats for r in rows),
    }


def synth_command(
    out: Annotated[Path, typer.Option("--out", metavar="DATASET_DIR", help="Dataset folder to write.")],
    n: Annotated[int, typer.Option("--n", min=1, max=MAX_SCENARIOS, help="Number of scenarios.")] = 480,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Master seed (same seed, same data).")] = 0,
    train: Annotated[int | None, typer.Option("--train", min=0, help="Training-split size.")] = None,
    test: Annotated[int | None, typer.Option("--test", min=0, help="Test-split size (default 98/480 of n).")] = None,
    test_fraction: Annotated[float | None, typer.Option("--test-fraction", help="Test share in [0, 1].")] = None,
    families: Annotated[
        str | None, typer.Option("--families", help="Family weights, e.g. 'intersection=2,straight=1'.")
    ] = None,
    workers: Annotated[int, typer.Option("--workers", min=1, max=256, help="Processes (default: up to 2).")] = min(
        2, os.cpu_count() or 1
    ),
    name: Annotated[str | None, typer.Option("--name", help="Dataset name (default: folder name).")] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace DATASET_DIR if it is an AlignADV dataset.")
    ] = False,
    json_output: JsonFlag = False,
) -> None:
    """Synthesise the procedural naturalistic data set (deterministic by seed) with train/test splits."""
    from alignadv.scenario.dataset import prepare_target, write_dataset
    from alignadv.scenario.synth.config import SynthConfig
    from alignadv.scenario.synth.generate import family_schedule, iter_synthesize, scenario_id
    from alignadv.scenario.synth.splits import split_sizes, stratified_split

    prepare_target(out, overwrite=overwrite, notice=notice)  # before any work: a bad --out fails at once
    weights = parse_families(families)
    cfg = SynthConfig(n=n, seed=seed) if weights is None else SynthConfig(n=n, seed=seed, family_weights=weights)
    _, n_test = split_sizes(n, train, test, test_fraction)
    schedule = family_schedule(n, dict(cfg.family_weights), seed)
    ids = [scenario_id(seed, i, f) for i, f in enumerate(schedule)]
    splits = stratified_split(ids, schedule, n_test, seed)
    started = time.perf_counter()
    rows = list(track(iter_synthesize(cfg, workers), n, "synthesising", json_output))
    seconds = time.perf_counter() - started
    report = _synth_report(rows, cfg, seconds, workers, splits)
    manifest = write_dataset(
        out,
        [r.scenario for r in rows],
        name=name or out.name,
        report=report,
        splits=splits,
        overwrite=overwrite,
        notice=notice,
    )
    doc = {"dataset": str(out), "name": manifest.name, "content_hash": manifest.content_hash, **report}
    if json_output:
        print_json(doc)
        return
    inter, qual = report["interaction"], report["quality"]
    err_console.print(
        f"wrote {n} scenarios to {out} in {seconds:.1f} s "
        f"({report['scenarios_per_second']} scenarios/s, {workers} worker(s)); "
        f"splits {report['split_sizes']}; families {inter['road_families']}; "
        f"vehicle within 20 m of the SDC path in {inter['pct_vehicle_near_path']:.1f} %; "
        f"quality checks passed: {qual['num_ok']}/{qual['num_scenarios']}; content hash {manifest.content_hash[:12]}",
        highlight=False,
    )


def _load(dataset: Path, source: str | None, split: str | None, label: str, json_output: bool) -> list[Any]:
    from alignadv.scenario.dataset import iter_dataset, read_manifest

    if not (dataset / "manifest.json").is_file():
        raise DatasetError(f"{dataset} is not an AlignADV dataset (no manifest.json)")
    entries = read_manifest(dataset).entries
    found = [s for s in track(iter_dataset(dataset, split=split), len(entries), f"loading {label}", json_output)]
    kept = [s for s in found if source in (None, "all") or s.source == source]
    if not kept:
        raise DatasetError(f"{dataset}: no scenario with source '{source}' (found {sorted({s.source for s in found})})")
    return kept


def _runs_data(name: str) -> Path:
    """`<runs_dir>/data/<name>`: where a comparison report goes unless --out says otherwise."""
    from alignadv.settings import get_settings, resolve_path

    return resolve_path(get_settings().runs_dir) / "data" / name


def _realism_table(rows: dict[str, dict[str, Any]]) -> Table:
    table = Table(title="realism (W1 = 1-Wasserstein distance)", title_justify="left", header_style="bold")
    for col in ("feature", "unit", "synth p50", "real p50", "W1", "trimmed W1", "/ real spread", "grade"):
        table.add_column(col, justify="left" if col in {"feature", "unit", "grade"} else "right")
    for k, r in rows.items():
        p50 = [("-" if d["p50"] is None else f"{d['p50']:.3g}") for d in (r["synthetic"], r["real"])]
        nums = [
            "-" if r[key] is None else format(r[key], fmt)
            for key, fmt in (("w1", ".3g"), ("w1_trimmed", ".3g"), ("w1_rel", ".2f"))
        ]
        table.add_row(k, r["unit"], *p50, *nums, r["grade"])
    return table


def compare_command(
    synth_dir: SynthDir,
    real_dir: RealDir,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR", help="Folder for the report files (default: <runs_dir>/data/compare)."),
    ] = None,
    real_source: Annotated[
        str, typer.Option("--real-source", help="Real scenarios to use: a source name or 'all'.")
    ] = "waymo",
    split: SynthSplit = None,
    json_output: JsonFlag = False,
) -> None:
    """Compare speed, acceleration, yaw rate, headway, nearest-neighbour distance and TTC of two sets."""
    from alignadv.scenario.quality import check_scenario, summarize_quality
    from alignadv.scenario.realism import compare, write_report

    synth = _load(synth_dir, None, split, "synthetic", json_output)
    real = _load(real_dir, real_source, None, "real", json_output)
    report = compare(
        synth, real, synth_label=f"synthetic ({synth_dir.name})", real_label=f"real {real_source} ({real_dir.name})"
    )
    quality = {
        "synthetic": summarize_quality(check_scenario(s) for s in synth),
        "real": summarize_quality(check_scenario(s) for s in real),
    }
    if out is None:
        out = _runs_data("compare")
    paths = write_report(report, out, extra={"quality": quality})
    doc = report.to_json() | {"quality": quality, "files": {k: str(v) for k, v in paths.items()}}
    if json_output:
        print_json(doc)
        return
    err_console.print(_realism_table(report.rows))
    err_console.print(f"wrote {', '.join(str(p) for p in paths.values())}", highlight=False)


def _map_table(rows: dict[str, dict[str, Any]]) -> Table:
    table = Table(title="map statistics (trimmed W1 / real spread)", title_justify="left", header_style="bold")
    for col in ("statistic", "unit", "synth p10/p50/p90", "real p10/p50/p90", "trimmed W1", "/ real spread", "grade"):
        table.add_column(col, justify="left" if col in {"statistic", "unit", "grade"} else "right")

    def num(x: float | None, fmt: str = ".3g") -> str:
        return "-" if x is None else format(x, fmt)

    for k, r in rows.items():
        pcts = ["/".join(num(d[q]) for q in ("p10", "p50", "p90")) for d in (r["synthetic"], r["real"])]
        table.add_row(k, r["unit"], *pcts, num(r["w1_trimmed"]), num(r["w1_rel"], ".2f"), r["grade"])
    return table


def map_stats_command(
    synth_dir: SynthDir,
    real_dir: RealDir,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR", help="Folder for the report files (default: <runs_dir>/data/map_stats)."),
    ] = None,
    real_source: Annotated[
        str, typer.Option("--real-source", help="Real scenarios to use: a source name or 'all'.")
    ] = "all",
    split: SynthSplit = None,
    json_output: JsonFlag = False,
) -> None:
    """Compare the maps and routes of two sets: lane spacing and count, curvature, junction turns, the route's
    turn and tightest radius in its first 30 m, the SDC's initial speed (`alignadv.scenario.map_stats`)."""
    from alignadv.scenario.map_stats import compare_maps, write_map_report

    synth = _load(synth_dir, None, split, "synthetic", json_output)
    real = _load(real_dir, real_source, None, "real", json_output)
    report = compare_maps(synth, real)
    if out is None:
        out = _runs_data("map_stats")
    labels = (f"synthetic ({synth_dir.name})", f"real {real_source} ({real_dir.name})")
    paths = write_map_report(report, out, *labels)
    doc = {k: v for k, v in report.items() if not k.startswith("_")}
    doc |= {"synth": labels[0], "real": labels[1], "files": {k: str(v) for k, v in paths.items()}}
    if json_output:
        print_json(doc)
        return
    err_console.print(_map_table(report["statistics"]))
    err_console.print(f"wrote {', '.join(str(p) for p in paths.values())}", highlight=False)


def register(app: typer.Typer) -> None:
    """Add `synth`, `compare` and `map-stats` to the `data` group."""
    app.command("synth")(synth_command)
    app.command("compare")(compare_command)
    app.command("map-stats")(map_stats_command)
