"""Rebalancing at episode boundaries: envs move to a worker that joined (or came back).

Placement happens when sessions open (:mod:`lookout.client.placement`); without this module a worker
that joins mid-run, or returns after a link cut whose envs were reopened elsewhere, would get
nothing. :class:`Rebalancer` runs after every vector step in which some env's episode ended
and, when a worker has joined since it last looked, asks the workers for their free slots and
moves envs from workers above their fair share to workers below it.

## Why a move is invisible to SB3
Env ``i`` of a run seeded ``s`` draws episode ``e`` from the stream (s, i, e) only. An env whose
episode ended in this step was auto-reset by its worker, which returned the first observation
of episode ``e``; opening env ``i`` on another worker at ``first_episodes = e`` and resetting it
there yields the same observation, bit for bit. The learner checks that identity for every
moved env *before* it lets go of the old session; where the new worker's observation differs
(a different simulation build), the new session is closed, the envs stay where they were, and
that worker is never moved to again. So SB3 always gets the observation of the session that
really hosts the env, and a run gives the same trajectories whether envs moved or not.

## Design: one message per worker per step
The protocol has no partial close, and a session steps with one message per step. So a move
happens only at a step where *every* env of the session it leaves is at an episode boundary
(a "movable" session; with the presets' fixed-length episodes that is every session at once):

1. the receiving worker gets one new session with all envs it receives (opened, reset and
   checked while the old sessions still host them; a failure leaves everything as it was);
2. on each giving worker, its movable sessions are closed and replaced by one session with
   the envs it keeps (same worker, same episode numbers, so again the same observations).

A worker with several sessions (it took over the envs of a lost worker) gives only whole
sessions, so it never ends up with more sessions than before: after a cut and a restore, the
reopened session goes back to the returning worker at its own episode boundary.

Any worker that ends up with several movable sessions (a receiver that had one, or a worker
that took envs of a lost one) has them merged into one the same way, so the data plane goes
back to one message per worker per step. In the general case (episodes of different lengths)
a session whose envs never all end in the same step cannot move; its worker then keeps it,
and a receiver may hold two sessions until they line up.

The target is the placement a fresh start would choose: envs in proportion to each worker's
capacity for this learner (its free slots plus the slots we hold there). A move happens only
when at least ``min_envs`` envs are above their worker's share, so small differences cost no
control traffic. Asking the workers for their free slots costs one info query, only while a
join is unanswered; the answer is reused for :data:`RECHECK_S` (a stale answer costs at most a
refused Open, after which the envs stay where they are).
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lookout.client.fleet import Fleet, ObsWriter
from lookout.client.placement import WorkerSlots, shares
from lookout.client.session import Session

log = logging.getLogger("lookout.rebalance")

#: How long a free-slot answer is reused while a rebalance stays pending, seconds.
RECHECK_S = 0.5
#: How long the free-slot query waits for the workers' answers, seconds.
INFO_TIMEOUT_S = 1.0


@dataclass(frozen=True)
class Move:
    """Envs ``env_indices`` leave worker ``source`` for worker ``target``."""

    source: str
    target: str
    env_indices: tuple[int, ...]


def fair_shares(hosted: Mapping[str, int], free: Mapping[str, int]) -> dict[str, int]:
    """Envs per worker in proportion to its capacity for us, ``hosted + free`` (as a fresh
    start would place them); every worker of either mapping appears."""
    capacity = {w: hosted.get(w, 0) + free.get(w, 0) for w in sorted(hosted.keys() | free.keys())}
    target = dict(shares(sum(hosted.values()), [WorkerSlots(w, c) for w, c in capacity.items()]))
    return {w: target.get(w, 0) for w in capacity}


def excess(hosted: Mapping[str, int], free: Mapping[str, int]) -> int:
    """Envs above their worker's fair share, in total: how uneven the placement is."""
    target = fair_shares(hosted, free)
    return sum(max(0, hosted.get(w, 0) - n) for w, n in target.items())


