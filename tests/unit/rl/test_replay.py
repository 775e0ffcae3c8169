"""FlatReplayBuffer: ring wraparound keeps the newest rows, uniform sampling, exact checkpoint round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from alignadv.rl.replay import FlatReplayBuffer


def _rows(start: int, n: int, obs_dim: int = 3) -> dict[str, np.ndarray]:
    ids = np.arange(start, start + n, dtype=np.float32)
    return {
        "obs": np.repeat(ids[:, None], obs_dim, 1),
        "actions": np.stack([ids, -ids], 1) / 1000.0,
        "rewards": ids,
        "next_obs": np.repeat(ids[:, None] + 0.5, obs_dim, 1),
        "terminated": (ids % 7 == 0),
    }


def test_wraparound_keeps_the_newest_capacity_rows() -> None:
    buf = FlatReplayBuffer(10, seed=0)
    buf.add(**_rows(0, 7))
    buf.add(**_rows(7, 6))  # 13 rows into 10 slots: rows 0..2 are overwritten
    assert (len(buf), buf.ptr, buf.num_added) == (10, 3, 13)
    assert sorted(buf.data["rewards"].tolist()) == list(range(3, 13))
    assert buf.data["rewards"][:3].tolist() == [10, 11, 12]
    buf.add(**_rows(13, 25))  # more than the capacity in one call
    assert sorted(buf.data["rewards"].tolist()) == list(range(28, 38)) and buf.num_added == 38


def test_sample_draws_consistent_rows_from_filled_part_only() -> None:
    buf = FlatReplayBuffer(100, seed=1)
    buf.add(**_rows(0, 20))
    s = buf.sample(5000)
    assert s["obs"].shape == (5000, 3) and s["actions"].shape == (5000, 2) and s["terminated"].dtype == bool
    assert set(np.unique(s["rewards"]).tolist()) == set(range(20))  # uniform over the 20 filled rows
    np.testing.assert_array_equal(s["obs"][:, 0], s["rewards"])  # fields of one row stay together
    np.testing.assert_array_equal(s["next_obs"][:, 0], s["rewards"] + 0.5)
    with pytest.raises(ValueError):
        FlatReplayBuffer(4).sample(1)


def test_checkpoint_round_trip_continues_identically(tmp_path: Path) -> None:
    buf = FlatReplayBuffer(10, seed=2)
    buf.add(**_rows(0, 13))
    buf.sample(7)
    buf.save(tmp_path / "rb.npz")
    restored = FlatReplayBuffer(10, seed=999)
    restored.load(tmp_path / "rb.npz")
    assert (restored.ptr, restored.size, restored.num_added) == (buf.ptr, buf.size, buf.num_added)
    for name in buf.data:
        np.testing.assert_array_equal(restored.data[name], buf.data[name])
    a, b = buf.sample(64), restored.sample(64)  # same RNG state -> same draws
    np.testing.assert_array_equal(a["rewards"], b["rewards"])
    restored.add(**_rows(13, 2))
    buf.add(**_rows(13, 2))
    np.testing.assert_array_equal(restored.data["rewards"], buf.data["rewards"])
    with pytest.raises(ValueError):
        FlatReplayBuffer(11).load(tmp_path / "rb.npz")


def test_partial_buffer_round_trip_and_empty_state(tmp_path: Path) -> None:
    buf = FlatReplayBuffer(1000, seed=3)
    buf.add(**_rows(0, 5))
    buf.save(tmp_path / "rb.npz")
    restored = FlatReplayBuffer(1000)
    restored.load(tmp_path / "rb.npz")
    assert len(restored) == 5 and restored.data["obs"].shape == (1000, 3)
    empty = FlatReplayBuffer(4)
    empty.load_state_dict(FlatReplayBuffer(4).state_dict())
    assert len(empty) == 0
