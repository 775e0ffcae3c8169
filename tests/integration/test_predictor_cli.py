"""The capability predictor's jobs through the CLI on a tiny data set (subprocesses, the recorded bundles as a
run's checkpoints): `predictor dataset` (built, then resumed with nothing left to do), `table3`, `sweep`,
`fingerprints`; and the one-line errors of bad input. Budget: < ~150 s on 2 shared cores."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from tests.integration.test_train_cli import cli, run_cli

ROOT = Path(__file__).resolve().parents[2]
BUNDLES = [ROOT / p for p in ("results/rl/log_replay/bundle", "results/experts/e1/bundle", "results/experts/e2/bundle")]


def test_dataset_table3_sweep_and_fingerprints(tmp_path: Path) -> None:
    run = tmp_path / "run"
    for k in range(6):  # consecutive checkpoints that differ: 5 pairs
        shutil.copytree(BUNDLES[k % 3], run / "policies" / f"step_{1000 * (k + 1):08d}")
    ds = tmp_path / "ds"
    doc = cli(tmp_path, "predictor", "dataset", "--run", str(run), "--n-base", "8", "--n-adv", "2", "--out", str(ds))
    assert doc["pairs"] == 5 and doc["scenarios"] == 10 and doc["adversarial_scenarios"] == 2
    assert doc["samples"] == 50 and doc["checkpoints_built"] == 6
    assert 0.0 < doc["positive_rate"] < 1.0
    again = cli(tmp_path, "predictor", "dataset", "--run", str(run), "--n-base", "8", "--n-adv", "2", "--out", str(ds))
    assert again["checkpoints_built"] == 0 and again["samples"] == 50
    other = run_cli(tmp_path, "predictor", "dataset", "--run", str(run), "--n-base", "9", "--out", str(ds))
    assert other.returncode != 0 and "was built with other settings (n_base 8 -> 9" in other.stderr
    t3 = cli(tmp_path, "predictor", "table3", "--dataset", str(ds), "--variant", "full", "--variant", "mlp", "--seeds",
             "0,1", "--epochs", "2", "--d-model", "16", "--heads", "2", "--out", str(tmp_path / "t3"))  # fmt: skip
    assert set(t3["rows"]) == {"full", "mlp", "bc_gap", "avg_q", "min_q"}
    assert t3["rows"]["full"]["auc"]["runs"] == 2 and t3["rows"]["min_q"]["auc"]["runs"] == 1
    assert all(0.0 <= r[m]["mean"] <= 1.0 for r in t3["rows"].values() for m in r)
    assert t3["pairs"] == {"train": 3, "val": 1, "test": 1}
    assert set(t3["reference"]["prev_outcome"]) == set(t3["rows"]["full"])
    for name in ("table3.json", "table3.md", "radar_ablations.png", "radar_baselines.png", "capability.pt"):
        assert (tmp_path / "t3" / name).is_file(), name
    sizes = ("--d-model", "16", "--heads", "2")
    only = cli(tmp_path, "predictor", "table3", "--dataset", str(ds), "--variant", "full", "--variant", "lstm",
               "--seeds", "0,1", *sizes, "--report-only", "--out", str(tmp_path / "t3"))  # fmt: skip
    assert "lstm" not in only["rows"] and only["rows"]["full"]["auc"] == t3["rows"]["full"]["auc"]
    other = run_cli(tmp_path, "predictor", "table3", "--dataset", str(ds), "--variant", "full", "--report-only",
                    "--out", str(tmp_path / "t3"))  # fmt: skip
    assert other.returncode != 0 and "was trained with another model configuration" in other.stderr
    cell = json.loads((tmp_path / "t3" / "cells" / "full_seed0.json").read_text())
    assert len(cell["history"]) == 2 and set(cell["test"]) == set(t3["rows"]["full"])
    sw = cli(tmp_path, "predictor", "sweep", "--dataset", str(ds), "--d-model", "8,16", "--dropout", "0.1",
             "--heads", "2", "--epochs", "1", "--out", str(tmp_path / "sw"))  # fmt: skip
    assert len(sw["rows"]) == 2 and sw["chosen"]["val_auc"] == max(r["val_auc"] for r in sw["rows"])
    fp = cli(tmp_path, "predictor", "fingerprints", "--dataset", str(ds), "--folds", "2", "--out", str(tmp_path / "fp"))
    assert fp["policies"] == 6 and fp["runs"] == {"run": 6} and np.isfinite(fp["mae"])
    for name in ("fingerprint_cosine.png", "fingerprint_tsne.png", "fingerprint_mae.png", "fingerprint.json"):
        assert (tmp_path / "fp" / name).is_file(), name
    bad = run_cli(tmp_path, "predictor", "table3", "--dataset", str(tmp_path / "nowhere"))
    assert bad.returncode != 0 and "no built data set in" in bad.stderr and "Traceback" not in bad.stderr
    bad = run_cli(tmp_path, "predictor", "dataset", "--run", str(tmp_path), "--out", str(tmp_path / "x"))
    assert bad.returncode != 0 and "has no policies/ folder" in bad.stderr and "Traceback" not in bad.stderr
