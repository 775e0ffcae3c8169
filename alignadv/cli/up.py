"""`alignadv up`: start the whole service system locally (launcher.py), show a status table, stop on Ctrl-C.

`--until-learner-done` (what `make demo` uses) stops everything when the learner finishes and prints the closed
loop's summary (episodes, variants generated / evicted, weight versions, crash rate, RC) and the MLflow URL;
with `--json` the summary is the one JSON document on stdout.
"""

from __future__ import annotations

import contextlib
import signal
import time
from datetime import datetime
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.live import Live
from rich.table import Table

from alignadv.cli.common import print_json
from alignadv.cli.launcher import LaunchError, Options, Stack, environment_for, summary

console = Console(stderr=True)


def _table(stack: Stack) -> Table:
    t = Table(title=f"alignadv up — {stack.run_dir}", expand=False)
    for col in ("service", "pid", "state", "url"):
        t.add_column(col)
    for row in stack.status():
        style = "green" if row["state"] == "running" else "yellow"
        t.add_row(row["service"], str(row["pid"]), f"[{style}]{row['state']}[/]", row["url"])
    lib = stack.library_status()
    if lib:
        keys = ("env_steps", "library_size", "weight_version", "episodes", "triggers", "variants_played",
                "generation_misses", "generator_variants")  # fmt: skip
        t.caption = "  ".join(f"{k}={lib[k]}" for k in keys if k in lib)
    return t


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt  # the same clean stop as Ctrl-C


def _status_line(stack: Stack) -> str:
    running = sum(row["state"] == "running" for row in stack.status())
    lib = stack.library_status()
    keys = ("env_steps", "library_size", "weight_version", "episodes", "variants_played", "generation_misses")
    return f"{running}/{len(stack.children)} services running  " + "  ".join(f"{k}={lib[k]}" for k in keys if k in lib)


def up(
    run_dir: Annotated[Path | None, typer.Option(help="where logs, Redis AOF, MLflow store and runs go")] = None,
    evaluators: Annotated[int, typer.Option(help="evaluator worker processes")] = 2,
    steps: Annotated[int, typer.Option(help="learner env steps")] = 100_000,
    every: Annotated[int, typer.Option(help="N_eval: env steps between re-weightings (paper: 25000)")] = 25_000,
    sampler: Annotated[str, typer.Option(help="curriculum sampler of the learner")] = "capability",
    predictor: Annotated[
        str,
        typer.Option(
            help="predictor the coordinator asks (history, static, capability: the model on the learner's policy)"
        ),
    ] = "history",
    t_max: Annotated[float, typer.Option(help="T_max of the trigger schedule (paper: 1e6)")] = 1e6,
    config: Annotated[str, typer.Option(help="the learner's TD3 job config")] = "configs/td3_log_replay.yaml",
    overrides: Annotated[
        list[str] | None, typer.Option("--set", help="learner config override KEY=VALUE (repeatable)")
    ] = None,
    no_learner: Annotated[bool, typer.Option("--no-learner", help="start the services without a learner")] = False,
    until_learner_done: Annotated[
        bool, typer.Option("--until-learner-done", help="stop everything when the learner finishes; print a summary")
    ] = False,
    json_output: Annotated[bool, typer.Option("--json", help="print the summary as one JSON document")] = False,
) -> None:
    """Start Redis, MLflow, evaluators, generator, predictor, coordinator and learner as local processes."""
    run_dir = run_dir or Path("runs/up") / datetime.now().strftime("%Y%m%d-%H%M%S")
    opts = Options(run_dir=run_dir, evaluators=evaluators, steps=steps, every=every, sampler=sampler,
                   predictor=predictor, t_max=t_max, config=config, learner=not no_learner)  # fmt: skip
    opts.overrides = (*opts.overrides, *(overrides or []))
    stack = Stack(opts)
    # Ctrl-C and SIGTERM stop everything, also when started from a process that ignores SIGINT (a child of a
    # test runner or a shell's background job inherits SIG_IGN, and Python then installs no handler of its own)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, _terminate)
    note = (lambda line: console.print(line)) if not json_output else (lambda line: None)
    result: dict[str, Any] | None = None
    try:
        stack.start(note=note)
        note(f"services up; logs in {stack.logs}; MLflow at {stack.urls['mlflow']}")
        for k, v in environment_for(stack).items():
            note(f"  export {k}={v}")
        live = Live(_table(stack), console=console, refresh_per_second=1, transient=json_output,
                    auto_refresh=False) if console.is_terminal else None  # fmt: skip
        # not a terminal (a log, a pipe): no redrawn table, one status line every 30 s instead
        last_line = time.monotonic()
        with live if live is not None else contextlib.nullcontext():
            while True:
                time.sleep(1.0)
                if live is not None:
                    live.update(_table(stack), refresh=True)
                elif not json_output and time.monotonic() - last_line >= 30.0:
                    last_line = time.monotonic()
                    console.print(_status_line(stack), highlight=False)
                dead = stack.failed()
                if dead:
                    c = dead[0]
                    raise LaunchError(f"{c.name} exited with code {c.proc.returncode if c.proc else '?'}: "
                                      f"{c.tail()} (log: {c.log})")  # fmt: skip
                learner = next((c for c in stack.children if c.name == "learner"), None)
                if until_learner_done and learner is not None and not learner.alive:
                    break
        result = summary(stack)
    except KeyboardInterrupt:
        note("stopping (Ctrl-C) ...")
        result = summary(stack) if stack.library is not None else None
    finally:
        stack.stop()
    if result is None:
        return
    if json_output:
        print_json(result)
        return
    console.print(
        f"closed loop: {result['env_steps']} env steps, {result['episodes']} episodes "
        f"({result['episodes_adversarial']} adversarial), crash rate {result['crash_rate']}, RC "
        f"{result['route_completion']}; variants generated {result['variants_generated']}, evicted "
        f"{result['variants_evicted']}; weight versions {result['weight_versions']}"
    )
    store = (run_dir / "mlflow" / "mlflow.db").resolve()
    console.print(
        f"MLflow: {result['mlflow']} (stopped now; browse the store: mlflow ui --backend-store-uri sqlite:///{store})"
    )
    console.print(f"logs:   {result['logs']}")


def register(app: typer.Typer) -> None:
    app.command("up")(up)
