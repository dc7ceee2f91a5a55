"""``ZenohVecEnv`` over real Zenoh against in-process Python fake workers: placement, the
auto-reset infos, seeding, worker loss and timeouts, capacity waits and the named errors."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest

from lookout import (
    CapacityShort,
    LookoutError,
    NoWorkersFound,
    ProtocolVersionMismatch,
    StepRefused,
    ZenohVecEnv,
)
from lookout import wire
from lookout.wire import keyexpr

from lookout_test_support import free_port, loopback_config, unique_namespace
from toy_env import EPISODE_STEPS, toy_map, toy_obs

def make_env(fakes, num_envs: int, **kwargs) -> ZenohVecEnv:
    kwargs.setdefault("seed", 3)
    kwargs.setdefault("discover_timeout_s", 5.0)
    kwargs.setdefault("capacity_wait_s", 5.0)
    return ZenohVecEnv(num_envs, namespace=fakes.namespace, zenoh_config=loopback_config(fakes.endpoints), **kwargs)


def zeros(n: int) -> np.ndarray:
    return np.zeros((n, 2), np.float32)


def test_spaces_come_from_the_worker_and_reset_gives_episode_zero(fake_workers) -> None:
    fake_workers(capacity=8)
    env = make_env(fake_workers, 4)
    try:
        assert env.observation_space.shape == (4,) and env.observation_space.dtype == np.float32
        assert env.action_space.shape == (2,) and env.action_space.low.min() == -1.0
        assert env.render_mode == "rgb_array"
        obs = env.reset()
        assert obs.shape == (4, 4)
        for i in range(4):
            np.testing.assert_array_equal(obs[i], toy_obs(3, i, 0, 0))
        assert env.reset_infos == [{}, {}, {}, {}]
    finally:
        env.close()


def test_auto_reset_fills_terminal_observation_and_episode(fake_workers) -> None:
    fake_workers(capacity=8)
    env = make_env(fake_workers, 2)
    try:
        prev = env.reset()
        for step in range(1, EPISODE_STEPS + 1):
            obs, rewards, dones, infos = env.step(zeros(2))
            np.testing.assert_array_equal(rewards, [0.5, 0.5])
            assert rewards.dtype == np.float32 and dones.dtype == bool
            if step < EPISODE_STEPS:
                assert not dones.any()
                assert all("terminal_observation" not in info for info in infos)
                assert all(info["TimeLimit.truncated"] is False for info in infos)
            prev_step = obs
        assert dones.all()
        for i, info in enumerate(infos):
            np.testing.assert_array_equal(info["terminal_observation"], toy_obs(3, i, 0, EPISODE_STEPS))
            np.testing.assert_array_equal(obs[i], toy_obs(3, i, 1, 0))
            assert info["TimeLimit.truncated"] is True
            assert info["episode"]["l"] == EPISODE_STEPS and info["episode"]["r"] == pytest.approx(2.5)
            assert info["lookout.metrics"] == {"mean_score": 0.5, "score_spread": 0.125}
        del prev, prev_step
    finally:
        env.close()


def test_dict_observations_with_maps(fake_workers) -> None:
    fake_workers(capacity=4, map_shape=(2, 3, 5))
    env = make_env(fake_workers, 2)
    try:
        assert set(env.observation_space.spaces) == {"vec", "map"}
        assert env.observation_space["map"].dtype == np.uint8
        obs = env.reset()
        assert obs["map"].shape == (2, 2, 3, 5)
        np.testing.assert_array_equal(obs["map"][1], toy_map(1, 0, 0, (2, 3, 5)))
        for _ in range(EPISODE_STEPS):
            obs, _, dones, infos = env.step(zeros(2))
        term = infos[1]["terminal_observation"]
        np.testing.assert_array_equal(term["map"], toy_map(1, 0, EPISODE_STEPS, (2, 3, 5)))
        np.testing.assert_array_equal(term["vec"], toy_obs(3, 1, 0, EPISODE_STEPS))
        assert env.observation_space.contains({k: v[0] for k, v in obs.items()})
    finally:
        env.close()


def test_seed_is_consumed_at_the_next_reset(fake_workers) -> None:
    fake_workers(capacity=4)
    env = make_env(fake_workers, 2, seed=3)
    try:
        env.reset()
        assert env.seed(11) == [11, 11]
        assert env.run_seed == 3  # not yet
        obs = env.reset()
        assert env.run_seed == 11
        np.testing.assert_array_equal(obs[1], toy_obs(11, 1, 0, 0))
        obs = env.reset()  # no new seed: the stream continues with the next episode
        np.testing.assert_array_equal(obs[1], toy_obs(11, 1, 1, 0))
    finally:
        env.close()


def trajectory(env: ZenohVecEnv, steps: int, before_step=lambda t: None) -> list[np.ndarray]:
    """Reset and ``steps`` seeded random steps; ``before_step(t)`` runs before step ``t + 1``."""
    out = [env.reset()]
    rng = np.random.default_rng(0)
    for t in range(steps):
        before_step(t)
        obs, rewards, dones, _ = env.step(rng.uniform(-1, 1, (env.num_envs, 2)).astype(np.float32))
        out += [obs, rewards, dones]
    return out


def test_same_seed_same_trajectories_on_one_or_three_workers(fake_workers) -> None:
    one = fake_workers(capacity=6)
    env = make_env(fake_workers, 6, seed=5)
    assert [w for w, _ in env.placement()] == [one.wid]
    single = trajectory(env, 12)
    env.close()
    one.close()
    fake_workers.endpoints.clear()
    for _ in range(3):
        fake_workers(capacity=2)
    env = make_env(fake_workers, 6, seed=5)
    assert len(env.placement()) == 3
    spread = trajectory(env, 12)
    env.close()
    for a, b in zip(single, spread, strict=True):
        np.testing.assert_array_equal(a, b)


def test_placement_spreads_envs_by_free_capacity(fake_workers) -> None:
    fake_workers(worker_id="small", capacity=4)
    fake_workers(worker_id="big", capacity=12)
    env = make_env(fake_workers, 8)
    try:
        assert env.placement() == [("big", [0, 1, 2, 3, 4, 5]), ("small", [6, 7])]
    finally:
        env.close()


def test_capacity_short_waits_then_names_the_shortfall(fake_workers, caplog) -> None:
    fake_workers(capacity=2)
    caplog.set_level(logging.WARNING, "lookout")
    t0 = time.monotonic()
    with pytest.raises(CapacityShort, match=r"4 env slots needed, 2 free") as caught:
        make_env(fake_workers, 4, capacity_wait_s=0.6)
    assert 0.5 < time.monotonic() - t0 < 5
    assert caught.value.namespace == fake_workers.namespace
    assert "waiting for 4 free env slots" in caplog.text


def test_capacity_wait_ends_when_a_worker_joins(fake_workers) -> None:
    fake_workers(capacity=2)
    learner_endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = loopback_config(fake_workers.endpoints)
    config["listen"] = {"endpoints": [learner_endpoint]}
    joiner = threading.Timer(0.8, lambda: fake_workers(capacity=2, connect=[learner_endpoint]))
    joiner.start()
    env = ZenohVecEnv(4, namespace=fake_workers.namespace, zenoh_config=config, capacity_wait_s=10)
    try:
        assert sum(len(idx) for _, idx in env.placement()) == 4
        assert len(env.placement()) == 2
    finally:
        joiner.join()
        env.close()


@pytest.mark.parametrize("how", ["token", "goodbye", "timeout"])
def test_a_lost_worker_costs_a_truncated_step_not_the_run(fake_workers, how: str) -> None:
    a = fake_workers(worker_id="a", capacity=4)
    fake_workers(worker_id="b", capacity=8)
    env = make_env(fake_workers, 8, step_timeout_s=0.5)
    try:
        hosted = dict(env.placement())
        on_a = hosted["a"]
        env.reset()
        for _ in range(2):
            last, _, _, _ = env.step(zeros(8))
        if how == "token":
            a.close()
        elif how == "goodbye":
            a.hang = True
            a.goodbye("SIGTERM")
        else:
            a.hang = True
        time.sleep(0.2 if how != "timeout" else 0.0)
        t0 = time.monotonic()
        obs, rewards, dones, infos = env.step(zeros(8))
        assert time.monotonic() - t0 < 3.0
        for i in range(8):
            if i in on_a:
                assert dones[i] and rewards[i] == 0.0
                assert infos[i]["lookout.worker_lost"] is True
                assert infos[i]["TimeLimit.truncated"] is True
                assert "episode" not in infos[i]
                np.testing.assert_array_equal(infos[i]["terminal_observation"], last[i])
                # reopened on b, continuing with the env's next episode
                np.testing.assert_array_equal(obs[i], toy_obs(3, i, 1, 0))
            else:
                assert not dones[i] and "lookout.worker_lost" not in infos[i]
                np.testing.assert_array_equal(obs[i], toy_obs(3, i, 0, 3))
        assert [w for w, _ in env.placement()] == ["b", "b"]
        for _ in range(EPISODE_STEPS):
            obs, _, dones, infos = env.step(zeros(8))
        assert dones[on_a].all() and not dones[hosted["b"]].any()  # reopened envs started later
    finally:
        env.close()


def test_a_starved_only_worker_is_used_again_after_its_exclusion(fake_workers, monkeypatch) -> None:
    """A worker that missed the step deadline only because its host was starved comes back:
    the run waits out the exclusion instead of dying with no worker left."""
    monkeypatch.setattr("lookout.client.fleet.EXCLUSION_S", 0.5)
    a = fake_workers(worker_id="a", capacity=8)
    env = make_env(fake_workers, 4, step_timeout_s=0.3, capacity_wait_s=10.0)
    try:
        env.reset()
        env.step(zeros(4))
        a.hang = True
        threading.Timer(0.4, lambda: setattr(a, "hang", False)).start()
        _, _, dones, infos = env.step(zeros(4))
        assert dones.all() and all(info["lookout.worker_lost"] for info in infos)
        assert [w for w, _ in env.placement()] == ["a"], "reopened on the same worker"
        for _ in range(3):
            _, _, dones, infos = env.step(zeros(4))
            assert not dones.any()
    finally:
        env.close()


def test_losing_every_worker_waits_then_raises(fake_workers) -> None:
    a = fake_workers(capacity=4)
    env = make_env(fake_workers, 2, capacity_wait_s=0.5)
    try:
        env.reset()
        a.close()
        time.sleep(0.2)
        with pytest.raises(NoWorkersFound, match=fake_workers.namespace):
            env.step(zeros(2))
    finally:
        env.close()


def test_no_workers_found_names_the_namespace() -> None:
    namespace = unique_namespace("empty")
    t0 = time.monotonic()
    with pytest.raises(NoWorkersFound, match=rf"namespace '{namespace}' within 0.5 s"):
        ZenohVecEnv(2, namespace=namespace, zenoh_config=loopback_config([]), discover_timeout_s=0.5)
    assert time.monotonic() - t0 < 5


def test_a_worker_of_another_protocol_version_is_named(fake_workers) -> None:
    fake_workers(protocol_version=wire.PROTOCOL_VERSION + 1)
    with pytest.raises(ProtocolVersionMismatch, match=rf"speaks v{wire.PROTOCOL_VERSION}, the message \(.*\) is v{wire.PROTOCOL_VERSION + 1}") as caught:
        make_env(fake_workers, 2, discover_timeout_s=0.5)
    assert (caught.value.ours, caught.value.theirs) == (wire.PROTOCOL_VERSION, wire.PROTOCOL_VERSION + 1)


def test_an_unknown_preset_lists_the_offered_ones(fake_workers) -> None:
    fake_workers(presets=("pattern_base", "position_base"))
    with pytest.raises(LookoutError, match="offers preset 'nope'; offered: pattern_base, position_base"):
        make_env(fake_workers, 2, env="nope")


def test_a_refused_step_raises_at_once(fake_workers) -> None:
    fake_workers(capacity=4)
    env = make_env(fake_workers, 2, step_timeout_s=10)
    try:
        env.reset()
        session = env._fleet.sessions[0]
        key = env.transport.session_key(session.worker_id, session.session_id)

        class ShortEncoder:  # sends one action too few
            def encode(self, seq: int, actions: np.ndarray) -> bytes:
                request = wire.encode(wire.StepRequest(session.session_id, seq, session.capability, actions.ravel()[:3]))
                return key.seal(request, seq)

        session.encoder = ShortEncoder()
        t0 = time.monotonic()
        with pytest.raises(StepRefused, match="BadRequest: expected 4 actions, got 3"):
            env.step(zeros(2))
        assert time.monotonic() - t0 < 3
    finally:
        env.close()


def test_a_step_error_about_another_step_or_unsealed_is_ignored(fake_workers) -> None:
    a = fake_workers(capacity=4)
    env = make_env(fake_workers, 2)
    try:
        env.reset()
        env.step(zeros(2))
        session = env._fleet.sessions[0]
        errors_key = keyexpr.step_errors(a.ns, a.wid, env.learner_id, session.session_id)
        other = wire.StepError(session.session_id, session.seq + 100, wire.ErrorCode.BadRequest, "not about our step")
        a.session.put(errors_key, a.sessions[(env.learner_id, session.session_id)].key.seal(wire.encode(other), other.seq))
        ours = wire.StepError(session.session_id, session.seq + 1, wire.ErrorCode.BadRequest, "forged: no key")
        a.session.put(errors_key, wire.encode(ours))
        deadline = time.monotonic() + 5.0
        while env._fleet.foreign_step_errors == 0 or env.transport.foreign_messages == 0:
            assert time.monotonic() < deadline, "the learner never took the step errors"
            env.step(zeros(2))
        env.step(zeros(2))
    finally:
        env.close()


def test_attributes_render_and_methods(fake_workers) -> None:
    fake_workers(capacity=2)
    fake_workers(capacity=2)
    env = make_env(fake_workers, 4)
    try:
        env.reset()
        env.set_attr("difficulty", np.float32(0.5), indices=[0, -1])
        assert env.get_attr("difficulty", indices=[3, 0]) == [0.5, 0.5]
        env.set_attr("difficulty", 2)
        assert env.get_attr("difficulty") == [2, 2, 2, 2]
        assert env.get_attr("episode_index") == [0, 0, 0, 0]
        assert env.env_method("get_wrapper_attr", "episode_index", indices=[1]) == [0]
        with pytest.raises(AttributeError, match="missing"):
            env.get_attr("missing")
        assert env.has_attr("difficulty") and not env.has_attr("missing")
        assert env.env_is_wrapped(object) == [False] * 4
        with pytest.raises(AttributeError, match="no method 'custom'"):
            env.env_method("custom")
        frames = env.get_images()
        assert len(frames) == 4 and frames[3].shape == (2, 4, 3) and frames[3][0, 0, 0] == 3
        assert env.render().shape == (4, 8, 3)  # 4 frames tiled 2 x 2
        assert env.env_method("render", indices=[2])[0][0, 0, 0] == 2
    finally:
        env.close()


def test_close_is_idempotent_and_drains_a_pending_step(fake_workers) -> None:
    worker = fake_workers(capacity=2)
    env = make_env(fake_workers, 2)
    env.reset()
    env.step_async(zeros(2))
    env.close()
    env.close()
    assert worker.sessions == {}  # the worker freed the slots
    with pytest.raises(RuntimeError, match="closed"):
        env.reset()


def test_step_before_reset_and_bad_action_shapes(fake_workers) -> None:
    fake_workers(capacity=2)
    env = make_env(fake_workers, 2)
    try:
        with pytest.raises(RuntimeError, match="reset"):
            env.step(zeros(2))
        env.reset()
        with pytest.raises(ValueError, match="expected 2 x 2 actions"):
            env.step(np.zeros((2, 3)))
        env.step(np.zeros(4))  # flat actions of the right size are fine
    finally:
        env.close()


def test_reset_cancels_a_pending_step(fake_workers) -> None:
    fake_workers(capacity=2)
    env = make_env(fake_workers, 2)
    try:
        env.reset()
        env.step_async(zeros(2))
        obs = env.reset()
        np.testing.assert_array_equal(obs[0], toy_obs(3, 0, 1, 0))
        obs, _, _, _ = env.step(zeros(2))
        np.testing.assert_array_equal(obs[0], toy_obs(3, 0, 1, 1))
    finally:
        env.close()


# --------------------------------------------------------------------------- rebalancing
def listening_env(fakes, num_envs: int, **kwargs) -> tuple[ZenohVecEnv, str]:
    """A VecEnv whose learner also listens, so that workers started later can connect to it."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    config = loopback_config(fakes.endpoints)
    config["listen"] = {"endpoints": [endpoint]}
    env = ZenohVecEnv(num_envs, namespace=fakes.namespace, zenoh_config=config, seed=3, capacity_wait_s=5.0, **kwargs)
    return env, endpoint


