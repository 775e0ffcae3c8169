"""MLflow tracking of training jobs: one MLflow run per job, resumed with the job.

`Tracker(run_dir, tracking_uri=...)` opens (or, when `run_dir/mlflow_run.json` names one, re-opens)
the job's MLflow run. Params = the job's full config, flattened to dotted keys (logged once, when
the run is created); metrics = train/eval curves keyed by env steps; artifacts = small files
(resume points, policy bundles, curve JSON, plots). The tracking URI is an explicit argument
(the CLI passes it): an `http(s)://` URL uses that tracking server; None gives the local store under
`runs/mlruns`: `sqlite:///<runs>/mlruns/mlflow.db` with artifacts in `<runs>/mlruns/artifacts/`
(MLflow 3.18 refuses the plain `./mlruns` file backend unless MLFLOW_ALLOW_FILE_STORE=true is set,
so the local default is the SQLite file it recommends; still one folder on disk, no server).
Uses `MlflowClient` (no global active-run state), so several trackers and library callers do not
interfere.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

RUN_FILE = "mlflow_run.json"
"""Inside a job's run_dir: {"tracking_uri", "experiment_id", "run_id"} of its MLflow run."""
DEFAULT_EXPERIMENT = "alignadv-td3"
MAX_PARAM_CHARS = 6000


def default_tracking_uri(runs_dir: str | Path = "runs") -> str:
    """The local store `sqlite:///<runs_dir>/mlruns/mlflow.db` (absolute; the folder is created)."""
    root = Path(runs_dir).resolve() / "mlruns"
    root.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{root / 'mlflow.db'}"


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
        from mlflow.tracking import MlflowClient

        self.run_dir = Path(run_dir)
        previous = self._previous()
        self.tracking_uri = tracking_uri or (previous or {}).get("tracking_uri") or default_tracking_uri(runs_dir)
        self.client = MlflowClient(tracking_uri=self.tracking_uri)
        if previous and previous.get("tracking_uri") == self.tracking_uri:
            self.run_id, self.resumed = str(previous["run_id"]), True
            self.client.update_run(self.run_id, status="RUNNING")
        else:
            self.run_id, self.resumed = self._create(experiment, run_name or self.run_dir.name, params or {}), False

    def _previous(self) -> dict[str, Any] | None:
        path = self.run_dir / RUN_FILE
        return json.loads(path.read_text()) if path.exists() else None

    def _create(self, experiment: str, run_name: str, params: Mapping[str, Any]) -> str:
        from mlflow.entities import Param

        found = self.client.get_experiment_by_name(experiment)
        if found is not None:
            experiment_id = found.experiment_id
        else:
            experiment_id = self.client.create_experiment(experiment, _artifact_location(self.tracking_uri))
        run = self.client.create_run(experiment_id, run_name=run_name, tags={"run_dir": str(self.run_dir.resolve())})
        flat = [Param(k, v) for k, v in flatten(params).items()]
        for start in range(0, len(flat), 100):  # MLflow takes at most 100 params per batch
            self.client.log_batch(run.info.run_id, params=flat[start : start + 100])
        self.run_dir.mkdir(parents=True, exist_ok=True)
        doc = {"tracking_uri": self.tracking_uri, "experiment_id": experiment_id, "run_id": run.info.run_id}
        (self.run_dir / RUN_FILE).write_text(json.dumps(doc, indent=2) + "\n")
        return str(run.info.run_id)

    def log_metrics(self, metrics: Mapping[str, Any], step: int, prefix: str = "") -> None:
        """Finite numeric values of `metrics` at `step` (env steps); None / NaN / non-numbers are skipped."""
        from mlflow.entities import Metric

        now = int(time.time() * 1000)
        rows = [
            Metric(f"{prefix}{k}", float(v), now, int(step))
            for k, v in metrics.items()
            if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(float(v))
        ]
        if rows:
            self.client.log_batch(self.run_id, metrics=rows)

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
