"""A flat, preallocated NumPy ring buffer of transitions with uniform sampling (TD3's replay memory).

Why not RLlib's `EpisodeReplayBuffer`: on this machine its `sample()` plus the learner connector
that turns sampled episodes into a train batch took ~80 of ~107 ms per SAC training step; one
fancy-indexing gather from flat arrays takes well under a millisecond. TD3 needs only uniform
1-step (s, a, r, s', d) samples, which is exactly what this stores. No Ray imports.

Storage (C = capacity, D = flat obs size, A = action size), allocated on the first `add`:
  obs, next_obs float32[C, D]; actions float32[C, A] (normalised, [-1, 1]); rewards float32[C];
  terminated bool[C] (true termination only; a time-limit truncation bootstraps).
`next_obs` is stored explicitly (2x obs memory) so that vector envs, truncations and episode
chunks need no bookkeeping. Checkpoint state = the filled rows, the write pointer, the size, the
number of transitions ever added and the sampler's RNG state (`state_dict` / `load_state_dict`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

FIELDS = ("obs", "actions", "rewards", "next_obs", "terminated")


class FlatReplayBuffer:
    """Ring buffer over `capacity` transitions; the oldest are overwritten first."""

    def __init__(self, capacity: int, seed: int | None = None) -> None:
        if capacity <= 0:
            raise ValueError(f"capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.ptr = 0
        """Row the next transition is written to."""
        self.size = 0
        """Rows holding data (≤ capacity)."""
        self.num_added = 0
        """Transitions added over the buffer's lifetime."""
        self.rng = np.random.default_rng(seed)
        self.data: dict[str, np.ndarray] = {}

    def __len__(self) -> int:
        return self.size

    def _allocate(self, obs_dim: int, act_dim: int) -> None:
        c = self.capacity
        self.data = {
            "obs": np.zeros((c, obs_dim), np.float32),
            "actions": np.zeros((c, act_dim), np.float32),
            "rewards": np.zeros((c,), np.float32),
            "next_obs": np.zeros((c, obs_dim), np.float32),
            "terminated": np.zeros((c,), bool),
        }

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
    ) -> None:
        """Append n transitions: obs/next_obs [n, D], actions [n, A], rewards [n], terminated [n]."""
        n = len(rewards)
        if n == 0:
            return
        obs, next_obs = np.reshape(obs, (n, -1)), np.reshape(next_obs, (n, -1))
        actions = np.reshape(actions, (n, -1))
        if not self.data:
            self._allocate(obs.shape[1], actions.shape[1])
        if n > self.capacity:  # only the newest `capacity` rows survive anyway
            obs, actions, rewards, next_obs, terminated = (
                x[-self.capacity :] for x in (obs, actions, rewards, next_obs, terminated)
            )
            self.num_added += n - self.capacity
            n = self.capacity
        rows = (self.ptr + np.arange(n)) % self.capacity
        for name, value in zip(FIELDS, (obs, actions, rewards, next_obs, terminated), strict=True):
            self.data[name][rows] = value
        self.ptr = int((self.ptr + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)
        self.num_added += n

    def sample(self, batch_size: int) -> dict[str, np.ndarray]:
        """`batch_size` transitions drawn uniformly with replacement from the filled rows."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = self.rng.integers(0, self.size, size=batch_size)
        return {name: arr[idx] for name, arr in self.data.items()}

    # --- checkpoint state ---------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly: filled rows, pointers, counters, RNG state."""
        filled = {name: arr[: self.size] for name, arr in self.data.items()}
        return {
            "capacity": self.capacity,
            "ptr": self.ptr,
            "size": self.size,
            "num_added": self.num_added,
            "rng": self.rng.bit_generator.state,
            "data": filled,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if int(state["capacity"]) != self.capacity:
            raise ValueError(f"checkpoint capacity {state['capacity']} != buffer capacity {self.capacity}")
        data = state["data"]
        self.data = {}
        if data and len(data["rewards"]):
            self._allocate(data["obs"].shape[1], data["actions"].shape[1])
            for name in FIELDS:
                self.data[name][: len(data[name])] = data[name]
        self.ptr, self.size, self.num_added = int(state["ptr"]), int(state["size"]), int(state["num_added"])
        self.rng.bit_generator.state = state["rng"]

    def save(self, path: str | Path) -> None:
        """Write the state to one uncompressed `.npz` (~size·(2D + A + 1)·4 bytes; `path` should end in .npz)."""
        state = self.state_dict()
        meta = {k: state[k] for k in ("capacity", "ptr", "size", "num_added")}
        arrays = {f"data_{k}": v for k, v in state["data"].items()}
        rng = np.frombuffer(json.dumps(state["rng"]).encode(), dtype=np.uint8)
        np.savez(Path(path), **arrays, meta=np.array([meta[k] for k in meta], np.int64), rng=rng)

    def load(self, path: str | Path) -> None:
        with np.load(Path(path), allow_pickle=False) as f:
            capacity, ptr, size, num_added = (int(x) for x in f["meta"])
            data = {k.removeprefix("data_"): f[k] for k in f.files if k.startswith("data_")}
            rng = json.loads(bytes(f["rng"]).decode())
        state = {"capacity": capacity, "ptr": ptr, "size": size, "num_added": num_added, "rng": rng, "data": data}
        self.load_state_dict(state)
