"""Episode chunks -> flat transitions: s' continuity, termination only at the chunk end, action units."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from alignadv.rl.episodes import episodes_to_transitions, normalise_actions


@dataclass
class FakeEpisode:
    """The slice of RLlib's SingleAgentEpisode API the conversion uses."""

    observations: np.ndarray  # [n + 1, D]
    actions: np.ndarray  # [n, A]
    rewards: np.ndarray  # [n]
    is_terminated: bool

    def __len__(self) -> int:
        return len(self.actions)

    def get_observations(self) -> np.ndarray:
        return self.observations

    def get_actions(self) -> np.ndarray:
        return self.actions

    def get_rewards(self) -> np.ndarray:
        return self.rewards


def test_transitions_from_chunks() -> None:
    obs = np.arange(12, dtype=np.float32).reshape(6, 2)
    chunk_a = FakeEpisode(obs[:4], np.zeros((3, 1)), np.array([1.0, 2.0, 3.0]), is_terminated=False)
    chunk_b = FakeEpisode(obs[3:], np.ones((2, 1)), np.array([4.0, 5.0]), is_terminated=True)
    empty = FakeEpisode(obs[:1], np.zeros((0, 1)), np.zeros(0), is_terminated=False)
    rows = episodes_to_transitions([chunk_a, empty, chunk_b])
    assert rows["obs"].shape == (5, 2) and rows["actions"].shape == (5, 1)
    np.testing.assert_array_equal(rows["next_obs"][:-1], rows["obs"][1:])  # the chunks join up
    np.testing.assert_array_equal(rows["terminated"], [False, False, False, False, True])
    np.testing.assert_array_equal(rows["rewards"], [1, 2, 3, 4, 5])
    assert episodes_to_transitions([empty]) == {}


def test_env_unit_actions_are_normalised() -> None:
    low, high = np.array([-2.0, 0.0]), np.array([2.0, 10.0])
    a = np.array([[-2.0, 0.0], [0.0, 5.0], [2.0, 10.0]], np.float32)
    np.testing.assert_allclose(normalise_actions(a, low, high), [[-1, -1], [0, 0], [1, 1]])
    ep = FakeEpisode(np.zeros((4, 1)), a, np.zeros(3), is_terminated=False)
    rows = episodes_to_transitions([ep], env_unit_bounds=(low, high))
    np.testing.assert_allclose(rows["actions"], [[-1, -1], [0, 0], [1, 1]])
