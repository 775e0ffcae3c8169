"""`python -m services.coordinator`: re-weights the scenario library every N_eval env steps (Algorithm 1).

Watches the learner's env-step counter in the library; each time it crosses the next multiple of `--every`
(N_eval, paper: 25 k) it asks the predictor server for p̂ over the whole library split, publishes
W = 1 − p̂ normalised as a new weight version (readers see whole versions only), and logs to MLflow: the
weight version, weight entropy (and normalised), library size, generation counts, trigger rate, fallbacks.
Restartable: the next re-weighting point follows the newest published version. `--cycles N` stops after N
re-weightings (tests, demos). Prints one JSON line per cycle on stdout.
"""

from __future__ import annotations

import json
import signal
import sys
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from alignadv.curriculum.library import LibraryError
from alignadv.curriculum.redis_library import DEFAULT_PREFIX, RedisLibrary
from alignadv.curriculum.samplers import normalised_capability_weights, weight_stats
from alignadv.errors import AlignADVError
from services.common.heartbeat import Heartbeat
from services.common.http_client import PredictorClient

app = typer.Typer(add_completion=False, help=__doc__, rich_markup_mode=None)


def cycle_metrics(library: RedisLibrary, weights: dict[str, float], version: int, seconds: float) -> dict[str, float]:
    """What one re-weighting logs (module docstring)."""
    c = library.counters()
    episodes = max(c.get("episodes", 0), 1)
    triggers = c.get("triggers", 0)
    return {
        "weight_version": float(version),
        **{f"weights_{k}": v for k, v in weight_stats(weights).items()},
        "library_size": float(library.size()),
        "episodes": float(c.get("episodes", 0)),
        "trigger_rate": triggers / episodes,
        "variants_generated": float(c.get("generator_variants", c.get("generation_requests", 0))),
        "variants_played": float(c.get("variants_played", 0)),
        "generation_misses": float(c.get("generation_misses", 0)),
        "generation_errors": float(c.get("generation_errors", 0)),
        "fallbacks": float(c.get("generation_misses", 0) + c.get("queue_full", 0) + c.get("row_conflicts", 0)),
        "crash_rate": c.get("crashes", 0) / episodes,
        "predict_s": seconds,
    }


def publish(library: RedisLibrary, p_hat: dict[str, float], split: str, source: str, steps: int,
            attempts: int = 3) -> tuple[int, dict[str, float], int]:  # fmt: skip
    """Publish W = 1 − p̂ normalised over the ids still in the library: the generator evicts variants while the
    predictor scores, so ids evicted meanwhile are dropped (counted) and a version that meets a fresh eviction
    is re-filtered and published again. Returns (version, weights, ids dropped)."""
    for attempt in range(attempts):
        live = set(library.ids(split))
        kept = {k: v for k, v in p_hat.items() if k in live}
        weights = normalised_capability_weights(kept)
        try:
            return library.publish_weights(weights, source=source, env_steps=steps), weights, len(p_hat) - len(kept)
        except LibraryError as exc:
            if "not in the library" not in str(exc) or attempt == attempts - 1:
                raise
    raise AssertionError("unreachable")


def _policy_ready(policy: str, step: int, poll_s: float, stop: dict[str, bool], wait_s: float = 300.0) -> bool:
    """For a learner's run folder: wait (up to `wait_s`) until it exported a policy at >= `step` env steps, so the
    predictor scores the policy of this re-weighting point, not the previous one. A bundle folder is ready."""
    from alignadv.predictor.capability import newest_step

    if (Path(policy) / "bundle.json").is_file():
        return True
    deadline = time.monotonic() + wait_s
    while not stop["now"] and time.monotonic() < deadline:
        have = newest_step(policy)
        if have is not None and have >= step:
            return True
        time.sleep(poll_s)
    if not stop["now"]:
        print(f"coordinator: no policy at >= {step} env steps under {policy} after {wait_s:.0f} s; scoring the "
              "newest there is", file=sys.stderr, flush=True)  # fmt: skip
    return not stop["now"]


