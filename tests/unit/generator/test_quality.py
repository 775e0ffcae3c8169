"""Table 2's diversity measures (APD, FPD, variance) and the attack-strength checks of the chosen variants."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from alignadv.generator.config import ModelConfig
from alignadv.generator.model import Forecaster
from alignadv.generator.quality import attack_strength, candidate_quality, diversity, log_replay_crash
from alignadv.generator.selection import variant_from_future
from alignadv.scenario.types import AgentType
from tests.unit.scenario.builders import AgentSpec, make_scenario


def test_diversity_of_parallel_lines() -> None:
    t = np.linspace(0.0, 8.0, 80)
    lines = np.stack([np.stack([t, np.full_like(t, y)], -1) for y in (0.0, 1.0, 3.0)])[None]  # [1, 3, 80, 2]
    d = diversity(lines)
    assert d["apd_m"] == pytest.approx((1 + 3 + 2) / 3)  # constant gaps, so time-averaged = final
    assert d["fpd_m"] == pytest.approx(d["apd_m"])
    ys = np.array([0.0, 1.0, 3.0])
    assert d["variance_m2"] == pytest.approx(ys.var(ddof=1))  # x is shared: only y varies
    fan = lines.copy()
    fan[..., 1] *= t / t[-1]  # the same end points, opening from one start
    f = diversity(fan)
    assert f["fpd_m"] == pytest.approx(d["fpd_m"]) and f["apd_m"] < d["apd_m"]
    assert diversity(lines[:, :1]) == {"apd_m": 0.0, "fpd_m": 0.0, "variance_m2": 0.0}


def test_log_replay_crash_follows_the_adversary_path() -> None:
    # ego east along y = 0 at 10 m/s (the builder's SDC); a vehicle ahead in the next lane
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (25.0, 3.5), (9.0, 0.0))], objects_of_interest=[1])
    c = s.current_index
    keep = s.agents.position[1, c + 1 :].astype(np.float64)
    assert not log_replay_crash(s, variant_from_future(s, 1, keep, "keep"))
    ego = s.agents.position[s.sdc_index, c + 1 :].astype(np.float64)
    assert log_replay_crash(s, variant_from_future(s, 1, ego + np.array([1.0, 0.0]), "onto-ego"))


def test_quality_and_attack_on_a_tiny_model() -> None:
    torch.manual_seed(0)
    model = Forecaster(config=ModelConfig(d_model=32, heads=2, encoder_layers=1, decoder_layers=1, raw_modes=8, k=4))
    scenes = [make_scenario([AgentSpec(AgentType.VEHICLE, (20.0 + 5 * i, 3.5), (8.0, 0.0))],
                            scenario_id=f"s{i}", objects_of_interest=[1]) for i in range(2)]  # fmt: skip
    q = candidate_quality([*scenes, make_scenario([], scenario_id="empty")], model, k=4)
    assert q["scenarios"] == 2 and q["skipped_no_adversary"] == 1 and q["candidates"] == 8
    assert q["unsolvable"] == round((1 - q["solvable_rate"]) * 8) and q["apd_m"] >= 0 and q["fpd_m"] >= 0
    assert len(q["min_ttc"]) == q["min_ttc_finite"] <= 8
    a = attack_strength(scenes, model, "vanilla", k=4)
    assert a["bases"] == 2 and a["kept_base"] == 0 and sum(a["reasons"].values()) == 2
    assert 0.0 <= a["log_replay_crash_rate"] <= 1.0
