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
