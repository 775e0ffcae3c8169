"""A TD3 training job on our driving env: config file -> RLlib TD3 -> curves, checkpoints, MLflow.

The story of `run_job` (CleanRL-style, top to bottom):
1. check the run dir before anything starts (`check_run_dir`: a folder that already holds a run
   needs `--resume`), send library logs to `run_dir/train.log` (`run_log`);
2. start Ray (`train.init_ray`), build TD3 on B batched envs of the training split (`env_adapter`);
3. resume if asked: from the most advanced of the newest full RLlib checkpoint in
   `run_dir/checkpoints/` (with the replay buffer: nothing lost but the envs' episodes in progress),
   the run dir's resume point, or the recorded `results_dir`'s resume point (read only;
   `resume_point.py`: weights, optimizer states, counters; the buffer is re-filled);
4. evaluate the deterministic policy on every scenario of the eval split at step 0 (fresh runs) and
   whenever the env-step count crosses a multiple of `eval_every_steps`; after each evaluation
   write the curve (JSON + PNG), the per-scenario rows, the bundle and the resume point into the
   run dir, log to MLflow, and, only when publishing, copy them into `results_dir` (`publish.py`);
5. train to exactly the requested step budget (`train.train`), full checkpoints every
   `checkpoint_every_steps` under `run_dir` (gitignored; ~1 GB at 1e6 rows), final bundle export.

A run never writes outside its run dir (and the MLflow store) unless it publishes: recorded
results change only through `alignadv train --publish` / `--results-dir DIR` or `alignadv
publish`. While it works, `run_job` reports to a `JobProgress` (the CLI draws a live display).

`JobConfig.load(path)` reads a YAML or TOML file with sections `td3` (TD3Hyperparams fields),
`env` (EnvSpec fields + `num_envs`, `eval_split`) and `job` (run/results dirs, checkpoint cadence,
refill steps, MLflow), validated strictly before Ray starts (`config_schema.py`: unknown sections or
keys and wrong types are one-line `ConfigError`s), with `--set SECTION.KEY=VALUE` overrides merged
in first; see `configs/td3_log_replay.yaml`. `JobConfig.to_document()` is the resolved config in
the same three sections (`alignadv train --print-config`), and loads back to the same job.
"Log replay": background agents replay their logs (no adversary), the paper's baseline training.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from alignadv.errors import RunDirError
from alignadv.rl.config import TD3Hyperparams
from alignadv.rl.config_schema import check_inputs, read_job_document, set_fields
from alignadv.rl.curve import Curve
from alignadv.rl.env_adapter import EnvSpec, SamplerHook
from alignadv.rl.evaluate import evaluate_policy

TUPLE_FIELDS = ("actor_hiddens", "critic_hiddens")
JOB_KEYS = (
    "run_dir",
    "results_dir",
    "checkpoint_every_steps",
    "policy_every_steps",
    "refill_steps",
    "tracking_uri",
    "experiment",
    "eval_gifs",
)
"""`JobConfig` fields of a config file's `job:` section."""
RUN_MARKERS = ("checkpoints", "curve.json", "resume_point", "mlflow_run.json", "bundle", "progress.jsonl")
"""What a run leaves in its run dir; any of them means the folder holds a run."""
LOG_FILE = "train.log"
"""Inside the run dir: Ray/RLlib/MLflow logs and Python warnings of the job (not the terminal)."""


class JobProgress(Protocol):
    """What `run_job` reports while it works (`alignadv.cli.train_progress` draws it)."""

    def started(self, env_steps: int, total_steps: int, source: str) -> None:
        """Training starts at `env_steps` of `total_steps` (source: fresh / checkpoint / resume point)."""

    def stepped(self, env_steps: int, stats: Mapping[str, float]) -> None:
        """After every sampling round; stats: the training envs' recent crash_rate / rc (may be empty)."""

    def evaluated(self, row: Mapping[str, Any]) -> None:
        """An evaluation finished (env_steps, crash_rate, rc, reward, success_rate, ...)."""

    def note(self, line: str) -> None:
        """One line worth showing (start-up, resume details)."""


