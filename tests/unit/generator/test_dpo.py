"""DPO (generator/dpo.py): the loss is log 2 at initialisation and its gradient raises log G(τ_w) − log G(τ_l);
preference pairs follow the paper's three cases."""

from __future__ import annotations

import copy
import math

import numpy as np
import torch

from alignadv.generator.config import ModelConfig
from alignadv.generator.dpo import build_preferences, dpo_loss, finetune
from alignadv.generator.features import candidates, extract
from alignadv.generator.model import Forecaster, as_tensors, log_prob
from alignadv.scenario.types import AgentType
from tests.unit.scenario.builders import AgentSpec, make_scenario

SMALL = ModelConfig(d_model=32, heads=2, encoder_layers=1, decoder_layers=1, raw_modes=8, k=4)


def setup() -> tuple[Forecaster, dict[str, torch.Tensor], torch.Tensor, torch.Tensor]:
    torch.manual_seed(1)
    model = Forecaster(config=SMALL)
    s = make_scenario([AgentSpec(AgentType.VEHICLE, (25.0, 3.5), (9.0, 0.0))])
    f = extract(s, candidates(s, model.fcfg, need_future=True), model.fcfg)
    x = as_tensors(f.take([0, 0]))
    tau_w = torch.as_tensor(np.repeat(f.future[:1], 2, 0))
    tau_l = tau_w + torch.tensor([0.0, 2.0])  # the same path 2 m to the left
    return model, x, tau_w, tau_l


def test_loss_is_log2_at_initialisation() -> None:
    model, x, tau_w, tau_l = setup()
    loss, margin = dpo_loss(model, copy.deepcopy(model), x, tau_w, tau_l)
    assert math.isclose(float(loss.detach()), math.log(2.0), rel_tol=1e-6) and abs(float(margin)) < 1e-6


def test_a_gradient_step_raises_the_preferred_likelihood_ratio() -> None:
    model, x, tau_w, tau_l = setup()
    reference = copy.deepcopy(model).eval()

    def gap() -> float:
        with torch.no_grad():
            mu, scale, logits = model(x)
            return float((log_prob(mu, scale, logits, tau_w) - log_prob(mu, scale, logits, tau_l)).mean())

    before = gap()
    opt = torch.optim.SGD(model.parameters(), lr=1e-3)
    loss, _ = dpo_loss(model, reference, x, tau_w, tau_l)
    loss.backward()
    opt.step()
    assert gap() > before
    after, _ = dpo_loss(model, reference, x, tau_w, tau_l)
    assert float(after) < math.log(2.0)


def test_preferences_and_a_short_finetune() -> None:
    """Two real conflict scenes: pairs only from scenarios with both kinds, counts add up; one DPO epoch runs and
    reports held-out statistics."""
    torch.manual_seed(0)
    model = Forecaster(config=SMALL)
    scenes = [make_scenario([AgentSpec(AgentType.VEHICLE, (14.0, 3.5), (10.0, 0.0))], scenario_id=f"c{i}",
                            objects_of_interest=[1], sdc_speed=10.0 + 2 * i) for i in range(2)]  # fmt: skip
    prefs = build_preferences(scenes, model, k=4, cap=3)
    c = prefs.counts
    assert c["scenarios"] == 2 and c["mixed"] + c["all_solvable"] + c["all_unsolvable"] == 2
    assert c["pairs"] == len(prefs.owner) == len(prefs.tau_w) == len(prefs.tau_l) <= 6
    tuned, history = finetune(model, prefs, scenes[:1], epochs=1, k=4)
    assert history[0]["epoch"] == 0 and "heldout/solvable_rate" in history[-1] and isinstance(tuned, Forecaster)


def test_finetune_resumes_from_its_checkpoint(tmp_path) -> None:  # type: ignore[no-untyped-def]
    """A run stopped after one epoch and resumed to two ends where an uninterrupted two-epoch run ends; the
    preference file round-trips exactly."""
    from alignadv.generator.jobs import load_preferences, save_preferences

    torch.manual_seed(0)
    model = Forecaster(config=SMALL)
    scenes = [make_scenario([AgentSpec(AgentType.VEHICLE, (14.0, 3.5), (10.0, 0.0))], scenario_id=f"c{i}",
                            objects_of_interest=[1], sdc_speed=10.0 + 2 * i) for i in range(2)]  # fmt: skip
    prefs = build_preferences(scenes, model, k=4, cap=3)
    if not prefs.counts["pairs"]:  # fall back to a hand-made pair so the optimiser has work to do
        prefs.tau_w, prefs.tau_l = prefs.features.future[:1], prefs.features.future[:1] + 2.0
        prefs.owner = np.zeros(1, np.int64)
    save_preferences(prefs, tmp_path / "p.npz")
    back = load_preferences(tmp_path / "p.npz")
    assert back.counts == prefs.counts and np.array_equal(back.tau_w, prefs.tau_w)
    assert back.features.scenario == prefs.features.scenario and np.array_equal(
        back.features.lanes, prefs.features.lanes
    )
    _, whole = finetune(model, back, [], epochs=2, k=4, lr=1e-3, checkpoint=tmp_path / "a.pt")
    finetune(model, back, [], epochs=1, k=4, lr=1e-3, checkpoint=tmp_path / "b.pt")
    _, resumed = finetune(model, back, [], epochs=2, k=4, lr=1e-3, checkpoint=tmp_path / "b.pt")
    assert [r["epoch"] for r in resumed] == [0, 1, 2]
    assert [r.get("loss") for r in resumed] == [r.get("loss") for r in whole]
    a = torch.load(tmp_path / "a.pt", weights_only=False)["model"]
    b = torch.load(tmp_path / "b.pt", weights_only=False)["model"]
    assert all(torch.equal(a[n], b[n]) for n in a)
