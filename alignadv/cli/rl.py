"""`alignadv train`, `alignadv evaluate` and `alignadv publish`: TD3 driving policies on our simulator.

`train --config CONFIG.yaml [--steps N] [--seed S] [--run-dir DIR] [--set SECTION.KEY=VALUE ...]
[--resume] [--publish | --results-dir DIR] [--print-config] [--json]` runs `alignadv.rl.job.run_job`
(log-replay TD3 on the synthesised training split by default; eval every 25 k steps on the test
split; see `configs/td3_log_replay.yaml`) with a live progress display on stderr (plain lines in CI
or with --json). Everything goes under the run dir (`runs/...`); the recorded results the config
names (`job.results_dir`, e.g. `results/rl/log_replay`) are only read (`--resume` continues from
their resume point when the run dir has none) unless `--publish` (or `--results-dir DIR`) is given.
`--resume` continues from the most advanced checkpoint or resume point. `--print-config` prints the
resolved config (YAML, or JSON with --json) and exits without training.

`evaluate BUNDLE [--split test|NAME|all] [--dataset-dir DIR] [--gif N] [--json]` plays every
scenario of the split once with the deterministic policy and reports crash rate, RC, reward, cost
and success (+ one row per scenario with --json), writes `report.json` and GIFs to a folder of its
own (`<runs_dir>/eval/<bundle name>-<path hash>`), and logs an MLflow run (experiment
`alignadv-eval`). BUNDLE is a policy bundle folder, a run dir (its `bundle/`) or an RLlib TD3
checkpoint (needs Ray; exported to a bundle first). `--dataset-dir` takes a dataset folder or a
folder of ScenarioNet pickles; a dataset without splits is evaluated whole.

`publish RUN_DIR [--to DIR]` copies a finished run's curve, latest evaluation, bundle and resume
point into its recorded results folder (`alignadv.rl.publish`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tempfile
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from alignadv.cli.common import err_console, print_json, progress_enabled
from alignadv.errors import ConfigError, DatasetError, PolicyBundleError
from alignadv.settings import get_settings, resolve_path

VIEW_HELP = "GIF framing: 'follow' (a --size m window that moves with the ego) or 'full' (its whole path)."


def _tracking_uri(explicit: str | None, job_uri: str | None = None) -> str:
    from alignadv.rl.mlflow_tracking import default_tracking_uri

    settings = get_settings()
    return explicit or job_uri or settings.mlflow_tracking_uri or default_tracking_uri(resolve_path(settings.runs_dir))


def train(
    config: Annotated[Path, typer.Option("--config", help="Job config (.yaml or .toml).")],
    steps: Annotated[
        int | None, typer.Option("--steps", min=1, max=10**11, help="Total env steps (overrides td3.total_steps).")
    ] = None,
    seed: Annotated[int | None, typer.Option("--seed", min=0, max=2**32 - 1, help="Seed (overrides td3.seed).")] = None,
    run_dir: Annotated[Path | None, typer.Option("--run-dir", help="Run folder (overrides job.run_dir).")] = None,
    overrides: Annotated[
        list[str] | None,
        typer.Option(
            "--set", metavar="SECTION.KEY=VALUE", help="Override a config value, e.g. td3.batch_size=64 (repeat)."
        ),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue the run in --run-dir (or its results' resume point).")
    ] = False,
    publish: Annotated[
        bool,
        typer.Option(
            "--publish", help="Also write curve, bundle and resume point to job.results_dir (recorded results)."
        ),
    ] = False,
    results_dir: Annotated[
        Path | None, typer.Option("--results-dir", metavar="DIR", help="Publish to DIR (implies --publish).")
    ] = None,
    tracking_uri: Annotated[
        str | None,
        typer.Option("--tracking-uri", help="MLflow tracking URI (default: the sqlite store in <runs_dir>/mlruns)."),
    ] = None,
    print_config: Annotated[bool, typer.Option("--print-config", help="Print the resolved config and exit.")] = False,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON document with the result.")] = False,
) -> None:
    """Train a TD3 driving policy through RLlib (log replay by default), evaluating every 25 k steps."""
    from alignadv.cli.train_progress import LiveProgress, PlainProgress
    from alignadv.rl.job import JobConfig, check_run_dir, run_job

    job = JobConfig.load(
        config, overrides or [], steps=steps, seed=seed, run_dir=run_dir, results_dir=results_dir, publish=publish
    )  # validated before Ray starts
    if print_config:
        _print_config(job, json_output)
        return
    job = dataclasses.replace(job, tracking_uri=_tracking_uri(tracking_uri, job.tracking_uri))
    check_run_dir(job, resume)  # before Ray starts: a used run dir needs --resume
    live = progress_enabled(json_output)
    with LiveProgress(err_console) if live else PlainProgress(err_console) as progress:
        result = run_job(job, resume=resume, progress=progress)
    if json_output:
        print_json(result)
        return
    err_console.print(_summary_table(result["final_eval"], f"final eval @ {result['env_steps']} env steps"))
    if result["published_to"]:
        err_console.print(f"published to {result['published_to']}", highlight=False)
    typer.echo(result["bundle"])


def _print_config(job: Any, json_output: bool) -> None:
    """The resolved config: YAML that `--config` reads back (JSON with --json), plus where the run writes."""
    doc = job.to_document()
    if json_output:
        print_json({"config": doc, "publish": job.publish})
        return
    import yaml

    writes = f"# the run writes under {job.run_dir}"
    publishes = f"; publishes to {job.results_dir}" if job.publish else "; writes nothing under job.results_dir"
    typer.echo(f"{writes}{publishes}\n" + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None).rstrip())


def eval_dir_name(path: Path) -> str:
    """`<name>-<hash8>`: a folder per bundle (the name of the bundle's run, the hash of its path)."""
    resolved = path.resolve()
    name = resolved.parent.name if resolved.name == "bundle" else resolved.name
    return f"{name}-{hashlib.sha256(str(resolved).encode()).hexdigest()[:8]}"


def _resolve_split(split: str | None, dataset_dir: str | None, where: str) -> str | None:
    """--split: 'all' -> None (every scenario); unset -> test, or all for a dataset without splits."""
    from alignadv.rl.config_schema import check_inputs, dataset_splits

    if split == "all":
        return None
    if split is None:
        have = dataset_splits(dataset_dir, where)
        if not have:
            return None
        if "test" not in have:
            raise ConfigError(
                f"{where}: no split 'test' (splits: {', '.join(sorted(have))}); pass --split NAME or --split all"
            )
        return "test"
    check_inputs(dataset_dir, [split], where)
    return split


def evaluate(
    checkpoint: Annotated[Path, typer.Argument(metavar="CHECKPOINT_OR_BUNDLE", help="Bundle, run dir or checkpoint.")],
    split: Annotated[
        str | None,
        typer.Option("--split", help="Split to evaluate, or 'all' (default: test; all for a dataset without splits)."),
    ] = None,
    gif: Annotated[int, typer.Option("--gif", min=0, help="Write GIFs of the first N episodes.")] = 0,
    dataset_dir: Annotated[
        Path | None,
        typer.Option("--dataset-dir", help="Evaluate on this dataset (or ScenarioNet folder) instead of the policy's."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Report + GIF folder (default: <runs_dir>/eval/<bundle>-<hash>).")
    ] = None,
    view: Annotated[str, typer.Option("--view", help=VIEW_HELP)] = "follow",
    size: Annotated[float, typer.Option("--size", metavar="METRES", help="Side of the follow window.")] = 80.0,
    track: Annotated[bool, typer.Option("--track/--no-track", help="Log the evaluation as an MLflow run.")] = True,
    tracking_uri: Annotated[str | None, typer.Option("--tracking-uri", help="MLflow tracking URI.")] = None,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON document (summary + rows).")] = False,
) -> None:
    """Evaluate a TD3 policy on every scenario of a split (deterministic actions)."""
    from alignadv.rl.bundle import PolicyBundle
    from alignadv.rl.config_schema import env_spec_from_meta
    from alignadv.rl.evaluate import evaluate_policy
    from alignadv.rl.run_log import library_logs_to
    from alignadv.scenario.render_view import check_view

    if not checkpoint.exists():
        raise DatasetError(f"{checkpoint}: no such bundle or checkpoint")
    check_view(view, size)
    with tempfile.TemporaryDirectory() as tmp:  # a bundle is checked completely before Ray could start
        bundle = PolicyBundle.load(_bundle_dir(checkpoint, Path(tmp)))
    spec = env_spec_from_meta(bundle.meta, str(checkpoint))
    if dataset_dir is not None:
        if not dataset_dir.exists():
            raise DatasetError(f"{dataset_dir}: no such dataset folder")
        spec = dataclasses.replace(spec, dataset_dir=str(dataset_dir))
    where = str(dataset_dir or checkpoint)
    chosen = _resolve_split(split, spec.dataset_dir, where)
    folder = out or resolve_path(get_settings().runs_dir) / "eval" / eval_dir_name(checkpoint)
    folder.mkdir(parents=True, exist_ok=True)
    name = eval_dir_name(checkpoint).rsplit("-", 1)[0]
    with library_logs_to(folder / "evaluate.log"):
        scenarios = spec.with_split(chosen).scenarios()
        report = evaluate_policy(
            bundle, scenarios, observation=spec.observation, gif=gif, gif_dir=folder, gif_view=view, gif_size_m=size,
            name=f"TD3 {name} @ {bundle.meta.get('env_steps', '?')} env steps",
        )  # fmt: skip
        doc = {
            "policy": str(checkpoint),
            "split": chosen if chosen is not None else "all",
            "dataset": str(dataset_dir) if dataset_dir is not None else spec.dataset_dir,
            "env_steps": bundle.meta.get("env_steps"),
            "out": str(folder),
        } | report.to_dict()
        (folder / "report.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
        if track:
            doc["mlflow_run_id"] = _log_evaluation(_tracking_uri(tracking_uri), doc, folder, report.gifs)
    if json_output:
        print_json(doc)
        return
    title = f"{checkpoint.name}: {doc['split']}, {len(report.rows)} scenarios"
    err_console.print(_summary_table(report.summary, title))
    err_console.print(f"report: {folder / 'report.json'}", highlight=False)
    for path in report.gifs:
        typer.echo(path)


def _log_evaluation(uri: str, doc: dict[str, Any], folder: Path, gifs: list[str]) -> str:
    from alignadv.rl.mlflow_tracking import log_evaluation

    params = {k: doc[k] for k in ("policy", "split", "dataset", "env_steps")}
    params["num_scenarios"] = len(doc["rows"])
    artifacts = [folder / "report.json", *map(Path, gifs)]
    run_name = f"eval {Path(doc['policy']).name} {doc['split']}"
    step = int(doc["env_steps"] or 0)
    return log_evaluation(uri, run_name=run_name, params=params, summary=doc["summary"], step=step, artifacts=artifacts)


def publish(
    run_dir: Annotated[Path, typer.Argument(metavar="RUN_DIR", help="A run folder (alignadv train --run-dir).")],
    to: Annotated[
        Path | None, typer.Option("--to", metavar="DIR", help="Results folder (default: the run config's results_dir).")
    ] = None,
    json_output: Annotated[
        bool, typer.Option("--json", help="Print one JSON document with the files written.")
    ] = False,
) -> None:
    """Copy a run's curve, latest evaluation, bundle and resume point into a recorded results folder."""
    from alignadv.errors import RunDirError
    from alignadv.rl.publish import publish_run, recorded_results_dir

    if not run_dir.is_dir():
        raise RunDirError(f"{run_dir}: no such run folder")
    target = to if to is not None else recorded_results_dir(run_dir)
    if target is None:
        raise RunDirError(f"{run_dir}: its config names no job.results_dir; pass --to DIR")
    written = publish_run(run_dir, target)
    if json_output:
        print_json({"run_dir": str(run_dir), "results_dir": str(target), "files": [str(p) for p in written]})
        return
    for path in written:
        typer.echo(path)


RLLIB_CHECKPOINT_FILES = ("class_and_ctor_args.pkl", "rllib_checkpoint.json")
"""Files one of which every RLlib algorithm checkpoint folder holds (new and old API)."""


def _bundle_dir(path: Path, tmp: Path) -> Path:
    """The bundle folder behind PATH: itself, its `bundle/`, or a TD3 checkpoint exported into `tmp`."""
    from alignadv.rl.bundle import BUNDLE_FILE

    for candidate in (path, path / "bundle"):
        if (candidate / BUNDLE_FILE).exists():
            return candidate
    if not any((path / name).is_file() for name in RLLIB_CHECKPOINT_FILES):
        raise PolicyBundleError(
            str(path),
            f"neither a policy bundle ({BUNDLE_FILE}), a run dir (bundle/{BUNDLE_FILE}) nor an RLlib checkpoint "
            f"({' or '.join(RLLIB_CHECKPOINT_FILES)})",
        )
    from alignadv.rl.env_adapter import register_rllib_env
    from alignadv.rl.td3 import TD3
    from alignadv.rl.train import init_ray

    init_ray(num_cpus=2)
    register_rllib_env()
    algo = TD3.from_checkpoint(str(path.resolve()))
    spec = {k: v for k, v in dict(algo.config.env_config).items() if k not in ("num_envs", "sampler")}
    out = algo.export_policy_bundle(tmp / "bundle", meta={"env_spec": spec})
    algo.stop()
    return out


def _summary_table(summary: dict[str, Any], title: str) -> Table:
    table = Table(title=title)
    table.add_column("metric")
    table.add_column("value", justify="right")
    for key in ("crash_rate", "rc", "reward", "cost", "success_rate", "out_of_road_rate", "length"):
        if key in summary:
            table.add_row(key, f"{summary[key]:.3f}")
    return table


def register(app: typer.Typer) -> None:
    """Add `train`, `evaluate` and `publish` to the `alignadv` app."""
    app.command("train")(train)
    app.command("evaluate")(evaluate)
    app.command("publish")(publish)


if __name__ == "__main__":  # `python -m alignadv.cli.rl train ...` (the same app as `alignadv`)
    from alignadv.cli import main as _main

    _main()
