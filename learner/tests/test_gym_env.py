"""The gymnasium adapter: registered ids, gymnasium's and SB3's env checkers against a real
worker, and the preset list matching the worker's."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from lookout.client.gym_env import LookoutEnv, register_envs
from lookout.client.sim_presets import PRESETS, gym_id

pytestmark = pytest.mark.worker


@pytest.fixture
def env_kwargs(worker):
    w = worker()
    return dict(namespace=worker.namespace, connect=[w.endpoint], multicast=False, local_workers=0)


def test_preset_ids_are_registered_for_every_preset():
    register_envs()
    assert gym_id("position_demo_maps") == "lookout/PositionDemoMaps-v0"
    assert all(gym_id(p) in gym.registry for p in PRESETS)


def test_python_preset_list_matches_the_worker(env_kwargs):
    from lookout.client.transport import Transport, make_config

    config = make_config(None, env_kwargs["connect"], multicast=False)
    transport = Transport(env_kwargs["namespace"], "preset-check", config)
    try:
        infos = []
        for _ in range(40):
            infos = transport.worker_infos(1.0)
            if infos:
                break
    finally:
        transport.close()
    assert infos, "the worker answers its info query"
    assert sorted(PRESETS) == sorted(infos[0].presets)


def test_gymnasium_check_env_passes(env_kwargs):
    from gymnasium.utils.env_checker import check_env

    register_envs()
    env = gym.make("lookout/PatternBase-v0", **env_kwargs)
    try:
        check_env(env.unwrapped, skip_render_check=False)
    finally:
        env.close()


def test_sb3_check_env_passes(env_kwargs):
    from stable_baselines3.common.env_checker import check_env

    env = LookoutEnv("position_history", **env_kwargs)
    try:
        check_env(env, warn=True)
    finally:
        env.close()


def test_episode_end_returns_the_terminal_observation_then_the_next_episode(env_kwargs):
    env = LookoutEnv("pattern_base", env_overrides={"episode_steps": 5}, **env_kwargs)
    try:
        first, _ = env.reset(seed=3)
        for t in range(5):
            obs, reward, terminated, truncated, info = env.step(np.zeros(4, np.float32))
        assert (terminated, truncated) == (False, True)
        assert obs in env.observation_space
        nxt, _ = env.reset()
        again, _ = env.reset(seed=3)
        np.testing.assert_array_equal(again, first)
        assert not np.array_equal(nxt, first), "the episode after the first is another game"
    finally:
        env.close()


def test_render_returns_an_rgb_frame(env_kwargs):
    env = LookoutEnv("pattern_base", render_mode="rgb_array", **env_kwargs)
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    finally:
        env.close()


def run_python(code: str) -> str:
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-W", "error", "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


@pytest.mark.filterwarnings("error")
def test_import_lookout_registers_every_id_idempotently_without_torch():
    out = run_python(
        "import sys, gymnasium as gym\n"
        "assert not any(i.startswith('lookout/') for i in gym.registry)\n"
        "import lookout\n"
        "from lookout.client.gym_env import register_envs\n"
        "register_envs(); register_envs()\n"
        "ids = [i for i in gym.registry if i.startswith('lookout/')]\n"
        "print(len(ids), 'torch' in sys.modules, 'stable_baselines3' in sys.modules)\n"
    )
    assert out == f"{len(PRESETS)} False False"


def test_the_module_colon_id_form_makes_the_env_in_a_fresh_interpreter(env_kwargs):
    ns, connect = env_kwargs["namespace"], env_kwargs["connect"]
    out = run_python(
        "import gymnasium as gym\n"
        "assert 'lookout/PatternBase-v0' not in gym.registry\n"
        f"env = gym.make('lookout:lookout/PatternBase-v0', namespace={ns!r}, connect={connect!r}, multicast=False, local_workers=0)\n"
        "obs, _ = env.reset(seed=0)\n"
        "print(env.spec.id, obs.shape)\n"
        "env.close()\n"
    )
    assert out == "lookout/PatternBase-v0 (18,)"
