"""The episode of thesis figure 5.4: one run's policy (its action mean, or sampled actions), in
one env for a few seconds of game time, rendered top-down by the worker.

The env is the run's own (preset, profile, overrides from ``run.json``) with a chosen seed. It
runs on the workers of a given namespace, or, by default, on one local ``lookout-worker``
started for it in a fresh namespace and stopped afterwards.
"""

from __future__ import annotations

import contextlib
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class EpisodeSettings:
    """How to record the episode, and where its workers are."""

    seed: int = 0
    """Seed of the env (the game)."""
    duration_s: float = 21.0
    """Game time to record, s."""
    frame_every_steps: int = 2
    """Keep a frame every this many env steps."""
    namespace: str | None = None
    """Workers' namespace (None: start a local worker in a fresh one)."""
    connect: list[str] = field(default_factory=list)
    """Zenoh endpoints of the workers."""
    zenoh_config: str | None = None
    """A Zenoh JSON5 config file."""
    learner_id: str | None = None
    """The episode env's learner id (None: a new random one)."""
    action_seed: int | None = None
    """Play actions sampled from the policy, torch's generator seeded with this (None: the mean)."""


@dataclass
class EpisodeFrames:
    """Rendered frames (H x W x 3 uint8) and the game time of each, s."""

    frames: list[np.ndarray]
    times_s: list[float]
    dt_s: float
    steps: int


@contextlib.contextmanager
def episode_env(run_args: dict, settings: EpisodeSettings) -> Iterator:
    """A one-env ``ZenohVecEnv`` configured like the run; closed (and its local worker
    stopped) on exit."""
    from lookout.client.local_workers import LocalWorkers, open_vec_env
    from lookout.client.vec_env import ZenohVecEnv

    env_kwargs = {
        "env": run_args["env"],
        "seed": settings.seed,
        "profile": run_args.get("profile", "default"),
        "env_overrides": run_args.get("env_overrides"),
        "learner_id": settings.learner_id,
    }
    if settings.namespace is None:
        workers = LocalWorkers(count=1, namespace=f"report-{uuid.uuid4().hex[:10]}").start()
        try:
            venv = ZenohVecEnv(1, namespace=workers.namespace, connect=workers.endpoints, multicast=False, **env_kwargs)
        except BaseException:
            workers.stop()
            raise
    else:
        venv, workers = open_vec_env(1, local_workers=1, namespace=settings.namespace, connect=settings.connect or None, zenoh_config=settings.zenoh_config, **env_kwargs)
    try:
        yield venv
    finally:
        venv.close()
        if workers is not None:
            workers.stop()


def record_episode(run_dir: Path, run_args: dict, settings: EpisodeSettings) -> EpisodeFrames:
    """Plays the run's ``model.zip`` from a reset for ``duration_s``: its action mean, or
    sampled actions with ``settings.action_seed``."""
    import torch
    from stable_baselines3 import PPO

    model = PPO.load(run_dir / "model.zip", device="cpu")
    if settings.action_seed is not None:
        torch.manual_seed(settings.action_seed)
    with episode_env(run_args, settings) as venv:
        dt_s = venv.env_spec.dt_s
        steps = max(1, round(settings.duration_s / dt_s))
        obs = venv.reset()
        frames, times_s = [venv.get_images()[0]], [0.0]
        for step in range(1, steps + 1):
            action, _ = model.predict(obs, deterministic=settings.action_seed is None)
            obs, _, _, _ = venv.step(action)
            if step % settings.frame_every_steps == 0:
                frames.append(venv.get_images()[0])
                times_s.append(step * dt_s)
    return EpisodeFrames(frames, times_s, dt_s, steps)


def evenly_spaced(count: int, available: int) -> list[int]:
    """``count`` indices spread evenly over ``range(available)``, first and last included."""
    return sorted({int(i) for i in np.linspace(0, available - 1, min(count, available)).round()})