def plan_moves(
    hosted: Mapping[str, int],
    free: Mapping[str, int],
    movable: Mapping[str, Sequence[Sequence[int]]],
    sessions: Mapping[str, int],
    min_envs: int,
) -> list[Move]:
    """The moves towards :func:`fair_shares` that can happen now; none when fewer than
    ``min_envs`` envs are above their share.

    ``movable[w]`` lists the env indices of each of worker ``w``'s sessions that are at an
    episode boundary, ``sessions[w]`` how many sessions we hold on ``w``. A worker with one
    session gives its highest env indices (the envs that stay keep a contiguous run, and the
    one replacement session keeps one message per step). A worker with several sessions only
    gives whole sessions that fit its surplus, so that it ends up with fewer sessions, not more;
    it waits for the boundary of such a session. A receiver never gets more than its deficit,
    which is at most its free slots.
    """
    if excess(hosted, free) < max(1, min_envs):
        return []
    target = fair_shares(hosted, free)
    surplus = {w: hosted.get(w, 0) - n for w, n in target.items()}
    deficit = {w: -d for w, d in sorted(surplus.items(), key=lambda kv: (kv[1], kv[0])) if d < 0}
    moves = []
    for giver in sorted((w for w, d in surplus.items() if d > 0), key=lambda w: (-surplus[w], w)):
        pool = _leaving(movable.get(giver, ()), surplus[giver], sessions.get(giver, 0) > 1)
        for receiver in deficit:
            n = min(deficit[receiver], len(pool))
            if n:
                moves.append(Move(giver, receiver, tuple(sorted(pool[:n]))))
                deficit[receiver] -= n
                pool = pool[n:]
    return moves


def _leaving(groups: Sequence[Sequence[int]], surplus: int, whole_sessions_only: bool) -> list[int]:
    """Which envs of a giver's movable sessions ``groups`` leave, at most ``surplus``."""
    if not whole_sessions_only:
        return sorted((i for g in groups for i in g), reverse=True)[:surplus]
    pool: list[int] = []
    for group in sorted(groups, key=lambda g: (-len(g), min(g))):
        if len(pool) + len(group) <= surplus:
            pool += sorted(group, reverse=True)
    return pool


def same_obs(a: Any, b: Any, sel: slice | np.ndarray) -> bool:
    """Whether observations ``a`` and ``b`` (arrays or dicts of arrays) are bit-identical at
    ``sel``."""
    if isinstance(a, dict):
        return all(a[k][sel].tobytes() == b[k][sel].tobytes() for k in a)
    return a[sel].tobytes() == b[sel].tobytes()


def copy_obs(dst: Any, src: Any, sel: slice | np.ndarray) -> None:
    """``dst[sel] = src[sel]`` for arrays or dicts of arrays."""
    if isinstance(dst, dict):
        for k in dst:
            dst[k][sel] = src[k][sel]
    else:
        dst[sel] = src[sel]