class LineProgress:
    """A `JobProgress` that prints notes and evaluations as plain lines (scripts, CI, --json)."""

    def __init__(self, log: Callable[[str], None] = print) -> None:
        self.log = log

    def started(self, env_steps: int, total_steps: int, source: str) -> None:
        self.log(f"training {env_steps} -> {total_steps} env steps ({source})")

    def stepped(self, env_steps: int, stats: Mapping[str, float]) -> None:
        return None

    def evaluated(self, row: Mapping[str, Any]) -> None:
        self.log(
            f"eval @ {row['env_steps']}: crash {row['crash_rate']:.3f} rc {row['rc']:.3f} "
            f"reward {row['reward']:.1f} success {row['success_rate']:.3f}"
        )

    def note(self, line: str) -> None:
        self.log(line)


@dataclass(frozen=True)
class JobConfig:
    """Everything a training job needs (sections of the config file)."""

    td3: TD3Hyperparams = field(default_factory=TD3Hyperparams)
    env: EnvSpec = field(default_factory=EnvSpec)
    num_envs: int = 4
    """B sub-environments of the one local EnvRunner (one round = 50·B env steps, then 50·B updates)."""
    eval_split: str = "test"
    run_dir: str = "runs/rl/log_replay"
    """Everything a run writes: full checkpoints, curve, per-eval rows, bundle, resume point, logs (gitignored)."""
    results_dir: str | None = None
    """The job's recorded results (committed, e.g. results/rl/log_replay): `--resume` may read its
    resume point; written only when `publish` is set (None: no recorded results)."""
    checkpoint_every_steps: int = 25_000
    policy_every_steps: int = 0
    """Export the policy bundle to `run_dir/policies/step_<n>` every this many env steps (0: never): the dense
    checkpoint series the capability predictor's offline data set is built from (small: ~1 MB each)."""
    refill_steps: int = 10_000
    """Env steps of the current policy (with exploration noise) that re-fill the replay buffer when
    resuming from a resume point (not counted in the training step count)."""
    tracking_uri: str | None = None
    experiment: str = "alignadv-td3"
    eval_gifs: int = 0
    """GIFs of the first N eval scenarios at every evaluation (under run_dir/evals)."""
    publish: bool = False
    """Copy curve, latest eval, bundle and resume point into `results_dir` after every evaluation
    (`alignadv train --publish` / `--results-dir DIR`; never set by a config file)."""

    @classmethod
    def load(cls, path: str | Path, overrides: Sequence[str] = (), **flags: Any) -> JobConfig:
        """Read a `.yaml`/`.yml` or `.toml` config with `--set` `overrides` merged in, validated strictly
        (`config_schema`) and checked against the dataset it names, before anything starts; `flags`
        (`with_overrides`: steps, seed, run_dir, results_dir, publish) win. Raises ConfigError with one
        line naming the file (or the --set item) and the key."""
        doc = read_job_document(path, overrides)
        td3 = set_fields(doc.td3)
        for key in TUPLE_FIELDS:
            if key in td3:
                td3[key] = tuple(td3[key])
        env = set_fields(doc.env)
        top = {k: env.pop(k) for k in ("num_envs", "eval_split") if k in env}
        job = cls(td3=TD3Hyperparams(**td3), env=EnvSpec(**env), **top, **set_fields(doc.job))
        check_inputs(job.env.dataset_dir, [job.env.split, job.eval_split], str(path))
        return job.with_overrides(**flags)

    def with_overrides(
        self,
        steps: int | None = None,
        seed: int | None = None,
        run_dir: str | Path | None = None,
        results_dir: str | Path | None = None,
        publish: bool = False,
    ) -> JobConfig:
        """The job with command-line flags applied; `results_dir` (a folder to publish to) implies `publish`."""
        td3 = self.td3.replace(
            total_steps=steps if steps is not None else self.td3.total_steps,
            seed=seed if seed is not None else self.td3.seed,
        )
        return dataclasses.replace(
            self,
            td3=td3,
            run_dir=str(run_dir) if run_dir is not None else self.run_dir,
            results_dir=str(results_dir) if results_dir is not None else self.results_dir,
            publish=publish or results_dir is not None,
        )

    def resolved(self) -> JobConfig:
        """The job with absolute run/results dirs (RLlib's checkpoint writer needs absolute paths)."""
        results = str(Path(self.results_dir).resolve()) if self.results_dir else None
        return dataclasses.replace(self, run_dir=str(Path(self.run_dir).resolve()), results_dir=results)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["td3"] = self.td3.to_dict()
        return out

    def to_document(self) -> dict[str, Any]:
        """The job as a config document (sections td3, env, job) that `load` reads back to this job
        (`publish` is a command-line decision and not part of it)."""
        td3 = self.td3.to_dict()
        if not td3.get("extra"):
            td3.pop("extra", None)
        env = dataclasses.asdict(self.env) | {"num_envs": self.num_envs, "eval_split": self.eval_split}
        return {"td3": td3, "env": env, "job": {k: getattr(self, k) for k in JOB_KEYS}}


