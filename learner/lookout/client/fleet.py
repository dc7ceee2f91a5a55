"""The sessions of one learner across the workers of a namespace: discovery, placement,
opening, resetting, reopening after a worker is lost, and closing.

:class:`Fleet` is the control-plane half of ``ZenohVecEnv`` (the data-plane half, one
message per session per step, stays in :mod:`lookout.client.vec_env`). It keeps the invariants the
VecEnv relies on: every global env index 0..N-1 is hosted by exactly one open session; all
sessions have the same spaces; a worker whose liveliness token went (after a goodbye or not) is
not placed on again until it declares a token again, and one that did not answer in time not
for :data:`EXCLUSION_S` (a goodbye alone is a hint: anyone can publish one on a worker's key).

A worker that declares a token (joins, or comes back after a cut) sets :attr:`Fleet.joined`;
:mod:`lookout.client.rebalance` then moves envs to it at an episode boundary, through
:meth:`Fleet.open_on` and :meth:`Fleet.close_sessions`. Sessions dropped because their worker
was lost are remembered, and closed on that worker when it comes back (it may still hold them,
which would hide its capacity). User attributes (``set_attr``) are recorded per env and set
again on every session opened later, so a reopened or moved env keeps them.
"""

from __future__ import annotations

import itertools
import logging
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lookout import wire
from lookout.wire.errors import (
    CapacityShort,
    LookoutError,
    Malformed,
    NoWorkersFound,
    ProtocolVersionMismatch,
    StepRefused,
    WorkerErrorReply,
    WorkerTimeout,
)
from lookout.client.placement import WorkerSlots, place
from lookout.client.session import Session
from lookout.client.transport import Transport

log = logging.getLogger("lookout.fleet")

#: How often discovery re-asks the workers while it waits, seconds.
POLL_S = 0.25
#: How often a capacity wait repeats its message, seconds.
WAIT_LOG_EVERY_S = 5.0
#: How long closing a returning worker's stale sessions may take, seconds.
CLOSE_TIMEOUT_S = 1.0
#: A worker that missed a step or control deadline is not placed on for this long. It may be
#: hung (then each retry costs one timeout, at most once per period) or only starved on an
#: overloaded host (then the run gets it back instead of dying when it was the only worker).
EXCLUSION_S = 30.0

#: Writes a session's first observations (flat vec, flat maps) into the learner's buffers.
ObsWriter = Callable[[Session, np.ndarray, np.ndarray], None]


@dataclass(frozen=True)
class FleetSettings:
    """What every OpenRequest carries, and the fleet's patience."""

    env_name: str
    profile: str
    overrides_toml: str
    discover_timeout_s: float
    capacity_wait_s: float
    control_timeout_s: float


