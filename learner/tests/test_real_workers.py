"""``ZenohVecEnv`` against real ``lookout-worker`` daemons: determinism across worker counts,
SIGKILL of a worker during PPO, reopened envs continuing their episode numbering, envs moving
to a worker that joins mid-run without changing the trajectories. Skipped until a built
``lookout-worker`` has its daemon mode."""

from __future__ import annotations

import numpy as np
import pytest

from lookout import ZenohVecEnv

from lookout_test_support import free_port, loopback_config

pytestmark = pytest.mark.worker

SHORT = {"episode_steps": 20}


def make(start, num_envs: int, **kwargs) -> ZenohVecEnv:
    kwargs.setdefault("env_overrides", SHORT)
    return ZenohVecEnv(num_envs, namespace=start.namespace, zenoh_config=loopback_config(start.endpoints), **kwargs)


def rollout(env: ZenohVecEnv, steps: int, before_step=lambda t: None) -> list[np.ndarray]:
    """Reset, ``steps`` seeded random steps and the terminal observations; ``before_step(t)``
    runs before step ``t + 1``."""
    rng = np.random.default_rng(7)
    out = [env.reset()]
    for t in range(steps):
        before_step(t)
        obs, rewards, dones, infos = env.step(rng.uniform(-1, 1, (env.num_envs, *env.action_space.shape)))
        terminal = [info["terminal_observation"] for info in infos if "terminal_observation" in info]
        out += [obs, rewards, dones, *terminal]
    return out


def test_same_seed_same_trajectories_on_one_or_two_workers(worker) -> None:
    first = worker(capacity=8)
    env = make(worker, 8, seed=11)
    assert len(env.placement()) == 1
    one = rollout(env, 45)
    env.close()
    first.stop()
    worker.endpoints.clear()
    worker(capacity=4)
    worker(capacity=4)
    env = make(worker, 8, seed=11)
    assert len(env.placement()) == 2
    two = rollout(env, 45)
    env.close()
    assert len(one) == len(two)
    for a, b in zip(one, two, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_killed_worker_costs_truncated_episodes_and_they_continue(worker) -> None:
    worker(capacity=8)
    victim = worker(capacity=4)
    env = make(worker, 8, seed=1)
    try:
        hosted = dict(env.placement())
        assert victim.worker_id in hosted, env.placement()
        lost = hosted[victim.worker_id]
        env.reset()
        for _ in range(5):
            last, _, _, _ = env.step(np.zeros((8, *env.action_space.shape)))
        episodes_before = env.get_attr("episode_index", indices=lost)
        victim.kill()
        obs, rewards, dones, infos = env.step(np.zeros((8, *env.action_space.shape)))
        for i in lost:
            assert dones[i] and infos[i]["lookout.worker_lost"] is True and infos[i]["TimeLimit.truncated"]
            np.testing.assert_array_equal(infos[i]["terminal_observation"], last[i])
        assert not dones[[i for i in range(8) if i not in lost]].any()
        assert env.get_attr("episode_index", indices=lost) == [e + 1 for e in episodes_before]
    finally:
        env.close()


def test_ppo_finishes_when_a_worker_is_killed_during_learn(worker) -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    worker(capacity=8)
    victim = worker(capacity=4)
    env = make(worker, 8, seed=2)

    class KillAndCount(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.lost = 0

        def _on_step(self) -> bool:
            if self.num_timesteps == 8 * 10:
                victim.kill()
            self.lost += sum(1 for info in self.locals["infos"] if info.get("lookout.worker_lost"))
            return True

    counter = KillAndCount()
    try:
        model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
        model.learn(8 * 32 * 2, callback=counter)
        assert model.num_timesteps >= 8 * 32 * 2
        assert counter.lost >= 1
        assert len(model.ep_info_buffer) > 0
    finally:
        env.close()


def test_a_worker_joining_mid_run_gets_envs_at_the_boundary_and_nothing_changes(worker) -> None:
    import time

    first = worker(capacity=8)
    env = make(worker, 8, seed=11, rebalance=False)
    expected = rollout(env, 45)
    env.close()
    learner_endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = loopback_config(worker.endpoints)
    config["listen"] = {"endpoints": [learner_endpoint]}
    env = ZenohVecEnv(8, namespace=worker.namespace, zenoh_config=config, seed=11, env_overrides=SHORT)
    seen: list[list] = []

    def join(t: int) -> None:
        if t == 5:
            joiner = worker(capacity=8, connect=[learner_endpoint])
            deadline = time.monotonic() + 10
            while joiner.worker_id not in env.transport.alive():
                assert time.monotonic() < deadline, "the learner never saw the joining worker"
                time.sleep(0.02)
        seen.append(sorted(env.placement()))

    try:
        got = rollout(env, 45, join)
        assert seen[19] == [(first.worker_id, list(range(8)))]  # after step 19
        assert seen[20] == [(first.worker_id, [0, 1, 2, 3]), ("w1", [4, 5, 6, 7])]  # after the boundary
        assert env.moved_envs == 4
    finally:
        env.close()
    assert len(got) == len(expected)
    for a, b in zip(expected, got, strict=True):
        np.testing.assert_array_equal(a, b)
