"""A compact plain-PyTorch TD3 (CleanRL style, one file): the reference the RLlib TD3 is checked against.

Follows CleanRL's `td3_continuous_action.py` (Fujimoto et al. 2018) with CAT's hyperparameters
(see `alignadv/rl/config.py`): actor and twin critics 2x256, Adam 3e-4, γ 0.99, τ 0.005, target
noise 0.2 clipped at 0.5, policy delay 2, exploration noise 0.1, batch 256. It shares no code
with `alignadv.rl` on purpose. Differences from CleanRL: one plain gymnasium env (no vector
wrapper), truncation bootstraps (only `terminated` ends the target), and `train_every` (default 1
= CleanRL: one update per env step; k = k env steps, then k updates).

    python -m benchmarks.td3_reference --env-id Pendulum-v1 --total-timesteps 30000 --learning-starts 1000
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


@dataclass
class Args:
    env_id: str = "Pendulum-v1"
    seed: int = 0
    total_timesteps: int = 30_000
    learning_rate: float = 3e-4
    buffer_size: int = 1_000_000
    gamma: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    policy_noise: float = 0.2
    exploration_noise: float = 0.1
    learning_starts: int = 10_000
    policy_frequency: int = 2
    noise_clip: float = 0.5
    train_every: int = 1
    eval_every: int = 2_000
    eval_episodes: int = 10


class QNetwork(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int) -> None:
        super().__init__()
        self.fc1, self.fc2, self.fc3 = nn.Linear(obs_dim + act_dim, 256), nn.Linear(256, 256), nn.Linear(256, 1)

    def forward(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.fc1(torch.cat([x, a], 1)))
        return self.fc3(F.relu(self.fc2(x))).squeeze(-1)


class Actor(nn.Module):
    def __init__(self, obs_dim: int, space: gym.spaces.Box) -> None:
        super().__init__()
        self.fc1, self.fc2 = nn.Linear(obs_dim, 256), nn.Linear(256, 256)
        self.fc_mu = nn.Linear(256, int(np.prod(space.shape)))
        self.register_buffer("scale", torch.tensor((space.high - space.low) / 2.0, dtype=torch.float32))
        self.register_buffer("bias", torch.tensor((space.high + space.low) / 2.0, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.fc2(F.relu(self.fc1(x))))
        return torch.tanh(self.fc_mu(x)) * self.scale + self.bias


class ReplayBuffer:
    def __init__(self, size: int, obs_dim: int, act_dim: int, seed: int) -> None:
        self.obs, self.next_obs = np.zeros((size, obs_dim), np.float32), np.zeros((size, obs_dim), np.float32)
        self.actions, self.rewards = np.zeros((size, act_dim), np.float32), np.zeros(size, np.float32)
        self.dones = np.zeros(size, np.float32)
        self.size, self.ptr, self.capacity = 0, 0, size
        self.rng = np.random.default_rng(seed)

    def add(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray, reward: float, done: bool) -> None:
        i = self.ptr
        self.obs[i], self.next_obs[i], self.actions[i] = obs, next_obs, action
        self.rewards[i], self.dones[i] = reward, done
        self.ptr, self.size = (i + 1) % self.capacity, min(self.size + 1, self.capacity)

    def sample(self, n: int) -> tuple[torch.Tensor, ...]:
        idx = self.rng.integers(0, self.size, n)
        arrays = (self.obs, self.actions, self.rewards, self.next_obs, self.dones)
        return tuple(torch.from_numpy(a[idx]) for a in arrays)


def evaluate(policy: Callable[[np.ndarray], np.ndarray], env_id: str, episodes: int, seed: int) -> float:
    """Mean undiscounted return of a deterministic policy (obs[1, D] -> env-unit action[1, A])."""
    env, returns = gym.make(env_id), []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + 10_000 + i)
        done, total = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs[None].astype(np.float32))[0])
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


def train(args: Args, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Train; returns the eval curve, the final eval return and the training throughput."""
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    env = gym.make(args.env_id)
    env.action_space.seed(args.seed)
    obs_dim, act_dim = int(np.prod(env.observation_space.shape)), int(np.prod(env.action_space.shape))
    low, high = env.action_space.low, env.action_space.high
    actor, qf1, qf2 = Actor(obs_dim, env.action_space), QNetwork(obs_dim, act_dim), QNetwork(obs_dim, act_dim)
    target_actor, qf1_target, qf2_target = copy.deepcopy(actor), copy.deepcopy(qf1), copy.deepcopy(qf2)
    q_optimizer = torch.optim.Adam(list(qf1.parameters()) + list(qf2.parameters()), lr=args.learning_rate)
    actor_optimizer = torch.optim.Adam(actor.parameters(), lr=args.learning_rate)
    rb = ReplayBuffer(args.buffer_size, obs_dim, act_dim, args.seed)

    def policy(o: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return actor(torch.from_numpy(o)).numpy()

    def update(step: int) -> None:
        obs_b, act_b, rew_b, next_b, done_b = rb.sample(args.batch_size)
        with torch.no_grad():
            clipped_noise = (torch.randn_like(act_b) * args.policy_noise).clamp(-args.noise_clip, args.noise_clip)
            next_actions = (target_actor(next_b) + clipped_noise * target_actor.scale).clamp(
                target_actor.bias - target_actor.scale, target_actor.bias + target_actor.scale
            )
            min_next_q = torch.min(qf1_target(next_b, next_actions), qf2_target(next_b, next_actions))
            next_q = rew_b + (1 - done_b) * args.gamma * min_next_q
        qf_loss = F.mse_loss(qf1(obs_b, act_b), next_q) + F.mse_loss(qf2(obs_b, act_b), next_q)
        q_optimizer.zero_grad()
        qf_loss.backward()
        q_optimizer.step()
        if step % args.policy_frequency == 0:
            actor_loss = -qf1(obs_b, actor(obs_b)).mean()
            actor_optimizer.zero_grad()
            actor_loss.backward()
            actor_optimizer.step()
            with torch.no_grad():
                for net, target in ((actor, target_actor), (qf1, qf1_target), (qf2, qf2_target)):
                    for p, tp in zip(net.parameters(), target.parameters(), strict=True):
                        tp.lerp_(p, args.tau)

    curve: list[tuple[int, float]] = []
    num_updates, eval_time = 0, 0.0
    obs, _ = env.reset(seed=args.seed)
    started = time.perf_counter()
    for global_step in range(1, args.total_timesteps + 1):
        if global_step <= args.learning_starts:
            action = env.action_space.sample()
        else:
            mean = policy(obs[None].astype(np.float32))[0]
            action = (mean + rng.normal(0, (high - low) / 2.0 * args.exploration_noise)).clip(low, high)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        rb.add(obs, next_obs, action, float(reward), bool(terminated))
        obs = env.reset()[0] if terminated or truncated else next_obs
        if global_step > args.learning_starts and global_step % args.train_every == 0:
            for _ in range(args.train_every):
                num_updates += 1
                update(num_updates)
        if global_step % args.eval_every == 0 or global_step == args.total_timesteps:
            t = time.perf_counter()
            curve.append((global_step, evaluate(policy, args.env_id, args.eval_episodes, args.seed)))
            eval_time += time.perf_counter() - t
            log(f"seed={args.seed} step={global_step} eval_return={curve[-1][1]:.1f}")
    train_s = time.perf_counter() - started - eval_time
    env.close()
    return {
        "curve": curve,
        "final_return": curve[-1][1],
        "env_steps": args.total_timesteps,
        "num_updates": num_updates,
        "train_s": train_s,
        "env_steps_per_s": args.total_timesteps / train_s,
        "updates_per_s": num_updates / train_s,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    for f in dataclasses.fields(Args):
        parser.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default)
    torch.set_num_threads(1)
    result = train(Args(**vars(parser.parse_args(argv))))
    print({k: v for k, v in result.items() if k != "curve"})


if __name__ == "__main__":
    main()