def check_run_dir(job: JobConfig, resume: bool) -> None:
    """Refuse, before anything starts, a run dir that already holds a run (unless `resume`), a run dir
    that is a file, and publishing without a results dir. Raises RunDirError (one line)."""
    run = Path(job.run_dir)
    if run.exists() and not run.is_dir():
        raise RunDirError(f"run dir {run} is a file, not a folder")
    if job.publish and not job.results_dir:
        raise RunDirError(
            "--publish needs a results folder: set job.results_dir in the config or pass --results-dir DIR"
        )
    if job.publish and job.results_dir and Path(job.results_dir).resolve() == run.resolve():
        raise RunDirError(f"--results-dir {job.results_dir} is the run dir itself; publish into another folder")
    found = [name for name in RUN_MARKERS if (run / name).exists()]
    if found and not resume:
        raise RunDirError(
            f"{run} already holds a run ({', '.join(found)}); pass --resume to continue it, or choose another --run-dir"
        )


def build_config(job: JobConfig, sampler: SamplerHook = None) -> Any:
    """The RLlib TD3Config of a job (CAT hyperparameters from `job.td3`, our batched env; `sampler` its reset
    hook, e.g. the learner service's closed-loop sampler factory; None: uniform over the split)."""
    from alignadv.rl.env_adapter import configure_env
    from alignadv.rl.td3 import TD3Config

    return configure_env(TD3Config.from_hyperparams(job.td3), job.env, job.num_envs, sampler)


