"""Tiny Gymnasium environments for the agents' tests (SB3's test habits: small known tasks)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


class ReachOrigin(gym.Env):
    """A point on a line: x' = clip(x + 0.5 a), reward -|x'|. From |x0| <= 1.5 the best policy
    is back at 0 within 3 steps; doing nothing scores 10 * -0.75 on average over 10 steps."""

    observation_space = gym.spaces.Box(-2.0, 2.0, (1,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1.5, 1.5, size=1).astype(np.float32)
        return self.x.copy(), {}

    def step(self, action):
        self.x = np.clip(self.x + 0.5 * np.asarray(action, np.float32), -2.0, 2.0).astype(np.float32)
        return self.x.copy(), -float(abs(self.x[0])), False, False, {}


class ConstantReward(gym.Env):
    """Reward 1 at every step from one of four states visited in turn; never terminates
    (``terminate_after=None``, the SB3 test_infinite_horizon env) or terminates after
    ``terminate_after`` steps."""

    observation_space = gym.spaces.Box(0.0, 1.0, (4,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, terminate_after: int | None = None):
        self.terminate_after = terminate_after

    def _obs(self):
        return np.eye(4, dtype=np.float32)[self.t % 4]

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        terminated = self.terminate_after is not None and self.t >= self.terminate_after
        return self._obs(), 1.0, terminated, False, {}


def time_limited(env: gym.Env, steps: int) -> gym.Env:
    return gym.wrappers.TimeLimit(env, max_episode_steps=steps)


def mean_return(policy, env: gym.Env, episodes: int = 20, seed: int = 1000) -> float:
    totals = []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        done, total = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(policy(obs))
            total += reward
            done = terminated or truncated
        totals.append(total)
    return float(np.mean(totals))
