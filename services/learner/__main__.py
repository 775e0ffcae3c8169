"""`python -m services.learner`: RLlib TD3 on the closed loop (Algorithm 1, phase 2) through real services.

The TD3 job of `alignadv train` (config file, run dir, checkpoints, resume, evaluation, MLflow) with the env's
reset hook replaced by the closed-loop sampler (`alignadv.curriculum.closed_loop`): scenarios drawn from the
Redis library by the current weight version, the adversarial trigger, variants from the generator server,
outcomes / ego priors / rollout contexts written back. The learner seeds the library with the env's scenarios
as the bases of its split (idempotent), publishes its env-step counter after every round (the coordinator
re-weights by it) and beats a heartbeat. Prints one JSON summary line at the end.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from alignadv.curriculum.closed_loop import ClosedLoopConfig
from alignadv.curriculum.library import LibraryError
from alignadv.curriculum.redis_library import DEFAULT_PREFIX, RedisLibrary
from alignadv.curriculum.samplers import SAMPLERS
from alignadv.curriculum.trigger import TriggerSchedule
from alignadv.errors import AlignADVError
from alignadv.rl.job import JobConfig, LineProgress, run_job
from alignadv.settings import resolve_path
from services.common.heartbeat import Heartbeat
from services.learner.hook import make_sampler

app = typer.Typer(add_completion=False, help=__doc__, rich_markup_mode=None)


class LibraryProgress(LineProgress):
    """Line progress that also publishes the env-step counter to the library."""

    def __init__(self, library: RedisLibrary) -> None:
        super().__init__(log=lambda line: print(line, file=sys.stderr, flush=True))
        self.library = library
        self.env_steps = 0

    def stepped(self, env_steps: int, stats: Any) -> None:
        self.env_steps = int(env_steps)
        try:
            self.library.set_env_steps(self.env_steps)
        except LibraryError as exc:
            print(f"learner: could not publish env steps: {exc}", file=sys.stderr)
        super().stepped(env_steps, stats)


@app.command()
def main(
    config: Annotated[
        Path, typer.Option(help="TD3 job config (alignadv train's format; relative: cwd, else checkout)")
    ] = Path("configs/td3_log_replay.yaml"),
    run_dir: Annotated[Path, typer.Option(help="where the run writes (checkpoints, curve, bundle, logs)")] = Path(
        "runs/learner"
    ),
    steps: Annotated[int | None, typer.Option(help="total env steps (default: the config's)")] = None,
    seed: Annotated[int | None, typer.Option(help="training seed (default: the config's)")] = None,
    overrides: Annotated[list[str] | None, typer.Option("--set", help="config override KEY=VALUE (repeatable)")] = None,
    resume: Annotated[bool, typer.Option(help="continue the run in --run-dir")] = False,
    redis_url: Annotated[str | None, typer.Option(envvar="REDIS_URL", help="the scenario library's Redis")] = None,
    prefix: Annotated[str, typer.Option(envvar="ALIGNADV_LIBRARY_PREFIX", help="library key prefix")] = DEFAULT_PREFIX,
    generator_url: Annotated[
        str | None, typer.Option(envvar="ALIGNADV_GENERATOR_URL", help="generator server (unset: never perturb)")
    ] = None,
    token: Annotated[str | None, typer.Option(envvar="ALIGNADV_API_TOKEN", help="bearer token for the servers")] = None,
    tracking_uri: Annotated[str | None, typer.Option(envvar="MLFLOW_TRACKING_URI", help="MLflow server")] = None,
    sampler: Annotated[str, typer.Option(help=f"curriculum sampler: {', '.join(SAMPLERS)}")] = "capability",
    split: Annotated[str, typer.Option(help="library split the learner trains on")] = "train",
    mode: Annotated[str, typer.Option(help="generation mode: solvable or vanilla")] = "solvable",
    k: Annotated[int, typer.Option(help="candidates per generation (K)")] = 32,
    rho_min: Annotated[float, typer.Option(help="trigger: rho_min")] = 0.1,
    kappa: Annotated[float, typer.Option(help="trigger: kappa")] = 2.0,
    t_max: Annotated[float, typer.Option(help="trigger: T_max env steps")] = 1e6,
    name: Annotated[str, typer.Option(help="this learner's name (heartbeat)")] = "learner-0",
) -> None:
    """Train TD3 on the closed loop (module docstring)."""
    if not redis_url:
        raise typer.BadParameter("set REDIS_URL or pass --redis-url (alignadv up does)", param_hint="--redis-url")
    try:
        job = JobConfig.load(resolve_path(config), overrides or [], steps=steps, seed=seed, run_dir=run_dir)
        if tracking_uri:
            job = dataclasses.replace(job, tracking_uri=tracking_uri)
        library = RedisLibrary.from_url(redis_url, prefix=prefix)
        for scenario in job.env.scenarios():  # the env's pool = the bases of the library split it trains on
            library.add_base(scenario, split)
        loop = ClosedLoopConfig(split=split, sampler=sampler, trigger=TriggerSchedule(rho_min, kappa, t_max))
        hook = functools.partial(make_sampler, redis_url=redis_url, prefix=prefix, generator_url=generator_url,
                                 token=token, config=loop, mode=mode, k=k, seed=job.td3.seed)  # fmt: skip
        progress = LibraryProgress(library)
        beat = Heartbeat(library.client, prefix, "learner", name, status=lambda: {"env_steps": progress.env_steps})
        beat.start()
        try:
            summary = run_job(job, resume=resume, progress=progress, sampler=hook)
        finally:
            beat.stop()
    except AlignADVError as exc:
        print(f"learner: {exc}", file=sys.stderr)
        raise typer.Exit(getattr(exc, "exit_code", 1)) from None
    summary["counters"] = library.counters()
    print(json.dumps(summary, default=str))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    app()