class Fleet:
    """The open sessions of ``transport``'s learner (see the module docs)."""

    def __init__(self, transport: Transport, settings: FleetSettings, run_seed: int) -> None:
        self.transport = transport
        self.settings = settings
        #: The run seed new sessions are opened with (``ZenohVecEnv.seed`` changes it).
        self.run_seed = run_seed
        self.sessions: list[Session] = []
        self.spec: wire.EnvSpec | None = None
        #: Workers with open sessions that were lost, with why (until the sessions are dropped).
        self.lost_workers: dict[str, str] = {}
        #: Times a worker hosting sessions of ours was lost (``LearnerInfo.lost_workers``).
        self.worker_losses = 0
        self._excluded: dict[str, float] = {}  # worker id -> monotonic time its exclusion ends
        self._session_ids = itertools.count(1)
        self._events_seen = -1
        #: Workers that declared a liveliness token since :mod:`lookout.client.rebalance` last looked.
        self.joined: set[str] = set()
        # worker id -> (id, capability) of the sessions dropped on loss
        self._stale: dict[str, list[tuple[int, bytes]]] = {}
        #: Workers back with sessions of ours they may still hold: :meth:`close_stale` them.
        self.returned: set[str] = set()
        #: ``set_attr`` values, attribute name -> global env index -> JSON value.
        self.user_attrs: dict[str, dict[int, str]] = {}
        #: Step errors for our sessions that named a ``seq`` we were not waiting for, ignored.
        self.foreign_step_errors = 0

    # ----------------------------------------------------------------- events
    def has_events(self) -> bool:
        """Whether a callback reported something since :meth:`poll_events` last ran."""
        return self.transport.events != self._events_seen

    def poll_events(self) -> None:
        """Takes liveliness losses and step errors from the transport; a step error
        for the last step request of one of our sessions raises :class:`StepRefused`. One
        naming another ``seq`` refused a message that was not ours (garbage, or another
        program publishing on our session's key): counted in :attr:`foreign_step_errors`."""
        self._events_seen = self.transport.events
        joined = self.transport.take_joined()
        self.joined |= joined
        self.returned |= joined & self._stale.keys()
        for wid, why in self.transport.take_lost().items():
            if any(s.worker_id == wid for s in self.sessions):
                self.lost_workers[wid] = why
        for wid, err in self.transport.take_step_errors():
            ours = [s for s in self.sessions if s.session_id == err.session_id and s.worker_id == wid]
            if ours and ours[0].seq == err.seq:
                raise StepRefused(wid, err.code.name, err.message)
            if ours:
                self.foreign_step_errors += 1
                log.debug("ignoring a step error for seq %d of session %d (ours is at %d): %s",
                          err.seq, err.session_id, ours[0].seq, err.message)

    def dead_sessions(self) -> list[tuple[Session, str]]:
        """Sessions on lost workers, with why."""
        self.poll_events()
        return [(s, self.lost_workers[s.worker_id]) for s in self.sessions if s.worker_id in self.lost_workers]

    def exclude(self, wid: str, why: str) -> None:
        """Do not place on worker ``wid`` for :data:`EXCLUSION_S`."""
        if wid not in self.excluded():
            log.warning(">> [learner] not using worker %s for %g s: %s", wid, EXCLUSION_S, why)
            self._excluded[wid] = time.monotonic() + EXCLUSION_S

    def excluded(self) -> set[str]:
        """The workers excluded right now; expired exclusions are dropped (and logged)."""
        now = time.monotonic()
        for wid in [w for w, until in self._excluded.items() if until <= now]:
            del self._excluded[wid]
            log.warning(">> [learner] worker %s may be used again (excluded for %g s)", wid, EXCLUSION_S)
        return set(self._excluded)

    def close_stale(self) -> None:
        """Closes, best effort, the sessions we dropped when the :attr:`returned` workers were
        lost (called between steps, never while a step's deadline runs)."""
        lid = self.transport.learner_id
        requests = [
            (wid, wire.CloseRequest(lid, sid, capability))
            for wid in self.returned
            for sid, capability in self._stale.pop(wid, [])
        ]
        self.returned.clear()
        for (wid, req), res in zip(requests, self.transport.control_many(requests, CLOSE_TIMEOUT_S), strict=True):
            if isinstance(res, wire.Closed):
                log.info(">> [learner] worker %s is back; closed session %d it still held", wid, req.session_id)

    def close_stale_of_alive(self) -> None:
        """:meth:`close_stale` for every worker whose token is back now (restarted, or over a
        hang or cut it survived), not only those :meth:`poll_events` saw return: a worker that
        kept our dropped sessions has no slots for their envs until they are closed."""
        self.returned |= (self.transport.alive() & self._stale.keys()) - self.excluded()
        if self.returned:
            self.close_stale()

    # ----------------------------------------------------------------- opening
    def _open_request(self, indices: list[int], first_episodes: np.ndarray | None) -> wire.OpenRequest:
        s_ = self.settings
        firsts = [] if first_episodes is None else [int(first_episodes[i]) for i in indices]
        session_id = next(self._session_ids)
        return wire.OpenRequest(
            self.transport.learner_id, session_id, s_.env_name, s_.overrides_toml,
            s_.profile, self.run_seed, indices, firsts, self.transport.key_share(session_id),
        )

    def open(self, indices: np.ndarray, first_episodes: np.ndarray | None, find_timeout_s: float) -> list[Session]:
        """Opens sessions hosting the global env ``indices`` on the workers with free slots,
        waiting (bounded) for capacity. ``first_episodes[i]`` (indexed by global env index)
        is the episode env ``i`` starts at; ``None`` starts every stream at episode 0."""
        opened: list[Session] = []
        remaining = [int(i) for i in indices]
        t0 = time.monotonic()
        while remaining:
            workers = self.find_workers(len(remaining), find_timeout_s, t0)
            requests = []
            for wid, idx in place(remaining, [WorkerSlots(w.worker_id, w.free_slots) for w in workers]):
                requests.append((wid, self._open_request(idx, first_episodes)))
            remaining = []
            for (wid, req), res in zip(requests, self.control(requests), strict=True):
                if isinstance(res, wire.OpenReply):
                    opened.append(self._add_session(wid, req, res))
                elif isinstance(res, wire.ErrorReply) and res.code == wire.ErrorCode.CapacityExhausted:
                    log.info(">> [learner] worker %s is full (%s); placing its envs again", wid, res.message)
                    remaining += req.env_indices
                elif isinstance(res, WorkerTimeout):
                    self.exclude(wid, "it did not answer an Open request")
                    remaining += req.env_indices
                else:
                    raise reply_error(wid, "Open", res)
        self.restore_attrs(opened)
        return opened

    def open_on(self, plan: list[tuple[str, list[int]]], first_episodes: np.ndarray) -> list[Session | None]:
        """Opens one session per ``(worker_id, env indices)`` on exactly that worker, env ``i``
        at episode ``first_episodes[i]``; ``None`` where the worker is full or does not answer
        (nothing is placed elsewhere: the caller keeps the envs where they are)."""
        requests = [(wid, self._open_request(idx, first_episodes)) for wid, idx in plan]
        out: list[Session | None] = []
        for (wid, req), res in zip(requests, self.control(requests), strict=True):
            if isinstance(res, wire.OpenReply):
                out.append(self._add_session(wid, req, res))
                continue
            if isinstance(res, WorkerTimeout):
                self.exclude(wid, "it did not answer an Open request")
            elif not (isinstance(res, wire.ErrorReply) and res.code == wire.ErrorCode.CapacityExhausted):
                raise reply_error(wid, "Open", res)
            log.info(">> [learner] worker %s cannot take envs %s now: %s", wid, req.env_indices, res)
            out.append(None)
        self.restore_attrs([s for s in out if s is not None])
        return out

    def close_sessions(self, sessions: list[Session]) -> None:
        """Closes ``sessions`` on their workers (best effort) and forgets them."""
        lid = self.transport.learner_id
        requests = [(s.worker_id, wire.CloseRequest(lid, s.session_id, s.capability)) for s in sessions]
        for (wid, req), res in zip(requests, self.control(requests), strict=True):
            if not isinstance(res, wire.Closed):
                log.warning(">> [learner] closing session %d on worker %s failed: %s", req.session_id, wid, res)
        for s in sessions:
            self.sessions.remove(s)
            s.close()

    # ----------------------------------------------------------------- user attributes
    def record_attr(self, name: str, indices: list[int], value_json: str) -> None:
        """Remembers ``set_attr(name, value)`` on the global envs ``indices``."""
        values = self.user_attrs.setdefault(name, {})
        for i in indices:
            values[i] = value_json

    def restore_attrs(self, sessions: list[Session]) -> None:
        """Sets the recorded user attributes of their envs on newly opened ``sessions``."""
        lid = self.transport.learner_id
        requests = []
        for s in sessions:
            for name, values in self.user_attrs.items():
                by_value: dict[str, list[int]] = {}
                for slot, i in enumerate(s.env_indices.tolist()):
                    if i in values:
                        by_value.setdefault(values[i], []).append(slot)
                requests += [(s.worker_id, wire.SetAttrRequest(lid, s.session_id, s.capability, name, v, slots)) for v, slots in by_value.items()]
        for (wid, req), res in zip(requests, self.control(requests) if requests else [], strict=True):
            if not isinstance(res, wire.AttrSet):
                raise reply_error(wid, f"SetAttr {req.name!r}", res)

    def reopen(self, dead: list[tuple[Session, str]], target: np.ndarray) -> list[Session]:
        """Drops the sessions of lost workers and reopens their envs elsewhere, env ``i`` at
        episode ``target[i]`` (the new sessions still need a reset)."""
        self.worker_losses += len({s.worker_id for s, _ in dead})
        indices = np.sort(np.concatenate([s.env_indices for s, _ in dead]))
        for s, why in dead:
            log.warning(
                ">> [learner] worker %s lost (%s): envs %s truncated, reopening them on the other workers",
                s.worker_id, why, s.env_indices.tolist(),
            )
            self.drop(s)
            self._stale.setdefault(s.worker_id, []).append((s.session_id, s.capability))
        return self.open(indices, target, self.settings.capacity_wait_s)

    def reset(
        self, sessions: list[Session], reseed: int | None, options_json: str, target: np.ndarray, write: ObsWriter
    ) -> None:
        """Resets ``sessions``, handing each one's first observations to ``write``; a session
        whose worker is gone or does not answer is reopened elsewhere at ``target``."""
        failed = self.reset_in_place(sessions, reseed, options_json, write)
        if failed:
            self.reset(self.reopen(failed, target), None, options_json, target, write)

    def reset_in_place(
        self, sessions: list[Session], reseed: int | None, options_json: str, write: ObsWriter
    ) -> list[tuple[Session, str]]:
        """Resets ``sessions`` as :meth:`reset` does, but returns those whose worker did not
        answer (excluded from then on) instead of reopening them."""
        if not sessions:
            return []
        lid = self.transport.learner_id
        requests = [(s.worker_id, wire.ResetRequest(lid, s.session_id, s.capability, reseed, options_json)) for s in sessions]
        failed: list[tuple[Session, str]] = []
        for s, res in zip(sessions, self.control(requests), strict=True):
            if isinstance(res, wire.ObservationBatch):
                spec, obs, maps = s.spec, res.obs, np.frombuffer(res.maps, np.uint8)
                if res.num_envs != s.k or obs.size != s.k * spec.obs_dim or maps.size != s.k * spec.map_len:
                    raise Malformed(f"reset reply of worker {s.worker_id} does not match its {s.k} envs")
                write(s, obs, maps)
            elif isinstance(res, WorkerTimeout):
                self.exclude(s.worker_id, "it did not answer a Reset request")
                failed.append((s, "it did not answer a Reset request"))
            else:
                raise reply_error(s.worker_id, "Reset", res)
        return failed

    def usable(self, answers: list[Any]) -> list[wire.WorkerInfo]:
        """The worker info ``answers`` of our protocol version offering the preset, without
        the workers that are lost, departed or excluded."""
        gone = self.transport.departed() | self.excluded() | self.lost_workers.keys()
        return [
            w for w in answers
            if isinstance(w, wire.WorkerInfo) and w.protocol_version == wire.PROTOCOL_VERSION
            and w.worker_id not in gone and self.settings.env_name in w.presets
        ]

    def find_workers(self, needed: int, no_worker_timeout_s: float, t0: float) -> list[wire.WorkerInfo]:
        """Workers offering the preset with at least ``needed`` free slots in total; polls
        until they exist, raising NoWorkersFound / CapacityShort / the version mismatch."""
        s_ = self.settings
        namespace = self.transport.namespace
        last_log = 0.0
        while True:
            self.close_stale_of_alive()
            answers = self.transport.worker_infos(min(2.0, s_.control_timeout_s))
            ours = wire.PROTOCOL_VERSION
            infos = [a for a in answers if isinstance(a, wire.WorkerInfo) and a.protocol_version == ours]
            mismatched = [a for a in answers if isinstance(a, ProtocolVersionMismatch)] + [
                ProtocolVersionMismatch(ours, a.protocol_version, f"worker {a.worker_id}")
                for a in answers
                if isinstance(a, wire.WorkerInfo) and a.protocol_version != ours
            ]
            if infos and not any(s_.env_name in w.presets for w in infos):
                offered = ", ".join(sorted({p for w in infos for p in w.presets}))
                raise LookoutError(f"no worker in namespace {namespace!r} offers preset {s_.env_name!r}; offered: {offered}")
            usable = self.usable(infos)
            free = sum(w.free_slots for w in usable)
            waited = time.monotonic() - t0
            if usable and free >= needed:
                return usable
            if not usable and waited >= no_worker_timeout_s:
                if mismatched and not infos:
                    raise mismatched[0]
                tokens = self.transport.worker_tokens(1.0)
                detail = f"{len(tokens)} worker tokens seen but no usable info reply" if tokens else ""
                raise NoWorkersFound(namespace, no_worker_timeout_s, detail)
            if usable and waited >= s_.capacity_wait_s:
                raise CapacityShort(namespace, needed, free, round(waited, 1))
            if usable and time.monotonic() - last_log >= WAIT_LOG_EVERY_S:
                last_log = time.monotonic()
                log.warning(
                    ">> [learner] waiting for %d free env slots in namespace %r: %d free on %d workers "
                    "(waiting up to %g s)", needed, namespace, free, len(usable), s_.capacity_wait_s,
                )
            time.sleep(POLL_S)

    def _add_session(self, wid: str, req: wire.OpenRequest, opened: wire.OpenReply) -> Session:
        spec = opened.spec
        if self.spec is None:
            self.spec = spec
        elif space_key(spec) != space_key(self.spec):
            raise LookoutError(
                f"worker {wid} reports other spaces for {self.settings.env_name!r} than the first worker "
                f"({space_key(spec)} vs {space_key(self.spec)}): run one lookout release everywhere"
            )
        s = Session.open(self.transport, wid, opened, np.asarray(req.env_indices, np.int64), spec)
        self.sessions.append(s)
        return s

    def drop(self, s: Session) -> None:
        """Forgets a session (its worker is gone or will free it with our token)."""
        self.sessions.remove(s)
        s.close()
        if not any(o.worker_id == s.worker_id for o in self.sessions):
            self.lost_workers.pop(s.worker_id, None)

    # ----------------------------------------------------------------- requests on env subsets
    def control(self, requests: list[tuple[str, wire.ControlRequest]]) -> list[Any]:
        return self.transport.control_many(requests, self.settings.control_timeout_s)

    def group(self, targets: list[int]) -> list[tuple[Session, list[int], list[list[int]]]]:
        """``(session, slots, positions in targets of each slot)`` for the sessions hosting
        ``targets``; each slot is named once (workers refuse a slot list naming one twice), so
        an env listed twice in ``targets`` has two positions."""
        where: dict[int, tuple[Session, int]] = {}
        for s in self.sessions:
            for slot, i in enumerate(s.env_indices.tolist()):
                where[i] = (s, slot)
        groups: dict[int, tuple[Session, list[int], list[list[int]]]] = {}
        at: dict[int, list[int]] = {}  # env index -> its positions, shared with its group
        for pos, i in enumerate(targets):
            if i in at:
                at[i].append(pos)
                continue
            s, slot = where[i]
            group = groups.setdefault(s.session_id, (s, [], []))
            group[1].append(slot)
            at[i] = [pos]
            group[2].append(at[i])
        return list(groups.values())

    def close(self, timeout_s: float = 2.0) -> None:
        """Closes every session on the workers still alive (best effort) and forgets them."""
        alive = self.transport.alive()
        lid = self.transport.learner_id
        closable = [
            (s.worker_id, wire.CloseRequest(lid, s.session_id, s.capability)) for s in self.sessions if s.worker_id in alive
        ]
        if closable:
            self.transport.control_many(closable, timeout_s)
        for s in self.sessions:
            s.close()
        self.sessions = []


def reply_error(wid: str, what: str, res: Any) -> Exception:
    """The exception for a reply that is not the expected one."""
    if isinstance(res, wire.ErrorReply):
        if res.code == wire.ErrorCode.VersionMismatch:
            found = re.search(r"speaks v(\d+)", res.message)
            theirs = int(found.group(1)) if found else -1
            return ProtocolVersionMismatch(wire.PROTOCOL_VERSION, theirs, f"worker {wid}")
        return WorkerErrorReply(wid, what, res.code.name, res.message)
    if isinstance(res, Exception):
        return res
    return LookoutError(f"worker {wid} answered {what} with an unexpected {type(res).__name__}")


def space_key(spec: wire.EnvSpec) -> tuple:
    """What must agree between the sessions of one VecEnv."""
    return (spec.obs_dim, spec.map_shape, spec.action_dim, spec.action_low, spec.action_high)
