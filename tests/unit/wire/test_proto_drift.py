"""The committed protobuf code equals what grpcio-tools generates from proto/alignadv.proto."""

from __future__ import annotations

from pathlib import Path

from alignadv.pb.generate import PB_DIR, generate


def test_generated_code_has_no_drift(tmp_path: Path) -> None:
    for fresh in generate(tmp_path):
        committed = PB_DIR / fresh.name
        assert committed.read_text() == fresh.read_text(), f"{committed} is stale: run `make proto`"
