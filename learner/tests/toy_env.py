"""A tiny deterministic env shared by the fake worker and the DummyVecEnv reference.

Its observation is a pure function of (run seed, env index, episode, step), so a test can
tell from an observation alone which episode of which env's stream it belongs to, whichever
process or worker produced it:

| Idx | Field                                         | Min | Max |
|-----|-----------------------------------------------|-----|-----|
| 0   | env index / 1000                              | 0   | 1   |
| 1   | episode number / 1000                         | 0   | 1   |
| 2   | step in episode / episode_steps               | 0   | 1   |
| 3   | ((seed*31 + index*17 + episode*7 + step*3) mod 101) / 101 | 0 | 1 |

Reward: ``action[0] + 0.5``. Truncation after ``episode_steps`` steps; never terminates.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

OBS_DIM = 4
ACTION_DIM = 2
EPISODE_STEPS = 5


def toy_obs(seed: int, index: int, episode: int, step: int, episode_steps: int = EPISODE_STEPS) -> np.ndarray:
    mix = (seed * 31 + index * 17 + episode * 7 + step * 3) % 101
    return np.array([index / 1000, episode / 1000, step / episode_steps, mix / 101], np.float32)


def toy_map(index: int, episode: int, step: int, shape: tuple[int, int, int]) -> np.ndarray:
    return np.full(shape, (index + episode * 3 + step * 5) % 256, np.uint8)


def toy_reward(action: np.ndarray) -> float:
    return float(action[0]) + 0.5


class ToyEnv(gym.Env):
    """Single-env version (gymnasium API) of the toy dynamics; ``index`` fixes its stream."""

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, index: int = 0, seed: int = 0, episode_steps: int = EPISODE_STEPS) -> None:
        self.index = index
        self.run_seed = seed
        self.episode_steps = episode_steps
        self.episode = -1
        self.step_count = 0
        self.render_mode = "rgb_array"
        self.observation_space = spaces.Box(0.0, 1.0, (OBS_DIM,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.run_seed = seed
            self.episode = 0
        else:
            self.episode += 1
        self.step_count = 0
        return toy_obs(self.run_seed, self.index, self.episode, 0, self.episode_steps), {}

    def step(self, action):
        self.step_count += 1
        obs = toy_obs(self.run_seed, self.index, self.episode, self.step_count, self.episode_steps)
        truncated = self.step_count >= self.episode_steps
        return obs, toy_reward(np.asarray(action)), False, truncated, {}

    def render(self):
        return np.zeros((2, 4, 3), np.uint8)
