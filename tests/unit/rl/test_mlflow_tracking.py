"""MLflow tracking: one run per job (re-opened on resume), flattened params, metrics by step, artifacts."""

from __future__ import annotations

from pathlib import Path

from alignadv.rl.mlflow_tracking import RUN_FILE, Tracker, default_tracking_uri, flatten


def test_flatten_nested_config() -> None:
    flat = flatten({"td3": {"gamma": 0.99, "actor_hiddens": [256, 256]}, "env": {"split": None}})
    assert flat == {"td3.gamma": "0.99", "td3.actor_hiddens": "[256, 256]", "env.split": "None"}


def test_a_job_keeps_its_run_across_resumes(tmp_path: Path) -> None:
    uri = default_tracking_uri(tmp_path / "runs")
    assert uri.startswith("sqlite:///") and (tmp_path / "runs" / "mlruns").is_dir()
    run_dir = tmp_path / "job"
    first = Tracker(run_dir, tracking_uri=uri, params={"td3": {"gamma": 0.99}, "num_envs": 1})
    first.log_metrics({"crash_rate": 0.5, "rc": 0.4, "note": "x", "missing": None, "bad": float("nan")}, 0, "eval/")
    first.log_metrics({"crash_rate": 0.25}, 25_000, "eval/")
    (tmp_path / "curve.json").write_text("{}")
    first.log_artifact(tmp_path / "curve.json", "curve")
    first.finish()
    assert (run_dir / RUN_FILE).exists() and not first.resumed

    again = Tracker(run_dir)  # the URI is remembered in run_dir
    assert again.resumed and again.run_id == first.run_id and again.tracking_uri == uri
    assert again.metric_history("eval/crash_rate") == [(0, 0.5), (25_000, 0.25)]
    run = again.client.get_run(again.run_id)
    assert run.data.params == {"td3.gamma": "0.99", "num_envs": "1"}
    assert set(run.data.metrics) == {"eval/crash_rate", "eval/rc"}
    assert [a.path for a in again.client.list_artifacts(again.run_id, "curve")] == ["curve/curve.json"]
