"""`alignadv train` and `alignadv evaluate`: TD3 driving policies on our simulator.

`train --config CONFIG.yaml [--steps N] [--seed S] [--run-dir DIR] [--resume] [--json]` runs
`alignadv.rl.job.run_job` (log-replay TD3 on the synthesised training split by default; eval every
25 k steps on the test split; see `configs/td3_log_replay.yaml`). `--resume` continues from the
newest full checkpoint in the run dir, else from the committed resume point in the results dir.

`evaluate CHECKPOINT_OR_BUNDLE --split test [--gif N] [--json]` plays every scenario of the split
once with the deterministic policy and reports crash rate, RC, reward, cost and success (+ one row
per scenario with --json). The argument is a policy bundle folder, a run dir (its `bundle/`) or an
RLlib TD3 checkpoint (needs Ray; exported to a bundle first).
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from alignadv.cli.common import err_console, print_json
from alignadv.errors import DatasetError, PolicyBundleError
from alignadv.settings import get_settings, resolve_path


def train(
    config: Annotated[Path, typer.Option("--config", help="Job config (.yaml or .toml).")],
    steps: Annotated[
        int | None, typer.Option("--steps", min=1, max=10**11, help="Total env steps (overrides td3.total_steps).")
    ] = None,
    seed: Annotated[int | None, typer.Option("--seed", min=0, max=2**32 - 1, help="Seed (overrides td3.seed).")] = None,
    run_dir: Annotated[Path | None, typer.Option("--run-dir", help="Run folder (overrides job.run_dir).")] = None,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --run-dir / its resume point.")] = False,
    tracking_uri: Annotated[
        str | None, typer.Option("--tracking-uri", help="MLflow tracking URI (default: <runs_dir>/mlruns).")
    ] = None,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON document with the result.")] = False,
) -> None:
    """Train a TD3 driving policy through RLlib (log replay by default), evaluating every 25 k steps."""
    from alignadv.rl.job import JobConfig, run_job
    from alignadv.rl.mlflow_tracking import default_tracking_uri

    job = JobConfig.load(config, steps=steps, seed=seed, run_dir=run_dir)  # validated before Ray starts
    settings = get_settings()
    uri = (
        tracking_uri
        or job.tracking_uri
        or settings.mlflow_tracking_uri
        or default_tracking_uri(resolve_path(settings.runs_dir))
    )
    job = dataclasses.replace(job, tracking_uri=uri)
    result = run_job(job, resume=resume, log=lambda line: err_console.print(line, highlight=False))
    if json_output:
        print_json(result)
        return
    err_console.print(_summary_table(result["final_eval"], f"final eval @ {result['env_steps']} env steps"))
    typer.echo(result["bundle"])


def evaluate(
    checkpoint: Annotated[Path, typer.Argument(metavar="CHECKPOINT_OR_BUNDLE", help="Bundle, run dir or checkpoint.")],
    split: Annotated[str, typer.Option("--split", help="Split of the policy's scenario source.")] = "test",
    gif: Annotated[int, typer.Option("--gif", min=0, help="Write GIFs of the first N episodes.")] = 0,
    dataset_dir: Annotated[
        Path | None, typer.Option("--dataset-dir", help="Evaluate on this dataset instead of the policy's source.")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help="GIF folder (default: <runs_dir>/eval/<name>).")] = None,
    json_output: Annotated[bool, typer.Option("--json", help="Print one JSON document (summary + rows).")] = False,
) -> None:
    """Evaluate a TD3 policy on every scenario of a split (deterministic actions)."""
    from alignadv.rl.bundle import PolicyBundle
    from alignadv.rl.config_schema import check_inputs, env_spec_from_meta
    from alignadv.rl.evaluate import evaluate_policy

    if not checkpoint.exists():
        raise DatasetError(f"{checkpoint}: no such bundle or checkpoint")
    with tempfile.TemporaryDirectory() as tmp:  # a bundle is checked completely before Ray could start
        bundle = PolicyBundle.load(_bundle_dir(checkpoint, Path(tmp)))
    spec = env_spec_from_meta(bundle.meta, str(checkpoint)).with_split(split)
    if dataset_dir is not None:
        spec = dataclasses.replace(spec, dataset_dir=str(dataset_dir))
    check_inputs(spec.dataset_dir, [split], f"{checkpoint}")
    gif_dir = out or resolve_path(get_settings().runs_dir) / "eval" / checkpoint.resolve().name
    report = evaluate_policy(bundle, spec.scenarios(), observation=spec.observation, gif=gif, gif_dir=gif_dir)
    if json_output:
        print_json(
            {"policy": str(checkpoint), "split": split, "env_steps": bundle.meta.get("env_steps")} | report.to_dict()
        )
        return
    err_console.print(_summary_table(report.summary, f"{checkpoint.name}: {split}, {len(report.rows)} scenarios"))
    for path in report.gifs:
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
    """Add `train` and `evaluate` to the `alignadv` app."""
    app.command("train")(train)
    app.command("evaluate")(evaluate)


if __name__ == "__main__":  # `python -m alignadv.cli.rl train ...` works before the lead wires `register`
    from alignadv.cli import app as _app
    from alignadv.cli import main as _main

    if not any(cmd.name == "train" for cmd in _app.registered_commands):
        register(_app)
    _main()
