"""SB3's VecEnv wrappers on ``ZenohVecEnv`` against a real worker: ``VecMonitor`` (with a
results file), ``VecNormalize`` (save/load), ``VecFrameStack``, ``VecCheckNan``,
``VecTransposeImage`` on a ``_maps`` preset and ``VecVideoRecorder`` with the frames the worker
renders; and ``spec`` in gymnasium's meaning, which is what ``VecMonitor`` reads."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import (
    VecCheckNan,
    VecFrameStack,
    VecMonitor,
    VecNormalize,
    VecTransposeImage,
    VecVideoRecorder,
)

from lookout.client.vec_env import ZenohVecEnv
from lookout import wire

pytestmark = pytest.mark.worker

#: Short episodes: a few end within each test.
SHORT = {"episode_steps": 30}


@pytest.fixture
def open_env(worker):
    w = worker(capacity=8)
    opened: list[ZenohVecEnv] = []

    def make(n: int = 2, env: str = "pattern_base", **kw) -> ZenohVecEnv:
        venv = ZenohVecEnv(n, env, seed=0, namespace=worker.namespace, connect=[w.endpoint], multicast=False, env_overrides=SHORT, **kw)
        opened.append(venv)
        return venv

    yield make
    for venv in opened:
        venv.close()


def random_steps(venv, steps: int) -> list[dict]:
    venv.reset()
    infos = []
    for _ in range(steps):
        actions = np.stack([venv.action_space.sample() for _ in range(venv.num_envs)])
        infos += [i for i in venv.step(actions)[3] if "episode" in i]
    return infos


def test_spec_is_gymnasiums_and_env_spec_the_workers(open_env) -> None:
    venv = open_env()
    assert isinstance(venv.spec, gym.envs.registration.EnvSpec)
    assert venv.spec.id == "lookout/PatternBase-v0"
    assert isinstance(venv.env_spec, wire.EnvSpec) and venv.env_spec.obs_dim == 18
    assert venv.metadata["render_fps"] == round(1 / venv.env_spec.dt_s)


def test_vec_monitor_writes_a_results_file(open_env, tmp_path: Path) -> None:
    monitored = VecMonitor(open_env(), filename=str(tmp_path / "run"))
    episodes = random_steps(monitored, 65)
    monitored.close()
    lines = (tmp_path / "run.monitor.csv").read_text().splitlines()
    assert json.loads(lines[0][1:])["env_id"] == "lookout/PatternBase-v0"
    rows = list(csv.DictReader(lines[1:]))
    assert len(rows) == len(episodes) == 4 and all(int(r["l"]) == 30 for r in rows)
    assert [float(r["r"]) for r in rows] == pytest.approx([e["episode"]["r"] for e in episodes], abs=1e-4)


def test_vec_normalize_trains_saves_and_loads(open_env, tmp_path: Path) -> None:
    normalized = VecNormalize(open_env(), gamma=0.99)
    model = PPO("MlpPolicy", normalized, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    normalized.save(str(tmp_path / "vecnormalize.pkl"))
    assert normalized.obs_rms.count > 100
    loaded = VecNormalize.load(str(tmp_path / "vecnormalize.pkl"), open_env())
    np.testing.assert_array_equal(loaded.obs_rms.mean, normalized.obs_rms.mean)
    loaded.training, loaded.norm_reward = False, False
    obs = loaded.reset()
    assert obs.shape == (2, 18) and np.all(np.abs(obs) <= loaded.clip_obs)
    np.testing.assert_allclose(loaded.get_original_obs(), np.clip(loaded.get_original_obs(), 0, 1))


def test_vec_frame_stack_and_vec_check_nan(open_env) -> None:
    stacked = VecCheckNan(VecFrameStack(open_env(), n_stack=4), raise_exception=True)
    assert stacked.observation_space.shape == (72,)
    obs = stacked.reset()
    assert obs.shape == (2, 72) and np.all(obs[:, :54] == 0)
    random_steps(stacked, 35)  # across an auto-reset: terminal observations are stacked too
    model = PPO("MlpPolicy", stacked, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    with pytest.raises(ValueError, match="found nan in actions"):
        stacked.step(np.full((2, 4), np.nan, np.float32))


def test_vec_transpose_image_on_a_maps_preset(open_env) -> None:
    """The map is channel-first already (C x rows x cols, as torch wants it): SB3 and rl-zoo3
    see an image space and do not wrap it; VecTransposeImage passes it through as SB3 applies it
    (``skip``) and refuses a second transpose by name; a CNN policy trains on the Dict."""
    from stable_baselines3.common.preprocessing import is_image_space, is_image_space_channels_first

    venv = open_env(env="pattern_base_maps")
    map_space = venv.observation_space["map"]
    assert is_image_space(map_space) and is_image_space_channels_first(map_space)
    with pytest.raises(AssertionError, match="channel last"):
        VecTransposeImage(venv)
    wrapped = VecTransposeImage(venv, skip=True)
    obs = wrapped.reset()
    assert obs["map"].shape == (2, *map_space.shape) and obs["map"].dtype == np.uint8
    model = PPO("MultiInputPolicy", wrapped, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    assert type(model.policy.features_extractor.extractors["map"]).__name__ == "NatureCNN"
    model.learn(32)


def test_vec_video_recorder_writes_the_rendered_frames(open_env, tmp_path: Path) -> None:
    pytest.importorskip("moviepy")
    venv = open_env(render_px_per_m=10)
    frame = venv.get_images()[0]
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 0
    recorder = VecVideoRecorder(venv, str(tmp_path), record_video_trigger=lambda step: step == 0, video_length=12, name_prefix="lookout")
    recorder.reset()
    for _ in range(14):
        recorder.step(np.zeros((2, 4), np.float32))
    recorder.close()
    videos = list(tmp_path.glob("lookout*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