def run_job(
    job: JobConfig, *, resume: bool = False, progress: JobProgress | None = None, sampler: SamplerHook = None
) -> dict[str, Any]:
    """Train (or resume) `job` to `job.td3.total_steps` env steps; returns the final summary (module docstring).

    `sampler` is the env's scenario sampler hook (`env_adapter.SamplerHook`; None: uniform over the split).

    Library logs (Ray, RLlib, MLflow, warnings) go to `run_dir/train.log` while it runs.
    """
    job = job.resolved()
    check_run_dir(job, resume)
    report = progress if progress is not None else LineProgress()
    import mlflow.tracking  # noqa: F401  (they set up their loggers on import: import before redirecting)
    import ray.rllib  # noqa: F401

    import alignadv.rl.td3  # noqa: F401
    from alignadv.rl.run_log import library_logs_to

    run_dir = Path(job.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    with library_logs_to(run_dir / LOG_FILE):
        return _run(job, resume, report, sampler)


def _run(job: JobConfig, resume: bool, report: JobProgress, sampler: SamplerHook = None) -> dict[str, Any]:
    from alignadv.rl import resume_point
    from alignadv.rl.mlflow_tracking import Tracker
    from alignadv.rl.train import env_stats, init_ray, train

    started = time.perf_counter()
    run_dir = Path(job.run_dir)
    ray_s = init_ray(num_cpus=2)
    algo, source, curve_dir = resume_point.build(build_config(job, sampler), job, resume=resume, log=report.note)
    report.note(f"ray {ray_s:.1f} s; starting at {algo.env_steps} env steps ({source}); logs: {run_dir / LOG_FILE}")
    tracker = Tracker(run_dir, tracking_uri=job.tracking_uri, experiment=job.experiment, params=job.to_dict())
    curve = Curve.resume(curve_dir, upto=algo.env_steps, config=job.to_dict())
    evaluator = Evaluator(job, curve, tracker, report)
    report.started(algo.env_steps, job.td3.total_steps, source)
    algo.round_hook = lambda: report.stepped(algo.env_steps, env_stats(algo))
    if algo.env_steps == 0:
        evaluator(algo)
    try:
        train(
            algo,
            total_env_steps=job.td3.total_steps,
            run_dir=run_dir,
            checkpoint_every_steps=job.checkpoint_every_steps,
            policy_every_steps=job.policy_every_steps,
            policy_meta={"env_spec": dataclasses.asdict(job.env)},
            eval_every_steps=job.td3.eval_every_steps,
            evaluate=evaluator,
            log=lambda rec: evaluator.on_iteration(rec),
        )
    except BaseException:
        tracker.finish("KILLED" if sys.exc_info()[0] is KeyboardInterrupt else "FAILED")
        raise
    if not curve.evals or curve.evals[-1]["env_steps"] != algo.env_steps:
        evaluator(algo)
    bundle = algo.export_policy_bundle(run_dir / "bundle", meta={"env_spec": dataclasses.asdict(job.env)})
    published = evaluator.publish()
    tracker.log_artifact(bundle, "bundle")
    tracker.finish()
    algo.stop()
    last = curve.evals[-1]
    return {
        "env_steps": algo.env_steps,
        "source": source,
        "bundle": str(bundle),
        "run_dir": str(run_dir),
        "published_to": str(published) if published else None,
        "mlflow_run_id": tracker.run_id,
        "tracking_uri": tracker.tracking_uri,
        "final_eval": last,
        "wall_s": time.perf_counter() - started,
    }


class Evaluator:
    """Called by `train.train` at eval boundaries: evaluate, record curve, bundle, resume point, MLflow."""

    def __init__(self, job: JobConfig, curve: Curve, tracker: Any, report: JobProgress) -> None:
        self.job, self.curve, self.tracker, self.report = job, curve, tracker, report
        self.scenarios = job.env.with_split(job.eval_split).scenarios()
        self.run_dir = Path(job.run_dir)

    def on_iteration(self, record: Mapping[str, Any]) -> None:
        keys = ("env_steps", "episode_return_mean", "critic_loss", "time_this_iter_s", "train_crash_rate", "train_rc")
        train_row = {k: record.get(k) for k in keys}
        self.curve.add_train(train_row)
        self.tracker.log_metrics(train_row, step=int(record["env_steps"]), prefix="train/")

    def publish(self) -> Path | None:
        """Copy the run's recorded outputs into `results_dir` when the job publishes; returns that folder."""
        if not (self.job.publish and self.job.results_dir):
            return None
        from alignadv.rl.publish import publish_run

        publish_run(self.run_dir, self.job.results_dir)
        return Path(self.job.results_dir)

    def __call__(self, algo: Any) -> dict[str, Any]:
        from alignadv.rl import resume_point
        from alignadv.rl.bundle import PolicyBundle

        step = int(algo.env_steps)
        bundle = algo.export_policy_bundle(self.run_dir / "bundle", meta={"env_spec": dataclasses.asdict(self.job.env)})
        evals = self.run_dir / "evals"
        report = evaluate_policy(
            PolicyBundle.load(bundle),
            self.scenarios,
            observation=self.job.env.observation,
            gif=self.job.eval_gifs,
            gif_dir=evals / f"gifs_{step:08d}",
        )
        evals.mkdir(parents=True, exist_ok=True)
        (evals / f"step_{step:08d}.json").write_text(json.dumps(report.to_dict(), default=float) + "\n")
        row = {"env_steps": step, **report.summary, "eval_s": report.seconds, "time": time.time()}
        self.curve.add_eval(row)
        self.tracker.log_metrics(report.summary, step=step, prefix="eval/")
        self.tracker.log_artifact(bundle, f"checkpoints/step_{step:08d}")  # the policy at every evaluation
        for path in self.curve.save(self.run_dir, latest_rows=report.rows):
            self.tracker.log_artifact(path, "curve")
        point = resume_point.save(algo, self.run_dir / resume_point.DIRNAME, self.job)
        self.tracker.log_artifact(point, "resume_point")
        published = self.publish()
        if published is not None:
            self.report.note(f"published the run at {step} env steps to {published}")
        self.report.evaluated(row)
        return report.summary
