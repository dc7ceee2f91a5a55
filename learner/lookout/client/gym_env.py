"""A gymnasium single-env adapter over the workers, registered as ``lookout/<Preset>-v0``.

``gymnasium.make("lookout/PatternBase-v0")`` gives one environment of the ``pattern_base``
preset, stepped by a ``lookout-worker`` (found in the namespace, or started locally when none
answers), so rl-zoo3 and any other gymnasium tool can use the simulation. The spaces, the
dynamics, the reward and the episode end are the worker's (see :mod:`lookout.client.vec_env`); this
class only translates the VecEnv's auto-reset back into gymnasium's explicit ``reset``.

Seeding: ``reset(seed=s)`` starts episode 0 of the run seeded ``s``; each ``reset()`` after it
starts the next episode of that stream, so the same sequence of calls gives the same episodes.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from lookout.client.local_workers import open_vec_env
from lookout.client.sim_presets import PRESETS, gym_id


class LookoutEnv(gym.Env):
    """One lookout environment; ``env`` is the preset name, the keywords go to ``ZenohVecEnv``
    (``namespace``, ``connect``, ``zenoh_config``, ``env_overrides``, ``profile``, ...)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, env: str = "pattern_base", render_mode: str | None = None, *, local_workers: int = 1, **vec_env_kwargs: Any):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not supported; use 'rgb_array' or None")
        self.render_mode = render_mode
        vec_env_kwargs.setdefault("discover_timeout_s", 3.0)
        self._venv, self._workers = open_vec_env(1, local_workers=local_workers, env=env, **vec_env_kwargs)
        self.observation_space = self._venv.observation_space
        self.action_space = self._venv.action_space
        self._next_first_obs = None

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._venv.seed(seed)
        if options:
            self._venv.set_options(options)
        if seed is None and not options and self._next_first_obs is not None:
            obs, info = self._next_first_obs
        else:
            obs, info = self._first(self._venv.reset()), dict(self._venv.reset_infos[0])
        self._next_first_obs = None
        return obs, info

    def step(self, action):
        obs, rewards, dones, infos = self._venv.step(np.asarray(action, dtype=np.float32)[None])
        info = dict(infos[0])
        if not dones[0]:
            return self._first(obs), float(rewards[0]), False, False, info
        truncated = bool(info.pop("TimeLimit.truncated", False))
        self._next_first_obs = (self._first(obs), {})
        return info.pop("terminal_observation"), float(rewards[0]), not truncated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self._venv.get_images()[0]

    def close(self):
        if self._venv is not None:
            self._venv.close()
            self._venv = None
        if self._workers is not None:
            self._workers.stop()
            self._workers = None

    @staticmethod
    def _first(obs):
        if isinstance(obs, dict):
            return {k: v[0].copy() for k, v in obs.items()}
        return obs[0].copy()


def register_envs() -> None:
    """Registers ``lookout/<Preset>-v0`` for every preset (idempotent)."""
    for preset in PRESETS:
        env_id = gym_id(preset)
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point="lookout.client.gym_env:LookoutEnv", kwargs={"env": preset}, max_episode_steps=None)
