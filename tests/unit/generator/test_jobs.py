"""The generator's job helpers: Table 2's markdown, the min-TTC plot, publishing, the validation seeds."""

from __future__ import annotations

from pathlib import Path

from PIL import Image

from alignadv.generator.jobs import VAL_SEED_BASE, plot_dpo, plot_min_ttc, publish_model, table2_markdown
from alignadv.generator.pretrain_data import EXTRA_SEED_BASE


def _row(unsolvable: int, ttc: list[float]) -> dict:
    return {"scenarios": 2, "candidates": 64, "unsolvable": unsolvable, "solvable_rate": 1 - unsolvable / 64,
            "expert_crash_rate": unsolvable / 64, "min_ttc_s": sum(ttc) / len(ttc), "apd_m": 2.5, "fpd_m": 8.0,
            "variance_m2": 11.0, "min_ttc": ttc,
            "attack": {"log_replay_crash_rate": 0.5, "policy_crash_rate": 0.25}}  # fmt: skip


def test_table2_markdown_and_plot(tmp_path: Path) -> None:
    rows = {"pretrained/test": _row(4, [0.5, 1.5]), "finetuned/test": _row(0, [0.6, 1.4])}
    md = table2_markdown({"rows": rows}).splitlines()
    assert len(md) == 4 and md[2].startswith("| pretrained/test | 2 | 64 | 4 | 93.75 % | 6.25 % | 1.000 |")
    assert md[3].endswith("| 50.0 % | 25.0 % |")
    assert Image.open(plot_min_ttc(rows, tmp_path / "ttc.png")).format == "PNG"
    history = [{"epoch": 0, "heldout/solvable_rate": 0.9}, {"epoch": 1, "loss": 0.69, "reward_margin": 0.01,
               "heldout/solvable_rate": 0.95, "heldout/expert_crash_rate": 0.05, "heldout/min_ttc_s": 1.2}]  # fmt: skip
    assert Image.open(plot_dpo(history, tmp_path / "dpo.png")).format == "PNG"


def test_publish_copies_only_existing_files(tmp_path: Path) -> None:
    run, out = tmp_path / "run", tmp_path / "results"
    run.mkdir()
    (run / "best.pt").write_bytes(b"weights")
    written = publish_model(run, out, ["best.pt", "missing.json"])
    assert written == [out / "best.pt"] and (out / "best.pt").read_bytes() == b"weights"
    assert sorted(p.name for p in out.iterdir()) == ["best.pt"]  # no temporary file left behind


def test_validation_seeds_are_disjoint_from_the_other_data() -> None:
    assert VAL_SEED_BASE > EXTRA_SEED_BASE + 20 and EXTRA_SEED_BASE > 0  # base set: seed 0; extra: 1000 + k (k < 20)


def test_gallery_without_a_case_writes_an_empty_record(tmp_path: Path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """Bases where an untrained model's vanilla choice is solvable (or nothing is chosen) give no case: the gallery
    writes an empty cases.json and no picture (cases themselves: results/generation/gallery, made by the CLI)."""
    import json

    import torch

    from alignadv.generator import jobs
    from alignadv.generator.config import ModelConfig
    from alignadv.generator.model import Forecaster
    from alignadv.generator.train import save_model
    from alignadv.scenario.types import AgentType
    from tests.unit.scenario.builders import AgentSpec, make_scenario

    scenes = [make_scenario([AgentSpec(AgentType.VEHICLE, (14.0 + i, 3.5), (10.0, 0.0))], scenario_id=f"c{i}",
                            objects_of_interest=[1], sdc_speed=10.0 + 2 * i) for i in range(3)]  # fmt: skip
    monkeypatch.setattr(jobs, "base_split", lambda split: scenes)
    torch.manual_seed(0)
    model = Forecaster(config=ModelConfig(d_model=32, heads=2, encoder_layers=1, decoder_layers=1, raw_modes=8, k=4))
    save_model(model, tmp_path / "m.pt")
    assert jobs.run_gallery(tmp_path / "m.pt", tmp_path / "m.pt", tmp_path / "g", k=4) == []
    assert json.loads((tmp_path / "g" / "cases.json").read_text()) == []
    assert [p.name for p in (tmp_path / "g").iterdir()] == ["cases.json"]
