"""`alignadv predictor probes`: S_probe from real rollouts of a recorded policy, as a file, a picture and JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from alignadv.predictor.probes import CRIT, ProbeSet
from alignadv.scenario.dataset import write_dataset
from alignadv.scenario.synth.generate import synthesize
from tests.unit.cli.runner import run

ROOT = Path(__file__).resolve().parents[3]
E1 = ROOT / "results" / "experts" / "e1" / "bundle"


@pytest.mark.slow
def test_probes_from_a_policys_rollouts(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
                                        tmp_path: Path) -> None:  # fmt: skip
    data = tmp_path / "data"
    write_dataset(data, synthesize(6, seed=3), name="probe-test")
    out = tmp_path / "probes"
    r = run(monkeypatch, capsys, "predictor", "probes", "--policy", str(E1), "--dataset-dir", str(data), "--split",
            "all", "--m", "24", "--n-rep", "12", "--out", str(out), "--json")  # fmt: skip
    assert r.code == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["m"] == 24 and doc["n_rep"] == 12 and doc["n_crit"] == 12 and doc["state_dim"] == 112
    probes = ProbeSet.load(out / "probes.npz")
    assert probes.digest == doc["digest"] and np.all(probes.ttc[probes.kind == CRIT] > 0.1)
    assert (out / "probes.png").stat().st_size > 10_000 and json.loads((out / "probes.json").read_text()) == {
        k: v for k, v in doc.items() if k != "out"}  # fmt: skip


def test_a_missing_policy_is_one_line(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
                                      tmp_path: Path) -> None:  # fmt: skip
    r = run(monkeypatch, capsys, "predictor", "probes", "--policy", str(tmp_path / "nope"), "--out", str(tmp_path))
    r.one_line_error("no policy bundle at", "nope")
