"""The SB3 VecEnv contract, parametrised over implementations (as SB3's tests/test_vec_envs.py
is): a ``DummyVecEnv`` of the toy env (the reference behaviour), ``ZenohVecEnv`` over fake
workers, and ``ZenohVecEnv`` over real ``lookout-worker`` daemons (skipped until a built
binary has a daemon mode)."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize

from lookout import ZenohVecEnv

from lookout_test_support import loopback_config
from toy_env import ToyEnv

EPISODE_STEPS = 5
N_ENVS = 3
VEC_ENV_CLASSES = ["dummy-toy", "zenoh-fake", pytest.param("zenoh-real", marks=pytest.mark.worker)]


@pytest.fixture(params=VEC_ENV_CLASSES)
def make_vec_env(request) -> Iterator[Callable[..., VecEnv]]:
    """``make(n, seed=0, maps=False)``: a vector of ``n`` envs whose episodes last
    ``EPISODE_STEPS`` steps, of the parametrised implementation."""
    kind = request.param
    made: list[VecEnv] = []

    def make(n: int = N_ENVS, seed: int = 0, maps: bool = False) -> VecEnv:
        if kind == "dummy-toy":
            if maps:
                pytest.skip("the toy env has no map observation")
            venv: VecEnv = DummyVecEnv([lambda i=i: Monitor(ToyEnv(i)) for i in range(n)])
            venv.seed(seed)
        elif kind == "zenoh-fake":
            fakes = request.getfixturevalue("fake_workers")
            fakes(capacity=n, map_shape=(2, 3, 4) if maps else None)
            venv = ZenohVecEnv(n, seed=seed, namespace=fakes.namespace, zenoh_config=loopback_config(fakes.endpoints))
        else:
            start = request.getfixturevalue("worker")
            start(capacity=max(n, 8))
            venv = ZenohVecEnv(
                n,
                "pattern_base_maps" if maps else "pattern_base",
                seed=seed,
                namespace=start.namespace,
                zenoh_config=loopback_config(start.endpoints),
                env_overrides={"episode_steps": EPISODE_STEPS},
            )
        made.append(venv)
        return venv

    yield make
    for venv in made:
        venv.close()


def sample_actions(venv: VecEnv, rng: np.random.Generator) -> np.ndarray:
    low, high = venv.action_space.low, venv.action_space.high
    return rng.uniform(low, high, (venv.num_envs, *venv.action_space.shape)).astype(np.float32)


def rows(obs, i: int):
    return {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]


def test_reset_and_step_follow_the_spaces(make_vec_env) -> None:
    venv = make_vec_env()
    obs = venv.reset()
    assert len(venv.reset_infos) == N_ENVS and all(isinstance(i, dict) for i in venv.reset_infos)
    for i in range(N_ENVS):
        assert venv.observation_space.contains(rows(obs, i))
    obs, rewards, dones, infos = venv.step(sample_actions(venv, np.random.default_rng(0)))
    assert rewards.shape == (N_ENVS,) and rewards.dtype == np.float32
    assert dones.shape == (N_ENVS,) and dones.dtype == bool
    assert len(infos) == N_ENVS and all("TimeLimit.truncated" in info for info in infos)
    for i in range(N_ENVS):
        assert venv.observation_space.contains(rows(obs, i))


def test_terminal_observation_and_episode_on_the_time_limit(make_vec_env) -> None:
    venv = make_vec_env()
    venv.reset()
    rng = np.random.default_rng(1)
    for step in range(1, EPISODE_STEPS + 1):
        obs, _, dones, infos = venv.step(sample_actions(venv, rng))
        assert dones.all() == (step == EPISODE_STEPS) and dones.any() == dones.all()
        for i, info in enumerate(infos):
            if not dones[i]:
                assert "terminal_observation" not in info and "episode" not in info
                continue
            assert venv.observation_space.contains(info["terminal_observation"])
            assert info["TimeLimit.truncated"] is True
            assert info["episode"]["l"] == EPISODE_STEPS
            assert np.isfinite(info["episode"]["r"])
            assert venv.observation_space.contains(rows(obs, i))


def run(venv: VecEnv, seed: int, steps: int = EPISODE_STEPS + 2) -> list:
    venv.seed(seed)
    out = [venv.reset()]
    rng = np.random.default_rng(42)
    for _ in range(steps):
        obs, rewards, dones, _ = venv.step(sample_actions(venv, rng))
        out += [obs, rewards, dones]
    return out


def test_the_same_seed_gives_the_same_trajectories(make_vec_env) -> None:
    venv = make_vec_env()
    first, again = run(venv, 3), run(venv, 3)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(a, b)
    other = run(venv, 4, steps=0)
    assert not np.array_equal(other[0], first[0])


def test_set_attr_and_get_attr(make_vec_env) -> None:
    venv = make_vec_env()
    venv.reset()
    for i in range(N_ENVS):
        assert venv.set_attr("current_step", i, indices=i) is None
    assert venv.get_attr("current_step") == list(range(N_ENVS))
    venv.set_attr("current_step", 12, indices=[0, -1])
    assert venv.get_attr("current_step") == [12, 1, 12]
    assert venv.get_attr("current_step", indices=[-1]) == [12]
    assert venv.has_attr("current_step")
    assert venv.get_attr("render_mode") == ["rgb_array"] * N_ENVS


def test_render_gives_one_tiled_rgb_image(make_vec_env) -> None:
    venv = make_vec_env()
    venv.reset()
    image = venv.render()
    assert isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[2] == 3
    with pytest.warns(UserWarning):
        venv.render(mode="something_else")


def test_close_twice(make_vec_env) -> None:
    venv = make_vec_env()
    venv.reset()
    venv.close()
    venv.close()


def test_dict_observation_spaces(make_vec_env) -> None:
    venv = make_vec_env(maps=True)
    assert isinstance(venv.observation_space, spaces.Dict)
    assert venv.observation_space["map"].dtype == np.uint8
    obs = venv.reset()
    assert obs["map"].shape == (N_ENVS, *venv.observation_space["map"].shape)
    for _ in range(EPISODE_STEPS):
        obs, _, dones, infos = venv.step(sample_actions(venv, np.random.default_rng(0)))
    assert dones.all()
    assert venv.observation_space.contains(infos[0]["terminal_observation"])


def test_ppo_learns_through_vec_normalize(make_vec_env) -> None:
    from stable_baselines3 import PPO

    venv = VecNormalize(make_vec_env(n=2))
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, n_epochs=1, seed=0, device="cpu")
    model.learn(32)
    assert len(model.ep_info_buffer) >= 2
    assert all(ep["l"] == EPISODE_STEPS for ep in model.ep_info_buffer)
