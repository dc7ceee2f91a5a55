"""Placement of env slots on workers: which worker hosts which global env indices.

Pure functions, no Zenoh: :func:`place` spreads a list of global env indices over workers in
proportion to their free slots (largest-remainder rounding, so no worker gets more than it has
free), handing each worker a contiguous run of the list. Global env index ``i`` is the
determinism key, so *where* an env runs never changes *what* it does; placement only balances
load and keeps the number of messages per step at one per worker.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class WorkerSlots:
    """What placement needs to know about a worker."""

    worker_id: str
    free_slots: int


class NotEnoughSlots(Exception):
    """The workers have fewer free slots than the envs to place (the caller waits or fails)."""

    def __init__(self, needed: int, free: int) -> None:
        self.needed = needed
        self.free = free
        super().__init__(f"{needed} env slots needed, {free} free")


def shares(needed: int, workers: Sequence[WorkerSlots]) -> list[tuple[str, int]]:
    """How many envs each worker gets: proportional to free slots, largest remainder.

    Returns ``(worker_id, count)`` with ``count > 0``, biggest share first (ties by worker id),
    summing to ``needed``. Raises :class:`NotEnoughSlots` when the free slots do not suffice.
    """
    usable = [w for w in workers if w.free_slots > 0]
    free = sum(w.free_slots for w in usable)
    if needed > free:
        raise NotEnoughSlots(needed, free)
    if needed <= 0:
        return []
    # Integer largest-remainder: quota_w = needed * free_w / free.
    base = {w.worker_id: needed * w.free_slots // free for w in usable}
    remainder = {w.worker_id: needed * w.free_slots % free for w in usable}
    left = needed - sum(base.values())
    order = sorted(usable, key=lambda w: (-remainder[w.worker_id], -w.free_slots, w.worker_id))
    for w in order[:left]:
        base[w.worker_id] += 1
    # base_w <= free_w always: needed <= free makes every quota <= free_w, and a worker whose
    # quota is fractional has quota < free_w, so rounding it up stays within its slots.
    ranked = sorted(usable, key=lambda w: (-base[w.worker_id], w.worker_id))
    return [(w.worker_id, base[w.worker_id]) for w in ranked if base[w.worker_id] > 0]


def place(env_indices: Sequence[int], workers: Sequence[WorkerSlots]) -> list[tuple[str, list[int]]]:
    """Assigns ``env_indices`` (in their order) to workers by :func:`shares`.

    Each worker gets a contiguous run of ``env_indices``; for ``range(n)`` that is a contiguous
    block of global indices, which the learner copies with one slice per worker.
    """
    indices = list(env_indices)
    plan = []
    start = 0
    for worker_id, count in shares(len(indices), workers):
        plan.append((worker_id, indices[start : start + count]))
        start += count
    return plan