class Rebalancer:
    """Moves envs between the workers of ``fleet`` at episode boundaries (see the module docs).

    ``new_obs()`` makes an empty observation buffer and ``writer(buf)`` an :data:`ObsWriter`
    into it (the VecEnv's own helpers).
    """

    def __init__(
        self,
        fleet: Fleet,
        min_envs: int,
        new_obs: Callable[[], Any],
        writer: Callable[[Any], ObsWriter],
    ) -> None:
        self.fleet = fleet
        self.min_envs = max(1, int(min_envs))
        self._new_obs = new_obs
        self._writer = writer
        self._due = False  # a worker joined and no rebalance has answered it yet
        self._free: dict[str, int] | None = None  # free slots per usable worker, as last asked
        self._asked_at = 0.0
        #: Workers whose first observations differed from the old host's: never moved to.
        self.refused: dict[str, str] = {}
        #: Envs moved to another worker so far.
        self.moved_envs = 0

    def after_step(self, done: np.ndarray, episodes: np.ndarray, obs: Any, options_json: str) -> None:
        """Moves envs whose episode just ended (``done``; ``episodes[i]`` is the episode env
        ``i`` just started, ``obs`` its first observation, which this keeps true)."""
        fleet = self.fleet
        if fleet.joined:
            fleet.joined.clear()
            self._due = True
            self._free = None  # a new worker is always asked about at once
        movable = [s for s in fleet.sessions if done[s.sel].all()]
        if not movable:
            return
        moves = self._plan(movable) if self._due else []
        received = self._open_receivers(moves, episodes, obs, options_json)
        source = {i: mv.source for mv in moves for i in mv.env_indices}
        leaving: dict[str, set[int]] = {}
        for s in received:
            for i in s.env_indices.tolist():
                leaving.setdefault(source[i], set()).add(i)
        by_worker: dict[str, list[Session]] = {}
        for s in movable + received:
            by_worker.setdefault(s.worker_id, []).append(s)
        for wid, sessions in by_worker.items():
            if wid in leaving or len(sessions) > 1:
                keep = sorted(i for s in sessions for i in s.env_indices.tolist() if i not in leaving.get(wid, ()))
                self._replace(wid, sessions, keep, episodes, obs, options_json)
        if moves:
            self._free = None  # our own moves changed the free slots
        if received:
            self.moved_envs += sum(s.k for s in received)
            for s in received:
                log.info(
                    ">> [learner] envs %s moved to worker %s at their episode boundary", s.env_indices.tolist(), s.worker_id
                )

    def _plan(self, movable: list[Session]) -> list[Move]:
        fleet = self.fleet
        if self._free is None or time.monotonic() - self._asked_at >= RECHECK_S:
            infos = fleet.usable(fleet.transport.worker_infos(INFO_TIMEOUT_S))
            self._free = {w.worker_id: w.free_slots for w in infos if w.worker_id not in self.refused}
            self._asked_at = time.monotonic()
        free = self._free
        hosted: Counter[str] = Counter()
        sessions: Counter[str] = Counter()
        for s in fleet.sessions:
            hosted[s.worker_id] += s.k
            sessions[s.worker_id] += 1
        candidates: dict[str, list[list[int]]] = {}
        for s in movable:
            candidates.setdefault(s.worker_id, []).append(s.env_indices.tolist())
        moves = plan_moves(hosted, free, candidates, sessions, self.min_envs)
        self._due = excess(hosted, free) - sum(len(mv.env_indices) for mv in moves) >= self.min_envs
        return moves

    def _open_receivers(self, moves: list[Move], episodes: np.ndarray, obs: Any, options_json: str) -> list[Session]:
        """Phase 1: one new session per receiver, kept only where its reset observations equal
        ``obs`` (the old sessions still host every env until then)."""
        if not moves:
            return []
        fleet = self.fleet
        incoming: dict[str, list[int]] = {}
        for mv in moves:
            incoming.setdefault(mv.target, []).extend(mv.env_indices)
        plan = [(wid, sorted(idx)) for wid, idx in incoming.items()]
        opened = [s for s in fleet.open_on(plan, episodes) if s is not None]
        fresh = self._new_obs()
        unanswered = {s for s, _ in fleet.reset_in_place(opened, None, options_json, self._writer(fresh))}
        kept, refused = [], []
        for s in opened:
            if s in unanswered:
                fleet.drop(s)
            elif same_obs(fresh, obs, s.sel):
                kept.append(s)
            else:
                why = f"its first observations of envs {s.env_indices.tolist()} differ from their old worker's"
                log.error(">> [learner] not moving envs to worker %s: %s (another simulation build?)", s.worker_id, why)
                self.refused[s.worker_id] = why
                refused.append(s)
        fleet.close_sessions(refused)
        return kept

    def _replace(
        self, wid: str, old: list[Session], keep: list[int], episodes: np.ndarray, obs: Any, options_json: str
    ) -> None:
        """Phase 2: worker ``wid``'s movable sessions ``old`` become one session with ``keep``."""
        fleet = self.fleet
        fleet.close_sessions(old)
        if not keep:
            return
        [session] = fleet.open_on([(wid, keep)], episodes)
        sessions = [session] if session is not None else fleet.open(np.array(keep), episodes, fleet.settings.capacity_wait_s)
        fresh = self._new_obs()
        fleet.reset(sessions, None, options_json, episodes, self._writer(fresh))
        idx = np.array(keep)
        if not same_obs(fresh, obs, idx):
            log.error(
                ">> [learner] envs %s gave other first observations after reopening on worker %s; "
                "the new ones are used (the run is no longer reproducible)", keep, wid,
            )
            copy_obs(obs, fresh, idx)
