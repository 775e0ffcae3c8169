"""A small synthesised set shared by the synthesis tests (built once per test process)."""

from __future__ import annotations

import pytest

from alignadv.scenario.synth.config import SynthConfig
from alignadv.scenario.synth.generate import Synthesized, family_schedule, synthesize_indices

SMALL_N = 40
"""Scenarios in the shared set: every family several times, ~3 s to build."""


@pytest.fixture(scope="session")
def small_cfg() -> SynthConfig:
    return SynthConfig(n=SMALL_N, seed=0)


@pytest.fixture(scope="session")
def small_set(small_cfg: SynthConfig) -> list[Synthesized]:
    tasks = list(enumerate(family_schedule(small_cfg.n, dict(small_cfg.family_weights), small_cfg.seed)))
    return synthesize_indices(tasks, small_cfg)
