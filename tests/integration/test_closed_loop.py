"""The closed loop through real processes (`alignadv up`): redis-server, MLflow, evaluator workers, the generator
and predictor servers under uvicorn, the coordinator, and the RLlib TD3 learner on a small scenario set.

One run, with Redis killed (-9) and restarted mid-run: at least two re-weighting cycles, variants generated,
stored and evicted at capacity, weights that change between versions, the learner's metrics and checkpoints in
MLflow; nothing acknowledged before the crash is lost (AOF with appendfsync always). And: with the generator
down the learner trains on unperturbed scenarios and counts the misses.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from alignadv.curriculum.redis_library import RedisLibrary
from alignadv.curriculum.redis_server import EmbeddedRedis, free_port

ROOT = Path(__file__).resolve().parents[2]
ALIGNADV = Path(sys.executable).with_name("alignadv")
SMALL = ["--set", "env.synth_n=10"]  # 8 training bases: 5 variants per base fill up within the run
SHORT = ["--set", "td3.warmup_steps=500", "--set", "td3.eval_every_steps=100000"]  # learn from step 500, no evals


def _snapshot(lib: RedisLibrary) -> dict[str, object]:
    ids = lib.ids("train")
    w = lib.weights()
    return {
        "variants": {b: lib.variants(b) for b in lib.bases("train")},
        "sequence": {sid: lib.scenario(sid).sequence for sid in ids if sid not in lib.bases("train")},  # type: ignore[union-attr]
        "weights": w,
        "outcomes": {sid: len(lib.outcomes(sid)) for sid in ids},
        "episodes": lib.counters().get("episodes", 0),
    }


@pytest.mark.slow
def test_the_closed_loop_survives_a_redis_crash(tmp_path: Path) -> None:
    port = free_port()
    redis = EmbeddedRedis(tmp_path / "redis", port=port).start()
    run = tmp_path / "up"
    env = os.environ | {"REDIS_URL": redis.url}
    cmd = [str(ALIGNADV), "up", "--run-dir", str(run), "--steps", "2400", "--every", "700", "--t-max", "900",
           "--evaluators", "1", *SMALL, *SHORT, "--until-learner-done", "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    lib = RedisLibrary.from_url(redis.url)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            w = lib.weights()
            if w is not None and sum(len(v) for v in _snapshot(lib)["variants"].values()) >= 3:  # type: ignore[union-attr]
                break
            time.sleep(1.0)
        assert proc.poll() is None, proc.stderr.read().decode()[-3000:] if proc.stderr else ""
        before = _snapshot(lib)
        redis.kill()  # SIGKILL: only what the AOF acknowledged survives
        time.sleep(1.0)
        redis = EmbeddedRedis(tmp_path / "redis", port=port).start()
        after = _snapshot(lib)
        out, err = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err.decode()[-3000:]
    # nothing acknowledged before the crash was lost (the services kept writing between the two snapshots:
    # a variant may only be missing if at least N_max newer variants of its base replaced it)
    bw, aw = before["weights"], after["weights"]
    assert bw is not None and aw is not None and aw.version >= bw.version
    for base, kept in before["variants"].items():  # type: ignore[union-attr]
        now = after["variants"][base]  # type: ignore[index]
        for vid in kept:
            newer = [v for v in now if after["sequence"][v] > before["sequence"][vid]]  # type: ignore[index]
            assert vid in now or len(newer) >= 5, (base, vid, now)
    for sid, n in before["outcomes"].items():  # type: ignore[union-attr]
        assert sid not in after["outcomes"] or after["outcomes"][sid] >= min(n, 100)  # type: ignore[operator,index]
    summary = json.loads(out)
    assert summary["episodes"] > before["episodes"] and summary["weight_versions"] > bw.version, summary  # it went on
    assert summary["weight_versions"] >= 2 and summary["variants_generated"] >= 5, summary
    assert summary["variants_evicted"] >= 1 and summary["episodes_adversarial"] >= 1, summary
    assert summary["counters"]["evaluator_jobs"] >= summary["variants_generated"], summary
    # weights change between versions (the history predictor sees new outcomes)
    first = dict(lib.weights(1).weights)  # type: ignore[union-attr]
    last = dict(lib.weights().weights)  # type: ignore[union-attr]
    assert first and first != last
    # the learner's metrics and checkpoints are in MLflow
    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{run / 'mlflow' / 'mlflow.db'}")
    runs = [r for e in client.search_experiments() for r in client.search_runs([e.experiment_id])]
    learner = next(r for r in runs if r.info.run_name == "learner")
    assert any(k.startswith("train/") for k in learner.data.metrics) and "eval/crash_rate" in learner.data.metrics
    assert [a.path for a in client.list_artifacts(learner.info.run_id, "checkpoints")]
    coordinator = next(r for r in runs if r.info.run_name == "coordinator")
    assert "coordinator/weights_entropy" in coordinator.data.metrics
    redis.stop()


@pytest.mark.slow
def test_with_the_generator_down_the_learner_trains_on_and_counts_misses(tmp_path: Path, redis_server) -> None:  # type: ignore[no-untyped-def]
    dead = f"http://127.0.0.1:{free_port()}"  # nothing listens there
    env = os.environ | {"REDIS_URL": redis_server.url, "ALIGNADV_GENERATOR_URL": dead,
                        "MLFLOW_TRACKING_URI": f"sqlite:///{tmp_path / 'mlflow.db'}"}  # fmt: skip
    cmd = [sys.executable, "-m", "services.learner", "--run-dir", str(tmp_path / "learner"), "--steps", "900",
           "--prefix", "gendown:", "--sampler", "uniform", "--t-max", "400", "--set", "td3.warmup_steps=300",
           "--set", "td3.eval_every_steps=100000", *SMALL]  # fmt: skip
    out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    counts = json.loads(out.stdout.strip().splitlines()[-1])["counters"]
    assert counts["triggers"] >= 1 and counts["generation_misses"] == counts["triggers"], counts
    assert counts["generation_errors"] >= 1 and counts["episodes"] >= 5 and "variants_played" not in counts


@pytest.mark.slow
def test_up_starts_every_service_and_ctrl_c_stops_them_all(tmp_path: Path) -> None:
    import signal

    import httpx

    run = tmp_path / "up"
    env = os.environ | {"COLUMNS": "200"}
    env.pop("REDIS_URL", None)
    log = (tmp_path / "up.log").open("wb")  # a file, not a pipe nobody reads while it runs
    proc = subprocess.Popen([str(ALIGNADV), "up", "--run-dir", str(run), "--no-learner", "--evaluators", "1"],
                            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)  # fmt: skip
    try:
        pids_file = run / "pids.json"
        deadline = time.monotonic() + 300
        while not pids_file.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
        assert pids_file.exists(), (tmp_path / "up.log").read_text()[-3000:]
        doc = json.loads(pids_file.read_text())
        pids, urls = doc["pids"], doc["urls"]
        assert {"redis", "mlflow", "evaluator-0", "generator", "predictor", "coordinator"} <= set(pids)
        for name in ("generator", "predictor"):
            assert httpx.get(f"{urls[name]}/readyz", timeout=5).status_code == 200
        assert httpx.get(f"{urls['mlflow']}/health", timeout=5).status_code == 200
        proc.send_signal(signal.SIGINT)  # what Ctrl-C sends the launcher (its children run in their own sessions)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
        log.close()
    assert proc.returncode == 0, (tmp_path / "up.log").read_text()[-3000:]
    deadline = time.monotonic() + 10
    alive = {n: p for n, p in pids.items() if Path(f"/proc/{p}").exists()}
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = {n: p for n, p in alive.items() if Path(f"/proc/{p}").exists()}
    assert not alive, f"still running after Ctrl-C: {alive}"
    assert (run / "redis" / "appendonly.aof").exists() or any((run / "redis").glob("appendonly*"))


@pytest.mark.slow
def test_the_coordinator_reweights_with_the_capability_model_on_the_learners_policy(tmp_path: Path) -> None:
    from tests.unit.predictor.test_dataset import _tiny_model

    port = free_port()
    redis = EmbeddedRedis(tmp_path / "redis", port=port).start()
    env = os.environ | {"REDIS_URL": redis.url, "ALIGNADV_CAPABILITY_MODEL": str(_tiny_model(tmp_path / "m.pt"))}
    cmd = [str(ALIGNADV), "up", "--run-dir", str(tmp_path / "up"), "--steps", "1600", "--every", "700",
           "--t-max", "900", "--evaluators", "1", "--predictor", "capability", *SMALL, *SHORT,
           "--until-learner-done", "--json"]  # fmt: skip
    try:
        out = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
        assert out.returncode == 0, out.stderr[-3000:]
        lib = RedisLibrary.from_url(redis.url)
        w = lib.weights()
        assert w is not None and w.source.startswith("capability@"), w
        policies = sorted((tmp_path / "up" / "learner" / "policies").glob("step_*"))
        steps = [int(p.name.split("_")[1]) for p in policies]  # exported at the training iteration crossing 700
        assert len(steps) >= 2 and steps[0] >= 700
        played = [sid for sid in lib.ids("train") if lib.context(sid) is not None]
        assert played, "the learner wrote no contexts"
        # scored scenarios got the model's p̂, so their weights differ from the prior's uniform share
        assert len(set(round(v, 9) for v in w.weights.values())) > 1
        coord = (tmp_path / "up" / "logs" / "coordinator.log").read_text()
        assert '"env_steps"' in coord and "Traceback" not in coord
    finally:
        redis.stop()
