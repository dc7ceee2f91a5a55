"""The pure rebalancing plan (:mod:`lookout.client.rebalance`): fair shares, the threshold, which
envs may leave a worker with one or with several sessions."""

from __future__ import annotations

import numpy as np

from lookout.client.rebalance import Move, excess, fair_shares, plan_moves, same_obs


def test_fair_shares_follow_capacity_for_us() -> None:
    assert fair_shares({"a": 8}, {"a": 0, "b": 8}) == {"a": 4, "b": 4}
    assert fair_shares({"a": 6}, {"a": 2, "b": 24}) == {"a": 1, "b": 5}  # capacities 8 and 24
    assert excess({"a": 8}, {"b": 8}) == 4
    assert excess({"a": 4, "b": 4}, {"a": 4, "b": 4}) == 0


def test_one_session_gives_its_highest_envs() -> None:
    moves = plan_moves({"a": 8}, {"b": 8}, {"a": [list(range(8))]}, {"a": 1}, min_envs=1)
    assert moves == [Move("a", "b", (4, 5, 6, 7))]


def test_below_the_threshold_nothing_moves() -> None:
    assert plan_moves({"a": 8}, {"b": 1}, {"a": [list(range(8))]}, {"a": 1}, min_envs=2) == []
    assert plan_moves({"a": 8}, {"b": 1}, {"a": [list(range(8))]}, {"a": 1}, min_envs=1) == [Move("a", "b", (7,))]


def test_envs_not_at_a_boundary_stay() -> None:
    assert plan_moves({"a": 8}, {"b": 8}, {}, {"a": 1}, min_envs=1) == []


def test_several_sessions_give_only_whole_ones_that_fit() -> None:
    # b hosts its own 4 envs and the 4 of a lost worker a, which is back with 4 free slots.
    hosted, free, sessions = {"b": 8}, {"a": 4, "b": 0}, {"b": 2}
    assert plan_moves(hosted, free, {"b": [[0, 1, 2, 3, 4]]}, sessions, 1) == []  # too big: wait
    assert plan_moves(hosted, free, {"b": [[5, 6, 7]]}, sessions, 1) == [Move("b", "a", (5, 6, 7))]


def test_a_receiver_never_gets_more_than_its_deficit() -> None:
    moves = plan_moves({"a": 12}, {"b": 2, "c": 10}, {"a": [list(range(12))]}, {"a": 1}, 1)
    got = {mv.target: len(mv.env_indices) for mv in moves}
    assert got == {"c": 5, "b": 1}
    assert sorted(i for mv in moves for i in mv.env_indices) == list(range(6, 12))


def test_same_obs_is_bitwise_on_arrays_and_dicts() -> None:
    a = np.zeros((3, 2), np.float32)
    b = a.copy()
    b[2, 0] = -0.0
    assert same_obs(a, b, slice(0, 2)) and not same_obs(a, b, np.array([2]))
    assert same_obs({"vec": a, "map": np.ones((3, 1), np.uint8)}, {"vec": a, "map": np.ones((3, 1), np.uint8)}, slice(0, 3))
