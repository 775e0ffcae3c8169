"""`alignadv generate` and `alignadv generator ...`: the generation record, pictures, export, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from PIL import Image

from alignadv.errors import DatasetError, GenerationError, RunDirError
from alignadv.generator.config import ModelConfig
from alignadv.generator.model import Forecaster
from alignadv.generator.train import save_model
from alignadv.scenario.codec import encode_scenario
from alignadv.scenario.dataset import write_dataset
from alignadv.scenario.scenarionet import read_scenarionet_file
from alignadv.scenario.types import AgentType
from tests.unit.cli.runner import run
from tests.unit.scenario.builders import AgentSpec, make_scenario


@pytest.fixture
def model_file(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    model = Forecaster(config=ModelConfig(d_model=32, heads=2, encoder_layers=1, decoder_layers=1, raw_modes=8, k=4))
    path = tmp_path / "tiny.pt"
    save_model(model, path)
    return path


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    scenes = [make_scenario([AgentSpec(AgentType.VEHICLE, (20.0 + 5 * i, 3.5), (8.0, 0.0))],
                            scenario_id=f"s{i}", objects_of_interest=[1]) for i in range(2)]  # fmt: skip
    write_dataset(tmp_path / "ds", [*scenes, make_scenario([], scenario_id="empty")], name="tiny")
    return tmp_path / "ds"


def test_generate_vanilla_writes_record_pictures_and_export(monkeypatch, capsys, tmp_path, model_file, dataset) -> None:  # type: ignore[no-untyped-def]
    out, export = tmp_path / "out", tmp_path / "export"
    done = run(monkeypatch, capsys, "generate", str(dataset), "--mode", "vanilla", "--model", str(model_file),
               "--k", "4", "--out", str(out), "--export-scenarionet", str(export), "--json")  # fmt: skip
    assert done.code == 0, done.stderr
    doc = json.loads(done.stdout)
    assert doc["scenarios"] == 3 and doc["skipped_no_adversary"] == 1 and len(doc["rows"]) == 2
    assert json.loads((out / "generation.json").read_text()) == doc
    for row in doc["rows"]:
        assert Image.open(row["png"]).format == "PNG" and row["reason"] in {"collision", "nearest"}
    exported = [read_scenarionet_file(p) for p in doc["exported"]]
    chosen = {r["variant_id"] for r in doc["rows"] if not r["kept_base"]}
    assert {s.id for s in exported} == chosen and len(exported) == 2


def test_generate_gif_of_one_scenario(monkeypatch, capsys, tmp_path, model_file, dataset) -> None:  # type: ignore[no-untyped-def]
    done = run(monkeypatch, capsys, "generate", str(dataset), "--id", "s1", "--mode", "vanilla", "--model",
               str(model_file), "--k", "4", "--gif", "--out", str(tmp_path / "o"), "--json")  # fmt: skip
    assert done.code == 0, done.stderr
    (row,) = json.loads(done.stdout)["rows"]
    assert Image.open(row["gif"]).n_frames > 10


@pytest.mark.parametrize(
    ("extra", "code", "message"),
    [
        (["--mode", "attack"], GenerationError.exit_code, "unknown mode 'attack'"),
        (["--k", "99"], GenerationError.exit_code, "K = 99 is out of range"),
        (["--id", "empty"], GenerationError.exit_code, "empty: no adversary candidate"),
        (["--id", "nope"], DatasetError.exit_code, "no scenario with id 'nope'"),
    ],
)
def test_generate_bad_input_is_one_line(monkeypatch, capsys, model_file, dataset, extra, code, message) -> None:  # type: ignore[no-untyped-def]
    done = run(monkeypatch, capsys, "generate", str(dataset), "--model", str(model_file), *extra)
    assert done.code == code
    done.one_line_error(message)


def test_generate_missing_model_and_file(monkeypatch, capsys, tmp_path, dataset) -> None:  # type: ignore[no-untyped-def]
    done = run(monkeypatch, capsys, "generate", str(dataset), "--model", str(tmp_path / "none.pt"))
    assert done.code == GenerationError.exit_code
    done.one_line_error("none.pt: no such model file")
    pb = tmp_path / "x.pb"
    pb.write_bytes(encode_scenario(make_scenario(scenario_id="x")))
    assert run(monkeypatch, capsys, "generate", str(tmp_path / "missing.pb")).code == DatasetError.exit_code


def test_generator_jobs_refuse_a_used_run_dir_and_bad_sets(monkeypatch, capsys, tmp_path) -> None:  # type: ignore[no-untyped-def]
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "checkpoint.pt").write_bytes(b"")
    done = run(monkeypatch, capsys, "generator", "pretrain", "--run-dir", str(run_dir), "--no-track")
    assert done.code == RunDirError.exit_code
    done.one_line_error("pass --resume")
    done = run(monkeypatch, capsys, "generator", "evaluate", "--sets", "train,valid")
    assert done.code == 2
    done.one_line_error("unknown set(s) valid")
    missing = str(tmp_path / "none.pt")
    assert run(monkeypatch, capsys, "generator", "finetune", "--reference", missing).code == GenerationError.exit_code


def test_gallery_refuses_bad_input(monkeypatch, capsys, tmp_path, model_file) -> None:  # type: ignore[no-untyped-def]
    done = run(monkeypatch, capsys, "generator", "gallery", "--split", "valid")
    assert done.code == 2
    done.one_line_error("unknown split 'valid'")
    done = run(monkeypatch, capsys, "generator", "gallery", "--pretrained", str(model_file), "--finetuned",
               str(tmp_path / "none.pt"), "--out", str(tmp_path / "g"))  # fmt: skip
    assert done.code == GenerationError.exit_code
    done.one_line_error("none.pt: no such model file")
    assert not (tmp_path / "g").exists()  # nothing written before the inputs are checked
