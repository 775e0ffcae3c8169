"""TD3 math as plain torch: network shapes, clipped double-Q target, smoothing, Polyak update."""

from __future__ import annotations

import copy

import torch

from alignadv.rl.networks import (
    DeterministicActor,
    QNetwork,
    clipped_double_q_target,
    exploration_actions,
    polyak_update,
    smoothed_target_actions,
)


def test_shapes_and_action_bounds() -> None:
    actor, q = DeterministicActor(7, 2, [16, 16]), QNetwork(7, 2, [16, 16])
    obs = torch.randn(5, 7) * 100.0
    a = actor(obs)
    assert a.shape == (5, 2) and a.abs().max() <= 1.0
    assert q(obs, a).shape == (5,)
    assert [m.out_features for m in actor.net if isinstance(m, torch.nn.Linear)] == [16, 16, 2]


def test_clipped_double_q_target_by_hand() -> None:
    r = torch.tensor([1.0, -2.0, 0.5])
    d = torch.tensor([False, True, False])
    q1 = torch.tensor([10.0, 3.0, -1.0])
    q2 = torch.tensor([8.0, 5.0, -4.0])
    y = clipped_double_q_target(r, d, q1, q2, gamma=0.9)
    # y = r + γ (1 - d) min(q1, q2): 1 + 0.9*8, -2 (terminal), 0.5 + 0.9*(-4)
    torch.testing.assert_close(y, torch.tensor([8.2, -2.0, -3.1]))


def test_smoothing_noise_is_clipped_and_actions_stay_in_bounds() -> None:
    torch.manual_seed(0)
    base = torch.zeros(10_000, 2)
    a = smoothed_target_actions(base, sigma=10.0, clip=0.5)
    assert a.abs().max() <= 0.5 + 1e-6
    assert (a.abs() > 0.49).float().mean() > 0.9  # σ ≫ c: almost every sample sits at the clip
    edge = smoothed_target_actions(torch.full((1000, 2), 0.9), sigma=0.2, clip=0.5)
    assert edge.max() <= 1.0
    explore = exploration_actions(torch.full((1000, 2), -0.95), sigma=0.1)
    assert explore.min() >= -1.0 and 0.05 < explore.std() < 0.1


def test_polyak_update_math() -> None:
    main, target = QNetwork(3, 1, [4]), QNetwork(3, 1, [4])
    old_target = copy.deepcopy(target)
    polyak_update(main, target, tau=0.25)
    for p, t, t0 in zip(main.parameters(), target.parameters(), old_target.parameters(), strict=True):
        torch.testing.assert_close(t, 0.25 * p + 0.75 * t0)
    polyak_update(main, target, tau=1.0)
    for p, t in zip(main.parameters(), target.parameters(), strict=True):
        torch.testing.assert_close(t, p)
