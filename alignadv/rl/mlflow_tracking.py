"""MLflow tracking of training jobs and evaluations: one MLflow run per job, resumed with the job.

`Tracker(run_dir, tracking_uri=...)` opens (or, when `run_dir/mlflow_run.json` names one, re-opens)
the job's MLflow run. Params = the job's full config, flattened to dotted keys (logged once, when
the run is created); metrics = train/eval curves keyed by env steps; artifacts = small files
(resume points, policy bundles, curve JSON, plots); tags = the git commit of the code
(`mlflow.source.git.commit`, and whether the checkout had uncommitted changes). `log_evaluation`
records one `alignadv evaluate` as a finished run of its own. The tracking URI is an explicit
argument (the CLI passes it): an `http(s)://` URL uses that tracking server; None gives the local
store under `runs/mlruns`: a SQLite database `sqlite:///<runs>/mlruns/mlflow.db` with artifacts
in `<runs>/mlruns/artifacts/` (MLflow 3.18 refuses the plain `./mlruns` file backend unless
MLFLOW_ALLOW_FILE_STORE=true is set, so the local default is the SQLite file it recommends; still
one folder on disk, no server; `make mlflow-ui` serves it). The first connection to a SQLite store
creates its tables and runs MLflow's migrations; two jobs starting at once on a fresh machine
would race there (alembic: "duplicate column name", "expected to match one row"), so `connect`
holds a file lock beside the database around it. Uses `MlflowClient` (no global active-run
state), so several trackers and library callers do not interfere.
"""

from __future__ import annotations

import json
import math
import subprocess
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from alignadv.settings import REPO_ROOT

RUN_FILE = "mlflow_run.json"
"""Inside a job's run_dir: {"tracking_uri", "experiment_id", "run_id"} of its MLflow run."""
DEFAULT_EXPERIMENT = "alignadv-td3"
EVAL_EXPERIMENT = "alignadv-eval"
MAX_PARAM_CHARS = 6000
GIT_COMMIT_TAG = "mlflow.source.git.commit"
"""MLflow's own tag for the code version (the UI shows it as the run's source version)."""
LOCK_TIMEOUT_S = 300.0


def git_commit(root: Path = REPO_ROOT) -> tuple[str | None, bool]:
    """(HEAD commit of the checkout at `root`, whether tracked files differ from it); (None, False) outside git."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode != 0:
            return None, False
        status = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return None, False
    return head.stdout.strip(), bool(status.stdout.strip())


def code_tags() -> dict[str, str]:
    """Tags naming the code a run ran: the git commit and whether the checkout was dirty."""
    commit, dirty = git_commit()
    return {GIT_COMMIT_TAG: commit, "alignadv.git_dirty": str(dirty).lower()} if commit else {}


def connect(tracking_uri: str) -> Any:
    """An `MlflowClient` on `tracking_uri`. For a local SQLite store the first connection (which
    creates the tables and migrates the schema) runs under a file lock `<db>.lock`, so concurrent
    jobs never race in MLflow's migrations."""
    from mlflow.tracking import MlflowClient

    if not tracking_uri.startswith("sqlite:///"):
        return MlflowClient(tracking_uri=tracking_uri)
    from filelock import FileLock

    db = Path(tracking_uri.removeprefix("sqlite:///"))
    db.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(str(db) + ".lock", timeout=LOCK_TIMEOUT_S):
        return MlflowClient(tracking_uri=tracking_uri)


def default_tracking_uri(runs_dir: str | Path = "runs") -> str:
    """The local store `sqlite:///<runs_dir>/mlruns/mlflow.db` (absolute; the folder is created)."""
    root = Path(runs_dir).resolve() / "mlruns"
    root.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{root / 'mlflow.db'}"


def _experiment_id(client: Any, experiment: str, tracking_uri: str) -> str:
    """The id of `experiment`, created if absent (a concurrent creator may win: then its id)."""
    from mlflow.exceptions import MlflowException

    found = client.get_experiment_by_name(experiment)
    if found is not None:
        return str(found.experiment_id)
    try:
        return str(client.create_experiment(experiment, _artifact_location(tracking_uri)))
    except MlflowException:
        found = client.get_experiment_by_name(experiment)
        if found is None:
            raise
        return str(found.experiment_id)


def _log_params(client: Any, run_id: str, params: Mapping[str, Any]) -> None:
    from mlflow.entities import Param

    flat = [Param(k, v) for k, v in flatten(params).items()]
    for start in range(0, len(flat), 100):  # MLflow takes at most 100 params per batch
        client.log_batch(run_id, params=flat[start : start + 100])


def _log_metrics(client: Any, run_id: str, metrics: Mapping[str, Any], step: int, prefix: str = "") -> None:
    from mlflow.entities import Metric

    now = int(time.time() * 1000)
    rows = [
        Metric(f"{prefix}{k}", float(v), now, int(step))
        for k, v in metrics.items()
        if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(float(v))
    ]
    if rows:
        client.log_batch(run_id, metrics=rows)


