"""The capability model and its Table-3 variants: shapes, masking, the Q-feature pipeline, and that it learns."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from alignadv.predictor.base import PredictorError
from alignadv.predictor.features import context_features, q_statistics
from alignadv.predictor.model import CapabilityModel, PredictorConfig, loss

B, L, F = 16, 20, 298


def _batch(seed: int = 0) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    mask = torch.ones(B, L, dtype=torch.bool)
    mask[0, 15:] = False
    return (torch.randn(B, F, generator=g), torch.randn(B, L, 2, generator=g), torch.randn(B, L, 6, generator=g),
            torch.randn(B, 24, generator=g), mask)  # fmt: skip


VARIANTS = [
    {}, {"backbone": "mlp"}, {"backbone": "lstm"}, {"actions": False}, {"q_seq": False}, {"fingerprint": False},
    {"q_stats": False}, {"q_components": "expert"}, {"q_components": "self"}, {"fingerprint": False, "q_stats": False},
]  # fmt: skip


@pytest.mark.parametrize("variant", VARIANTS, ids=lambda v: ",".join(f"{k}={x}" for k, x in v.items()) or "full")
def test_every_variant_gives_one_probability_per_scenario(variant: dict[str, object]) -> None:
    model = CapabilityModel(PredictorConfig(**variant)).eval()  # type: ignore[arg-type]
    f, a, q, u, mask = _batch()
    p = model.probability(f, a, q, u, mask)
    assert p.shape == (B,) and torch.all((p > 0) & (p < 1))
    a2 = a.clone()
    a2[0, 15:] = 1e3  # masked-out context states do not matter
    assert torch.allclose(model.probability(f, a2, q, u, mask)[0], p[0], atol=1e-5) or variant.get("actions") is False


def test_config_refuses_a_model_without_sequence_inputs() -> None:
    with pytest.raises(ValueError, match="action or the Q sequence"):
        PredictorConfig(actions=False, q_seq=False)


def test_it_learns_a_label_carried_by_the_fingerprint() -> None:
    torch.manual_seed(0)
    n = 256
    f = torch.randn(n, F)
    y = (f[:, 0] > 0).float()
    a, q, u = torch.randn(n, L, 2), torch.randn(n, L, 6), torch.randn(n, 24)
    model = CapabilityModel(PredictorConfig(dropout=0.0))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    for _ in range(80):
        opt.zero_grad()
        loss(model(f, a, q, u), y).backward()
        opt.step()
    acc = ((model(f, a, q, u) > 0).float() == y).float().mean().item()
    assert acc > 0.95


class _Policy:
    def __init__(self, shift: float) -> None:
        self.shift = shift

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.tanh(obs[:, :2] + self.shift).astype(np.float32)

    def q(self, obs: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        base = obs.sum(1) + actions.sum(1)
        return (base + self.shift).astype(np.float32), (base - self.shift).astype(np.float32)


def test_context_features_and_q_statistics() -> None:
    rng = np.random.default_rng(0)
    states = rng.normal(size=(3, L, 7)).astype(np.float32)
    mask = np.ones((3, L), bool)
    mask[2, 10:] = False
    feats = context_features(_Policy(0.0), [_Policy(1.0), _Policy(2.0)], states, mask)
    assert feats.actions.shape == (3, L, 2) and feats.q.shape == (3, L, 6) and feats.u.shape == (3, 24)
    np.testing.assert_allclose(feats.q[..., 2] - feats.q[..., 3], 2.0, rtol=1e-5)  # π_E1's twin critics
    real = feats.q[2, :10]
    np.testing.assert_allclose(feats.u[2], np.concatenate([real.mean(0), real.max(0), real.min(0), real.std(0)]),
                               rtol=1e-5, atol=1e-5)  # fmt: skip
    with pytest.raises(PredictorError, match="two expert"):
        context_features(_Policy(0.0), [_Policy(1.0)], states)
    with pytest.raises(PredictorError, match="at least one real state"):
        q_statistics(feats.q, np.zeros((3, L), bool))
