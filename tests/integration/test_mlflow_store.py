"""The project's MLflow store with real processes: jobs starting at the same moment on a fresh machine
both get their run (store creation is serialised), runs carry the git commit, evaluations are runs of
their own, and `make mlflow-ui` serves the store (a real `mlflow ui` process, queried over HTTP)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from pathlib import Path

import pytest

from alignadv.rl.mlflow_tracking import GIT_COMMIT_TAG, Tracker, default_tracking_uri, log_evaluation
from alignadv.settings import REPO_ROOT

WORKER = """
import json, sys, time
from alignadv.rl.mlflow_tracking import Tracker
uri, run_dir, start = sys.argv[1], sys.argv[2], float(sys.argv[3])
while time.time() < start:  # every worker has imported MLflow; now all connect at the same moment
    time.sleep(0.001)
tracker = Tracker(run_dir, tracking_uri=uri, params={"td3": {"seed": 1}})
tracker.log_metrics({"crash_rate": 0.5}, step=0, prefix="eval/")
tracker.finish()
print(json.dumps({"run_id": tracker.run_id}))
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.slow
def test_jobs_starting_together_on_a_fresh_store_all_get_their_run(tmp_path: Path) -> None:
    uri = default_tracking_uri(tmp_path / "runs")  # a fresh store: no database yet
    assert not (tmp_path / "runs" / "mlruns" / "mlflow.db").exists()
    start = time.time() + 10.0  # three interpreters import MLflow (~3-5 s here), then connect at once
    args = [[sys.executable, "-c", WORKER, uri, str(tmp_path / f"job{i}"), str(start)] for i in range(3)]
    pipe = subprocess.PIPE
    procs = [subprocess.Popen(a, stdout=pipe, stderr=pipe, text=True, cwd=REPO_ROOT) for a in args]
    outputs = [p.communicate(timeout=180) for p in procs]
    for proc, (_, err) in zip(procs, outputs, strict=True):
        assert proc.returncode == 0, err[-3000:]  # without the lock: "duplicate column name: step" & co
    ids = {json.loads(out.strip().splitlines()[-1])["run_id"] for out, _ in outputs}
    assert len(ids) == 3
    again = Tracker(tmp_path / "job0")
    experiment = again.client.get_experiment_by_name("alignadv-td3").experiment_id
    assert again.resumed and {r.info.run_id for r in again.client.search_runs([experiment])} == ids


def test_runs_carry_the_git_commit_and_evaluations_are_runs(tmp_path: Path) -> None:
    head = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    uri = default_tracking_uri(tmp_path / "runs")
    tracker = Tracker(tmp_path / "job", tracking_uri=uri, params={"td3": {"seed": 1}})
    tags = tracker.client.get_run(tracker.run_id).data.tags
    assert tags[GIT_COMMIT_TAG] == head.stdout.strip() and tags["alignadv.git_dirty"] in ("true", "false")
    assert tags["alignadv.kind"] == "train"
    report = tmp_path / "report.json"
    report.write_text("{}\n")
    run_id = log_evaluation(uri, run_name="eval b test", params={"policy": "b", "split": "test"},
                            summary={"crash_rate": 0.25, "rc": 0.9}, step=2000, artifacts=[report])  # fmt: skip
    run = tracker.client.get_run(run_id)
    assert run.info.status == "FINISHED" and run.data.tags["alignadv.kind"] == "evaluate"
    assert run.data.metrics == {"eval/crash_rate": 0.25, "eval/rc": 0.9} and run.data.params["split"] == "test"
    assert run.data.tags[GIT_COMMIT_TAG] == head.stdout.strip()
    assert [a.path for a in tracker.client.list_artifacts(run_id)] == ["report.json"]
    assert tracker.client.get_experiment(run.info.experiment_id).name == "alignadv-eval"


@pytest.mark.slow
def test_make_mlflow_ui_serves_the_project_store(tmp_path: Path) -> None:
    store = tmp_path / "runs" / "mlruns"
    tracker = Tracker(tmp_path / "job", tracking_uri=default_tracking_uri(tmp_path / "runs"), params={"a": 1})
    tracker.log_metrics({"crash_rate": 0.3}, step=1000, prefix="eval/")
    tracker.finish()
    stray = REPO_ROOT / "mlflow.db"
    existed = stray.exists()
    port = _free_port()
    cmd = ["make", "--no-print-directory", "-o", ".venv/.alignadv-installed", "mlflow-ui",
           f"MLFLOW_STORE={store}", f"MLFLOW_PORT={port}"]  # fmt: skip
    log = (tmp_path / "ui.log").open("w")
    proc = subprocess.Popen(cmd, cwd=REPO_ROOT, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"make mlflow-ui did not serve: {(tmp_path / 'ui.log').read_text()[-2000:]}")
            time.sleep(0.5)
        query = urllib.parse.urlencode({"experiment_name": "alignadv-td3"})
        with urllib.request.urlopen(f"{url}/api/2.0/mlflow/experiments/get-by-name?{query}", timeout=10) as r:
            experiment = json.loads(r.read())["experiment"]
        body = json.dumps({"experiment_ids": [experiment["experiment_id"]]}).encode()
        request = urllib.request.Request(f"{url}/api/2.0/mlflow/runs/search", data=body,
                                         headers={"Content-Type": "application/json"})  # fmt: skip
        with urllib.request.urlopen(request, timeout=10) as r:
            runs = json.loads(r.read())["runs"]
        assert [run["info"]["run_id"] for run in runs] == [tracker.run_id]
        assert runs[0]["data"]["metrics"][0]["key"] == "eval/crash_rate"
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
        log.close()
    assert stray.exists() == existed  # the UI used the project store, not a new ./mlflow.db
