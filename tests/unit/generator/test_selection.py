"""CAT's selection (collision likelihood against the ego prior, the solvability gate) and the generation pipeline."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from alignadv.generator.config import ModelConfig
from alignadv.generator.generate import GenerationError, generate, logged_prior
from alignadv.generator.model import Forecaster
from alignadv.generator.selection import COLLISION_DECAY, collision_probabilities, poses, select, variant_from_future
from alignadv.scenario.types import DT, AgentType
from tests.unit.scenario.builders import AgentSpec, make_scenario

HALF = (2.25, 0.95)


def straight(x0: float, y0: float, vx: float, vy: float, frames: int = 80) -> np.ndarray:
    t = np.arange(1, frames + 1) * DT
    xy = np.stack([x0 + vx * t, y0 + vy * t], 1)
    return poses(xy, float(np.arctan2(vy, vx)))


def test_collision_likelihood_decays_with_the_first_contact() -> None:
    ego = straight(0.0, 0.0, 10.0, 0.0)[None]  # east at 10 m/s
    crossing = straight(20.0, -20.0, 0.0, 10.0)  # meets the ego at (20, 0) at t = 2 s
    late = straight(40.0, -40.0, 0.0, 10.0)  # meets it at (40, 0) at t = 4 s
    far = straight(0.0, 30.0, 10.0, 0.0)  # a parallel road 30 m away
    p, near = collision_probabilities(np.stack([crossing, late, far]), ego, HALF, HALF)
    assert p[2, 0] == 0.0 and near[2, 0] == pytest.approx(30.0, abs=1e-6)
    assert 0 < p[1, 0] < p[0, 0] <= 1.0  # the later contact is less likely
    k0 = round(np.log(p[0, 0]) / np.log(COLLISION_DECAY))
    assert p[0, 0] == pytest.approx(COLLISION_DECAY**k0)


def test_select_takes_the_most_dangerous_allowed_candidate() -> None:
    probs = np.array([0.5, 0.3, 0.2])
    p_col = np.array([[0.0], [0.9], [0.95]])
    near = np.array([[3.0], [0.0], [0.0]])
    assert select(probs, p_col, near, np.array([True, True, True])).index == 1  # 0.3·0.9 > 0.2·0.95
    assert select(probs, p_col, near, np.array([True, False, True])).index == 2
    fallback = select(probs, p_col, near, np.array([True, False, False]))
    assert fallback.index == 0 and fallback.reason == "nearest"
    assert select(probs, p_col, near, np.zeros(3, bool)).index == -1


def test_variant_from_future_keeps_the_history() -> None:
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (25.0, 3.5), (9.0, 0.0))])
    c = s.current_index
    fut = s.agents.position[1, c + 1 :].astype(np.float64) + np.array([0.0, -0.05]) * np.arange(1, 81)[:, None]
    v = variant_from_future(s, 1, fut, "x.adv00", score=0.3)
    np.testing.assert_allclose(v.position, fut, atol=1e-4)
    np.testing.assert_allclose(v.velocity[5], [9.0, -0.5], atol=1e-3)  # Δposition / 0.1 s
    assert v.start_index == c + 1 and v.adversary_id == s.agents.ids[1] and v.score == pytest.approx(0.3)
    assert -0.1 < float(v.heading[40]) < 0.0  # drifting right: a small negative heading


def test_generate_modes_and_errors() -> None:
    torch.manual_seed(0)
    model = Forecaster(config=ModelConfig(d_model=32, heads=2, encoder_layers=1, decoder_layers=1, raw_modes=8, k=4))
    scenes = [make_scenario([AgentSpec(AgentType.VEHICLE, (20.0 + 5 * i, 3.5), (8.0, 0.0))],
                            scenario_id=f"s{i}", objects_of_interest=[1]) for i in range(2)]  # fmt: skip
    assert all(g.kept_base for g in generate(scenes, model, "replay"))
    vanilla = generate(scenes, model, "vanilla")
    assert all(len(g.candidates) == 4 and g.variant is not None and g.verdicts is None for g in vanilla)
    solvable = generate(scenes, model, "solvable")
    for g in solvable:
        assert g.verdicts is not None and g.verdicts.solvable.shape == (4,)
        if g.variant is not None:  # the chosen one is always one the experts solve
            assert g.verdicts.solvable[g.choice.index]
        else:
            assert not g.verdicts.solvable.any()
    assert logged_prior(scenes[0], 80).shape == (1, 80, 3)
    with pytest.raises(GenerationError, match="no adversary candidate"):
        generate([make_scenario([], scenario_id="empty")], model, "vanilla")
    with pytest.raises(GenerationError, match="out of range"):
        generate(scenes, model, "vanilla", k=9)
    with pytest.raises(GenerationError, match="unknown mode"):
        generate(scenes, model, "attack")  # type: ignore[arg-type]
