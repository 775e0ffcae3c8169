"""Our MLflow tracking against a real `mlflow server` process (the path a job takes when a server runs).

Starts the tracking server (SQLite backend, artifacts proxied by the server) on a free local port,
then drives `alignadv.rl.mlflow_tracking.Tracker` exactly as a training job does: create the run with the
flattened config as params, log eval metrics and an artifact, finish; re-open it from the run dir
(a resumed job keeps its run) and log more; every value is read back through the server's REST API.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import pytest

from alignadv.rl.mlflow_tracking import Tracker


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    root = tmp_path_factory.mktemp("mlflow")
    port = _free_port()
    log = (root / "server.log").open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
         "--backend-store-uri", f"sqlite:///{root / 'mlflow.db'}", "--artifacts-destination", str(root / "art"),
         "--workers", "1"],
        stdout=subprocess.DEVNULL, stderr=log, cwd=root,
    )  # fmt: skip
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    try:
        while True:
            try:
                with urllib.request.urlopen(f"{url}/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"mlflow server did not start: {(root / 'server.log').read_text()[-2000:]}")
            time.sleep(0.5)
        yield url
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        log.close()


@pytest.mark.slow
def test_tracker_logs_and_resumes_through_the_server(server: str, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    params = {"td3": {"actor_lr": 3e-4, "batch_size": 256}, "env": {"observation": "cat"}}
    tracker = Tracker(run_dir, tracking_uri=server, experiment="alignadv-test", params=params)
    assert not tracker.resumed and tracker.tracking_uri == server
    tracker.log_metrics({"eval/crash_rate": 0.4, "eval/rc": 0.6, "skip_nan": float("nan"), "flag": True}, step=0)
    tracker.log_metrics({"eval/crash_rate": 0.3, "eval/rc": 0.7}, step=25_000)
    curve = tmp_path / "curve.json"
    curve.write_text('{"evals": []}\n')
    tracker.log_artifact(curve, "results")
    tracker.finish()

    again = Tracker(run_dir, experiment="alignadv-test")  # resume: the run dir names server and run
    assert again.resumed and again.run_id == tracker.run_id and again.tracking_uri == server
    again.log_metrics({"eval/crash_rate": 0.2}, step=50_000)
    again.finish()

    run = again.client.get_run(tracker.run_id)
    assert run.info.status == "FINISHED"
    assert run.data.params["td3.actor_lr"] == "0.0003" and run.data.params["env.observation"] == "cat"
    assert set(run.data.metrics) == {"eval/crash_rate", "eval/rc"}  # NaN and bool values were skipped
    assert again.metric_history("eval/crash_rate") == [(0, 0.4), (25_000, 0.3), (50_000, 0.2)]
    listed = [f.path for f in again.client.list_artifacts(tracker.run_id, "results")]
    assert listed == ["results/curve.json"]
    local = again.client.download_artifacts(tracker.run_id, "results/curve.json", str(tmp_path / "dl"))
    assert Path(local).read_text() == '{"evals": []}\n'
