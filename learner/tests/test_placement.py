"""Placement of env slots on workers by free capacity (fake worker infos, no network)."""

from __future__ import annotations

import itertools

import pytest

from lookout.client.placement import NotEnoughSlots, WorkerSlots, place, shares


def slots(**free: int) -> list[WorkerSlots]:
    return [WorkerSlots(wid, n) for wid, n in free.items()]


def test_one_worker_takes_everything_in_one_block() -> None:
    assert place(range(8), slots(a=64)) == [("a", list(range(8)))]


def test_shares_follow_free_capacity() -> None:
    assert shares(8, slots(a=64, b=64)) == [("a", 4), ("b", 4)]
    assert shares(9, slots(a=30, b=60)) == [("b", 6), ("a", 3)]
    assert shares(10, slots(a=1, b=100)) == [("b", 10)]


def test_blocks_are_contiguous_and_cover_every_index_once() -> None:
    plan = place(range(10), slots(a=3, b=5, c=4))
    flat = [i for _, idx in plan for i in idx]
    assert flat == list(range(10))
    for _, idx in plan:
        assert idx == list(range(idx[0], idx[0] + len(idx)))


def test_no_worker_gets_more_than_it_has_free() -> None:
    for free in itertools.product(range(0, 5), repeat=3):
        workers = slots(a=free[0], b=free[1], c=free[2])
        for needed in range(sum(free) + 1):
            got = dict(shares(needed, workers))
            assert sum(got.values()) == needed
            for w in workers:
                assert got.get(w.worker_id, 0) <= w.free_slots


def test_reopened_indices_keep_their_global_numbers() -> None:
    plan = place([5, 6, 7, 20], slots(x=2, y=2))
    assert sorted(i for _, idx in plan for i in idx) == [5, 6, 7, 20]


def test_short_capacity_is_refused() -> None:
    with pytest.raises(NotEnoughSlots, match="9 env slots needed, 8 free"):
        shares(9, slots(a=4, b=4, full=0))


def test_placement_is_deterministic_on_ties() -> None:
    assert shares(3, slots(b=2, a=2)) == shares(3, slots(a=2, b=2)) == [("a", 2), ("b", 1)]