@app.command()
def main(
    predictor_url: Annotated[str, typer.Option(envvar="ALIGNADV_PREDICTOR_URL", help="predictor server")],
    every: Annotated[int, typer.Option(help="N_eval: env steps between re-weightings")] = 25_000,
    predictor: Annotated[str, typer.Option(help="predictor name at the server (history, static, ...)")] = "history",
    split: Annotated[str, typer.Option(help="library split to re-weight")] = "train",
    policy: Annotated[
        str | None,
        typer.Option(
            help="policy bundle the capability model scores, or a learner's run folder (its newest policies/step_N)"
        ),
    ] = None,
    redis_url: Annotated[str | None, typer.Option(envvar="REDIS_URL", help="the scenario library's Redis")] = None,
    prefix: Annotated[str, typer.Option(envvar="ALIGNADV_LIBRARY_PREFIX", help="library key prefix")] = DEFAULT_PREFIX,
    token: Annotated[str | None, typer.Option(envvar="ALIGNADV_API_TOKEN", help="bearer token")] = None,
    tracking_uri: Annotated[str | None, typer.Option(envvar="MLFLOW_TRACKING_URI", help="MLflow server")] = None,
    experiment: Annotated[str, typer.Option(help="MLflow experiment")] = "alignadv-closed-loop",
    run_dir: Annotated[Path, typer.Option(help="where the coordinator keeps its MLflow run id")] = Path(
        "runs/coordinator"
    ),
    poll_s: Annotated[float, typer.Option(help="seconds between looks at the env-step counter")] = 0.5,
    cycles: Annotated[int | None, typer.Option(help="stop after this many re-weightings")] = None,
    name: Annotated[str, typer.Option(help="heartbeat name")] = "coordinator-0",
) -> None:
    """Re-weight the library every N_eval env steps (module docstring)."""
    if not redis_url:
        raise typer.BadParameter("set REDIS_URL or pass --redis-url (alignadv up does)", param_hint="--redis-url")
    if every < 1:
        raise typer.BadParameter("must be >= 1", param_hint="--every")
    stop = {"now": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(now=True))
    try:
        library = RedisLibrary.from_url(redis_url, prefix=prefix)
        client = PredictorClient(predictor_url, token=token)
        tracker = None
        if tracking_uri:
            from alignadv.rl.mlflow_tracking import Tracker

            tracker = Tracker(run_dir, tracking_uri=tracking_uri, experiment=experiment, run_name="coordinator",
                              params={"every": every, "predictor": predictor, "split": split})  # fmt: skip
        last = library.weights()
        next_at = (last.env_steps // every + 1) * every if last is not None and last.env_steps else every
        state: dict[str, Any] = {"next_at": next_at, "cycles": 0}
        beat = Heartbeat(library.client, prefix, "coordinator", name, status=lambda: dict(state)).start()
        print(f"coordinator: re-weighting every {every} env steps, next at {next_at}", file=sys.stderr, flush=True)
        while not stop["now"] and (cycles is None or state["cycles"] < cycles):
            steps = library.env_steps()
            if steps < state["next_at"]:
                time.sleep(poll_s)
                continue
            if policy is not None and not _policy_ready(policy, state["next_at"], poll_s, stop):
                continue  # a learner's run folder without the policy of this re-weighting point yet
            t0 = time.perf_counter()
            reply = client.predict(scenario_ids=None, split=split, predictor=predictor, policy=policy)
            p_hat = {str(k): float(v) for k, v in reply["p_hat"].items()}
            version, weights, dropped = publish(library, p_hat, split, f"{predictor}@{steps}", steps)
            metrics = cycle_metrics(library, weights, version, time.perf_counter() - t0) | {"weights_dropped": dropped}
            if tracker is not None:
                tracker.log_metrics(metrics, step=steps, prefix="coordinator/")
            state["cycles"] += 1
            state["next_at"] = (steps // every + 1) * every
            print(json.dumps({"env_steps": steps, **metrics}), flush=True)
        beat.stop()
        if tracker is not None:
            tracker.finish()
    except AlignADVError as exc:
        print(f"coordinator: {exc}", file=sys.stderr)
        raise typer.Exit(getattr(exc, "exit_code", 1)) from None


if __name__ == "__main__":
    app()
