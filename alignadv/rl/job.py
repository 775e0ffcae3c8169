"""A TD3 training job on our driving env: config file -> RLlib TD3 -> curves, checkpoints, MLflow.

The story of `run_job` (CleanRL-style, top to bottom):
1. start Ray (`train.init_ray`), build TD3 on B batched envs of the training split (`env_adapter`);
2. resume if asked: from the newest full RLlib checkpoint in `run_dir/checkpoints/` (with the replay
   buffer: nothing lost but the envs' episodes in progress), else from the small committed resume
   point (`resume_point.py`: weights, optimizer states, counters; the buffer is re-filled);
3. evaluate the deterministic policy on every scenario of the eval split at step 0 (fresh runs) and
   whenever the env-step count crosses a multiple of `eval_every_steps`; after each evaluation
   write the curve (JSON + PNG), the per-scenario rows and the resume point, and log to MLflow;
4. train to exactly the requested step budget (`train.train`), full checkpoints every
   `checkpoint_every_steps` under `run_dir` (gitignored; ~1 GB at 1e6 rows), final bundle export.

`JobConfig.load(path)` reads a YAML or TOML file with sections `td3` (TD3Hyperparams fields),
`env` (EnvSpec fields + `num_envs`, `eval_split`) and `job` (run/results dirs, checkpoint cadence,
refill steps, MLflow), validated strictly before Ray starts (`config_schema.py`: unknown sections or
keys and wrong types are one-line `ConfigError`s); see `configs/td3_log_replay.yaml`.
"Log replay": background agents replay their logs (no adversary), the paper's baseline training.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from alignadv.rl.config import TD3Hyperparams
from alignadv.rl.config_schema import check_inputs, read_job_document, set_fields
from alignadv.rl.curve import Curve
from alignadv.rl.env_adapter import EnvSpec
from alignadv.rl.evaluate import evaluate_policy

TUPLE_FIELDS = ("actor_hiddens", "critic_hiddens")


@dataclass(frozen=True)
class JobConfig:
    """Everything a training job needs (sections of the config file)."""

    td3: TD3Hyperparams = field(default_factory=TD3Hyperparams)
    env: EnvSpec = field(default_factory=EnvSpec)
    num_envs: int = 4
    """B sub-environments of the one local EnvRunner (one round = 50·B env steps, then 50·B updates)."""
    eval_split: str = "test"
    run_dir: str = "runs/rl/log_replay"
    """Full checkpoints, progress.jsonl, bundles, per-eval rows (gitignored)."""
    results_dir: str | None = None
    """Committed outputs: curve.json/png, latest eval, resume point (None: none written)."""
    checkpoint_every_steps: int = 25_000
    refill_steps: int = 10_000
    """Env steps of the current policy (with exploration noise) that re-fill the replay buffer when
    resuming from a resume point (not counted in the training step count)."""
    tracking_uri: str | None = None
    experiment: str = "alignadv-td3"
    eval_gifs: int = 0
    """GIFs of the first N eval scenarios at every evaluation (under run_dir/evals)."""

    @classmethod
    def load(cls, path: str | Path, **overrides: Any) -> JobConfig:
        """Read a `.yaml`/`.yml` or `.toml` config, validated strictly (`config_schema`) and checked
        against the dataset it names, before anything starts; `overrides` ("steps", "seed", "run_dir")
        win. Raises ConfigError with one line naming the file and the key."""
        doc = read_job_document(path)
        td3 = set_fields(doc.td3)
        for key in TUPLE_FIELDS:
            if key in td3:
                td3[key] = tuple(td3[key])
        env = set_fields(doc.env)
        top = {k: env.pop(k) for k in ("num_envs", "eval_split") if k in env}
        job = cls(td3=TD3Hyperparams(**td3), env=EnvSpec(**env), **top, **set_fields(doc.job))
        check_inputs(job.env.dataset_dir, [job.env.split, job.eval_split], str(path))
        return job.with_overrides(**overrides)

    def with_overrides(
        self, steps: int | None = None, seed: int | None = None, run_dir: str | Path | None = None
    ) -> JobConfig:
        td3 = self.td3.replace(
            total_steps=steps if steps is not None else self.td3.total_steps,
            seed=seed if seed is not None else self.td3.seed,
        )
        return dataclasses.replace(self, td3=td3, run_dir=str(run_dir) if run_dir is not None else self.run_dir)

    def resolved(self) -> JobConfig:
        """The job with absolute run/results dirs (RLlib's checkpoint writer needs absolute paths)."""
        results = str(Path(self.results_dir).resolve()) if self.results_dir else None
        return dataclasses.replace(self, run_dir=str(Path(self.run_dir).resolve()), results_dir=results)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["td3"] = self.td3.to_dict()
        return out


def build_config(job: JobConfig) -> Any:
    """The RLlib TD3Config of a job (CAT hyperparameters from `job.td3`, our batched env)."""
    from alignadv.rl.env_adapter import configure_env
    from alignadv.rl.td3 import TD3Config

    return configure_env(TD3Config.from_hyperparams(job.td3), job.env, job.num_envs)


def run_job(job: JobConfig, *, resume: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Train (or resume) `job` to `job.td3.total_steps` env steps; returns the final summary (module docstring)."""
    from alignadv.rl import resume_point
    from alignadv.rl.mlflow_tracking import Tracker
    from alignadv.rl.train import init_ray, train

    started = time.perf_counter()
    job = job.resolved()
    run_dir = Path(job.run_dir)
    ray_s = init_ray(num_cpus=2)
    algo, source = resume_point.build(build_config(job), job, resume=resume, log=log)
    log(f"ray {ray_s:.1f} s; starting at {algo.env_steps} env steps ({source})")
    tracker = Tracker(run_dir, tracking_uri=job.tracking_uri, experiment=job.experiment, params=job.to_dict())
    curve = Curve.resume(job.results_dir or run_dir, upto=algo.env_steps, config=job.to_dict())
    evaluator = Evaluator(job, curve, tracker, log)
    if algo.env_steps == 0:
        evaluator(algo)
    try:
        train(
            algo,
            total_env_steps=job.td3.total_steps,
            run_dir=run_dir,
            checkpoint_every_steps=job.checkpoint_every_steps,
            eval_every_steps=job.td3.eval_every_steps,
            evaluate=evaluator,
            log=lambda rec: evaluator.on_iteration(rec),
        )
    except BaseException:
        tracker.finish("KILLED" if sys.exc_info()[0] is KeyboardInterrupt else "FAILED")
        raise
    if not curve.evals or curve.evals[-1]["env_steps"] != algo.env_steps:
        evaluator(algo)
    meta = {"env_spec": dataclasses.asdict(job.env)}
    bundle = algo.export_policy_bundle(run_dir / "bundle", meta=meta)
    if job.results_dir:  # the final policy next to its curve (~1 MB; no Ray needed to load it)
        algo.export_policy_bundle(Path(job.results_dir) / "bundle", meta=meta)
    tracker.log_artifact(bundle, "bundle")
    tracker.finish()
    algo.stop()
    last = curve.evals[-1]
    return {
        "env_steps": algo.env_steps,
        "source": source,
        "bundle": str(bundle),
        "run_dir": str(run_dir),
        "mlflow_run_id": tracker.run_id,
        "tracking_uri": tracker.tracking_uri,
        "final_eval": last,
        "wall_s": time.perf_counter() - started,
    }


class Evaluator:
    """Called by `train.train` at eval boundaries: evaluate, record the curve, resume point, MLflow."""

    def __init__(self, job: JobConfig, curve: Curve, tracker: Any, log: Callable[[str], None]) -> None:
        self.job, self.curve, self.tracker, self.log = job, curve, tracker, log
        self.scenarios = job.env.with_split(job.eval_split).scenarios()
        self.run_dir = Path(job.run_dir)

    def on_iteration(self, record: Mapping[str, Any]) -> None:
        train_row = {k: record.get(k) for k in ("env_steps", "episode_return_mean", "critic_loss", "time_this_iter_s")}
        self.curve.add_train(train_row)
        self.tracker.log_metrics(train_row, step=int(record["env_steps"]), prefix="train/")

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
        out = Path(self.job.results_dir) if self.job.results_dir else self.run_dir
        files = self.curve.save(out, latest_rows=report.rows)
        for path in files:
            self.tracker.log_artifact(path, "curve")
        if self.job.results_dir:
            point = resume_point.save(algo, Path(self.job.results_dir) / resume_point.DIRNAME, self.job)
            self.tracker.log_artifact(point, "resume_point")
        self.log(
            f"eval @ {step}: crash {report.summary['crash_rate']:.3f} rc {report.summary['rc']:.3f} "
            f"reward {report.summary['reward']:.1f} success {report.summary['success_rate']:.3f}"
        )
        return report.summary