def wait_alive(env: ZenohVecEnv, worker_id: str, timeout_s: float = 5.0) -> None:
    deadline = time.monotonic() + timeout_s
    while worker_id not in env.transport.alive():
        assert time.monotonic() < deadline, f"the learner did not see worker {worker_id} within {timeout_s} s"
        time.sleep(0.02)


def test_a_joining_worker_gets_envs_at_the_next_episode_boundary(fake_workers) -> None:
    a = fake_workers(worker_id="a", capacity=8)
    reference = make_env(fake_workers, 4, rebalance=False)
    expected = trajectory(reference, 12)
    reference.close()
    env, endpoint = listening_env(fake_workers, 4)
    joined: list = []
    seen: list[list] = []

    def join_then_watch(t: int) -> None:
        if t == 1:
            env.set_attr("difficulty", 2, indices=[3])
        if t == 2:
            joined.append(fake_workers(worker_id="b", capacity=8, connect=[endpoint]))
            wait_alive(env, "b")
        seen.append(sorted(env.placement()))

    try:
        got = trajectory(env, 12, join_then_watch)
        assert seen[4] == [("a", [0, 1, 2, 3])]  # after step 4: mid-episode, nothing moved
        assert seen[5] == [("a", [0, 1]), ("b", [2, 3])]  # after step 5, the episode boundary
        assert env.moved_envs == 2
        assert len(a.sessions) == 1 and len(joined[0].sessions) == 1  # one message per worker
        assert env.get_attr("difficulty", indices=[3]) == [2]  # user attributes move with the env
    finally:
        env.close()
    assert len(got) == len(expected)
    for x, y in zip(expected, got, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_worker_whose_first_observations_differ_gets_nothing(fake_workers, caplog) -> None:
    fake_workers(worker_id="a", capacity=8)
    env, endpoint = listening_env(fake_workers, 4)
    caplog.set_level(logging.ERROR, "lookout")
    other: list = []

    def join(t: int) -> None:
        if t == 1:
            other.append(fake_workers(worker_id="b", capacity=8, connect=[endpoint], obs_skew=0.25))
            wait_alive(env, "b")

    try:
        got = trajectory(env, 12, join)
        assert env.placement() == [("a", [0, 1, 2, 3])] and env.moved_envs == 0
        assert other[0].sessions == {}  # the trial session was closed again
        assert "not moving envs to worker b" in caplog.text
    finally:
        env.close()
    obs_after_boundary = got[1 + 3 * 4]  # [reset obs, then (obs, rewards, dones) per step]: step 5
    for i in range(4):
        np.testing.assert_array_equal(obs_after_boundary[i], toy_obs(3, i, 1, 0))


def lost_and_back(
    fakes, rebalance: bool, lost_before: int = 3, back_before: int | None = 5
) -> tuple[list[np.ndarray], list[list], dict]:
    """8 envs on a (4 slots) and b (8 slots); a is lost before step ``lost_before`` and back
    before step ``back_before`` (None: never)."""
    fakes.endpoints.clear()
    workers = {"a": fakes(worker_id="a", capacity=4), "b": fakes(worker_id="b", capacity=8)}
    env, endpoint = listening_env(fakes, 8, rebalance=rebalance, step_timeout_s=2.0)
    seen: list[list] = []

    def cut_and_restore(t: int) -> None:
        if t == lost_before - 1:
            workers["a"].close()
            time.sleep(0.2)
        if back_before is not None and t == back_before - 1:
            workers["a"] = fakes(worker_id="a", capacity=4, connect=[endpoint])
            wait_alive(env, "a")
        seen.append(sorted(env.placement()))

    try:
        got = trajectory(env, 14, cut_and_restore)
        sessions = {wid: len(w.sessions) for wid, w in workers.items()}
    finally:
        env.close()
        for w in workers.values():
            w.close()
    return got, seen, sessions


def test_a_returning_worker_gets_its_envs_back_and_trajectories_do_not_change(fake_workers) -> None:
    expected, _, _ = lost_and_back(fake_workers, rebalance=False)
    got, seen, sessions = lost_and_back(fake_workers, rebalance=True)
    on_a = dict(seen[0])["a"]
    assert seen[3] == sorted([("b", [i for i in range(8) if i not in on_a]), ("b", on_a)])  # reopened on b
    assert seen[7] == seen[3]  # b's own session ended at step 5, but it is bigger than a's share
    assert seen[8] == sorted([("a", on_a), ("b", [i for i in range(8) if i not in on_a])])  # the reopened one moved
    assert sessions == {"a": 1, "b": 1}
    for x, y in zip(expected, got, strict=True):
        np.testing.assert_array_equal(x, y)


def test_a_returning_worker_that_kept_our_session_has_it_closed(fake_workers, caplog) -> None:
    a = fake_workers(worker_id="a", capacity=4)
    fake_workers(worker_id="b", capacity=8)
    env = make_env(fake_workers, 8)
    caplog.set_level(logging.INFO, "lookout")
    try:
        env.reset()
        env.step(zeros(8))
        a.token.undeclare()  # a cut: the token goes, the worker keeps its session
        time.sleep(0.2)
        _, _, dones, infos = env.step(zeros(8))
        assert any(info.get("lookout.worker_lost") for info in infos)
        assert len(a.sessions) == 1
        a.token = a.session.liveliness().declare_token(keyexpr.worker_token(a.ns, a.wid))
        wait_alive(env, "a")
        env.step(zeros(8))
        assert "worker a is back; closed session" in caplog.text
        assert a.sessions == {}
    finally:
        env.close()


def test_a_token_that_went_and_came_back_between_steps_is_still_a_loss(fake_workers, caplog) -> None:
    # A worker restarted under the same id looks like this: its token goes and comes back
    # before the learner looks. The sessions it held are then dropped (a new instance has
    # none), and closed on it in case it is the old instance after all.
    a = fake_workers(worker_id="a", capacity=4)
    fake_workers(worker_id="b", capacity=8)
    env = make_env(fake_workers, 8)
    caplog.set_level(logging.INFO, "lookout")
    try:
        env.reset()
        env.step(zeros(8))
        on_a = dict(env.placement())["a"]
        kept = set(a.sessions)
        events = env.transport.events
        a.token.undeclare()
        a.token = a.session.liveliness().declare_token(keyexpr.worker_token(a.ns, a.wid))
        deadline = time.monotonic() + 5.0
        while env.transport.events < events + 2:
            assert time.monotonic() < deadline, "the learner did not see the token go and come back"
            time.sleep(0.02)
        _, _, dones, infos = env.step(zeros(8))
        assert [i for i, info in enumerate(infos) if info.get("lookout.worker_lost")] == on_a
        assert dones.sum() == len(on_a)
        assert "worker a is back; closed session" in caplog.text
        assert not kept & set(a.sessions)
    finally:
        env.close()


def test_sessions_that_end_together_on_one_worker_are_merged(fake_workers) -> None:
    # a is lost just before step 5, the episode boundary: its envs reopen on b in the step
    # where b's own envs end, so both of b's sessions are at a boundary and become one.
    expected, _, _ = lost_and_back(fake_workers, rebalance=False, lost_before=5, back_before=None)
    got, seen, sessions = lost_and_back(fake_workers, rebalance=True, lost_before=5, back_before=None)
    assert seen[5] == [("b", list(range(8)))]
    assert sessions["b"] == 1  # one message per step again
    for x, y in zip(expected, got, strict=True):
        np.testing.assert_array_equal(x, y)