def log_evaluation(
    tracking_uri: str,
    *,
    run_name: str,
    params: Mapping[str, Any],
    summary: Mapping[str, Any],
    step: int = 0,
    artifacts: Sequence[Path] = (),
    experiment: str = EVAL_EXPERIMENT,
) -> str:
    """One finished MLflow run for an evaluation (params, `eval/*` metrics at `step`, artifacts); its id."""
    client = connect(tracking_uri)
    experiment_id = _experiment_id(client, experiment, tracking_uri)
    run = client.create_run(experiment_id, run_name=run_name, tags={"alignadv.kind": "evaluate", **code_tags()})
    run_id = str(run.info.run_id)
    try:
        _log_params(client, run_id, params)
        _log_metrics(client, run_id, summary, step, "eval/")
        for path in artifacts:
            if path.is_dir():
                client.log_artifacts(run_id, str(path), path.name)
            else:
                client.log_artifact(run_id, str(path))
    except BaseException:
        client.set_terminated(run_id, status="FAILED")
        raise
    client.set_terminated(run_id, status="FINISHED")
    return run_id


def _artifact_location(tracking_uri: str) -> str | None:
    """Artifacts of a local SQLite store go next to it (`.../mlruns/artifacts`); servers choose their own."""
    if tracking_uri.startswith("sqlite:///"):
        return (Path(tracking_uri.removeprefix("sqlite:///")).parent / "artifacts").as_uri()
    return None


def flatten(doc: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Nested dict -> {"a.b.c": str(value)} (lists as JSON), values cut to MLflow's limit."""
    out: dict[str, str] = {}
    for key, value in doc.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            text = json.dumps(value, default=str) if isinstance(value, list | tuple) else str(value)
            out[name] = text[:MAX_PARAM_CHARS]
    return out


class Tracker:
    """The MLflow run of one training job (module docstring)."""

    def __init__(
        self,
        run_dir: str | Path,
        *,
        tracking_uri: str | None = None,
        experiment: str = DEFAULT_EXPERIMENT,
        run_name: str | None = None,
        params: Mapping[str, Any] | None = None,
        runs_dir: str | Path = "runs",
    ) -> None:
        self.run_dir = Path(run_dir)
        previous = self._previous()
        self.tracking_uri = tracking_uri or (previous or {}).get("tracking_uri") or default_tracking_uri(runs_dir)
        self.client = connect(self.tracking_uri)
        if previous and previous.get("tracking_uri") == self.tracking_uri:
            self.run_id, self.resumed = str(previous["run_id"]), True
            self.client.update_run(self.run_id, status="RUNNING")
            commit = code_tags().get(GIT_COMMIT_TAG)
            if commit:
                self.client.set_tag(self.run_id, "alignadv.git_commit_resumed", commit)
        else:
            self.run_id, self.resumed = self._create(experiment, run_name or self.run_dir.name, params or {}), False

    def _previous(self) -> dict[str, Any] | None:
        path = self.run_dir / RUN_FILE
        return json.loads(path.read_text()) if path.exists() else None

    def _create(self, experiment: str, run_name: str, params: Mapping[str, Any]) -> str:
        experiment_id = _experiment_id(self.client, experiment, self.tracking_uri)
        tags = {"run_dir": str(self.run_dir.resolve()), "alignadv.kind": "train", **code_tags()}
        run = self.client.create_run(experiment_id, run_name=run_name, tags=tags)
        _log_params(self.client, run.info.run_id, params)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        doc = {"tracking_uri": self.tracking_uri, "experiment_id": experiment_id, "run_id": run.info.run_id}
        (self.run_dir / RUN_FILE).write_text(json.dumps(doc, indent=2) + "\n")
        return str(run.info.run_id)

    def log_metrics(self, metrics: Mapping[str, Any], step: int, prefix: str = "") -> None:
        """Finite numeric values of `metrics` at `step` (env steps); None / NaN / non-numbers are skipped."""
        _log_metrics(self.client, self.run_id, metrics, step, prefix)

    def log_artifact(self, path: str | Path, artifact_path: str | None = None) -> None:
        """A file, or a folder's contents, under `artifact_path` of the run."""
        path = Path(path)
        if path.is_dir():
            self.client.log_artifacts(self.run_id, str(path), artifact_path)
        else:
            self.client.log_artifact(self.run_id, str(path), artifact_path)

    def finish(self, status: str = "FINISHED") -> None:
        """Mark the run FINISHED / FAILED / KILLED (a resumed job re-opens it)."""
        self.client.set_terminated(self.run_id, status=status)

    def metric_history(self, key: str) -> list[tuple[int, float]]:
        """(step, value) of one metric, in step order."""
        return sorted((m.step, m.value) for m in self.client.get_metric_history(self.run_id, key))
