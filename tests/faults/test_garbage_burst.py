"""A burst of malformed messages on every key of two workers and of the learner while PPO
trains: the run is the same, bit for bit, as the run of the same seed without the burst (the
same episode returns, the same policy weights), and every message is counted where the
protocol says it is: the workers' ``dropped_messages`` (step payloads), error replies
(control requests), the learner's ``dropped_messages`` (step results).

The burst comes from a Zenoh session of its own, in a thread that runs while ``model.learn``
steps; it is built from ``proto/golden/`` (mutated, truncated) and random bytes with a fixed
seed, like the worker's own garbage test (``sim-server/soccer-worker/tests/worker/robustness.rs``), but aimed
at a live training run: the learner's own session keys included, with payloads that name its
session but not the step it is waiting for.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import zenoh

from .fault_support import wait_for
from lookout_test_support import loopback_config
from .fault_ledger import LedgerCallback, StepLedger
from lookout.client.transport import make_config
from lookout import wire
from lookout.wire import keyexpr
from lookout.wire.errors import DecodeError, ProtocolVersionMismatch

pytestmark = pytest.mark.worker

GOLDEN_DIR = Path(__file__).resolve().parents[2] / "proto" / "golden"
NUM_ENVS = 8
N_STEPS = 64
TOTAL_STEPS = NUM_ENVS * N_STEPS * 2
#: The burst starts after this many env steps; training waits for its end after ``BURST_END``.
BURST_START, BURST_END = NUM_ENVS * 8, NUM_ENVS * 120
#: Longest the burst may take, seconds (training waits for it at ``BURST_END``).
BURST_TIMEOUT_S = 60.0
#: A ``seq`` no run reaches: refusals naming it cannot be about the step in flight.
FAR_SEQ = 2**62
#: Messages per kind and target.
STEP_GARBAGE = 300
CONTROL_GARBAGE = 100
INFO_GARBAGE = 20
RESULT_GARBAGE = 100
LEARNER_EVENT_GARBAGE = 10
#: Lengths a mutation writes over 8 bytes.
HUGE_LENGTHS = (2**64 - 1, 1 << 40, 2**32 - 1, 1 << 20)


def goldens() -> list[bytes]:
    return [p.read_bytes() for p in sorted(GOLDEN_DIR.glob("*.bin"))]


def mutate(rng: np.random.Generator, data: bytes) -> bytes:
    """A bit flip, a byte set, a truncation, an extension or a huge length."""
    out = bytearray(data)
    at = int(rng.integers(0, max(1, len(out))))
    kind = int(rng.integers(0, 5))
    if kind == 0 and out:
        out[at] ^= 1 << int(rng.integers(0, 8))
    elif kind == 1 and out:
        out[at] = int(rng.integers(0, 256))
    elif kind == 2:
        del out[at:]
    elif kind == 3:
        out += rng.bytes(int(rng.integers(1, 64)))
    elif len(out) >= at + 8:
        out[at:at + 8] = HUGE_LENGTHS[int(rng.integers(0, len(HUGE_LENGTHS)))].to_bytes(8, "little")
    else:
        out.append(int(rng.integers(0, 256)))
    return bytes(out)


def garbage(rng: np.random.Generator, count: int) -> list[bytes]:
    """Mutated goldens, random bytes, and valid headers with random bodies, in turn."""
    gold = goldens()
    out = []
    for i in range(count):
        if i % 3 == 0:
            out.append(mutate(rng, gold[int(rng.integers(0, len(gold)))]))
        elif i % 3 == 1:
            out.append(rng.bytes(int(rng.integers(0, 200))))
        else:
            out.append(gold[int(rng.integers(0, len(gold)))][:7] + rng.bytes(int(rng.integers(0, 100))))
    return out


def refused_steps(session_id: int, action_count: int) -> list[bytes]:
    """Step requests for a real session that decode but are refused without being stepped:
    the burst knows neither the session's capability (``FORGED``) nor its key, so each is
    counted and dropped, whatever else is wrong with it (a seq far ahead of the learner's
    included)."""
    actions = np.zeros(action_count, np.float32)
    return [
        wire.encode(wire.StepRequest(session_id, 0, FORGED, actions)),  # stale
        wire.encode(wire.StepRequest(session_id, FAR_SEQ, FORGED, np.full(action_count, np.nan, np.float32))),
        wire.encode(wire.StepRequest(session_id, FAR_SEQ + 1, FORGED, actions[:-1])),  # one action short
        wire.encode(wire.StepRequest(session_id + 1000, FAR_SEQ + 2, FORGED, actions)),  # body names another session
        wire.encode(wire.StepRequest(session_id, FAR_SEQ + 3, FORGED, actions))[:20],  # truncated
        wire.encode(wire.StepRequest(session_id, FAR_SEQ + 4, FORGED, actions)),  # a valid step, but forged
    ]


#: The capability the burst's steps carry: not the session's.
FORGED = bytes(16)


def answered_with_a_step_error(payload: bytes) -> bool:
    """Whether the worker answers a refused step on the owner's key with a ``StepError``: only
    one of another protocol version is (no key opens it, so the worker says why, unsealed);
    anything else not sealed with the session's key is dropped silently, as forged."""
    try:
        wire.peek_kind(payload)
    except ProtocolVersionMismatch:
        return True
    except DecodeError:
        return False
    return False


def step_error(session_id: int, seq: int) -> bytes:
    """A well-formed ``StepError`` as a worker would publish it."""
    return wire.encode(wire.StepError(session_id, seq, wire.ErrorCode.BadRequest, "forged by the garbage burst"))


@dataclass
class Burst:
    """The garbage, sent from its own Zenoh session; what was sent and answered."""

    namespace: str
    endpoints: list[str]
    learner_id: str
    sessions: list[tuple[str, int, int]]  # (worker id, session id, actions per step)
    workers: list[str]
    step_puts: dict[str, int] = field(default_factory=dict)
    control_errors: int = 0
    control_unanswered: int = 0
    info_replies: int = 0
    result_puts: int = 0
    #: Step payloads on the learner's own session keys (each refused with a step error).
    own_key_puts: int = 0
    #: Step errors the workers (and the burst) publish for the learner's own sessions.
    foreign_step_errors: int = 0
    #: The learner's vector step when the burst was over.
    finished_at_step: int = -1
    #: How long training waited for the burst to end at ``BURST_END``, seconds.
    waited_s: float = 0.0
    progress: Callable[[], int] = lambda: -1
    error: BaseException | None = None
    #: Set to make :meth:`run` stop early (the test failed).
    stop: threading.Event = field(default_factory=threading.Event)

    def run(self) -> None:
        try:
            session = zenoh.open(make_config(loopback_config(self.endpoints)))
            try:
                self._send(session, np.random.default_rng(0xB0057))
                self.finished_at_step = self.progress()
            finally:
                session.close()
        except BaseException as err:  # noqa: BLE001 - re-raised in the test thread
            self.error = err

    def _put(self, session: zenoh.Session, key: str, payload: bytes) -> None:
        if self.stop.is_set():
            raise RuntimeError("the burst was stopped")
        session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def _send(self, session: zenoh.Session, rng: np.random.Generator) -> None:
        ns, lid = self.namespace, self.learner_id
        ghost = session.liveliness().declare_token(keyexpr.worker_token(ns, "ghost"))
        for wid in self.workers:
            keys = [keyexpr.step_actions(ns, wid, f"intruder{i}", int(rng.integers(1, 2**40))) for i in range(8)]
            keys += [f"lookout/{ns}/worker/{wid}/session/{lid}/x/actions",
                     f"lookout/{ns}/worker/{wid}/session/{lid}/007/actions"]
            ours = [(sid, k) for w, sid, k in self.sessions if w == wid]
            keys += [keyexpr.step_actions(ns, wid, lid, sid) for sid, _ in ours]
            keys += [keyexpr.step_actions(ns, wid, lid, sid + 1000) for sid, _ in ours]
            own = {keyexpr.step_actions(ns, wid, lid, sid) for sid, _ in ours}
            payloads = garbage(rng, STEP_GARBAGE)
            for i, payload in enumerate(payloads):
                self._put(session, keys[i % len(keys)], payload)
                self.own_key_puts += keys[i % len(keys)] in own
            for sid, k in ours:
                for payload in refused_steps(sid, k):
                    self._put(session, keyexpr.step_actions(ns, wid, lid, sid), payload)
                    self.own_key_puts += answered_with_a_step_error(payload)
            self.step_puts[wid] = len(payloads) + sum(len(refused_steps(sid, k)) for sid, k in ours)
            control = [
                session.get(keyexpr.worker_control(ns, wid), payload=payload, timeout=5.0)
                for payload in garbage(rng, CONTROL_GARBAGE)
            ]
            info = [
                session.get(keyexpr.worker_info(ns, wid), payload=payload, timeout=5.0)
                for payload in garbage(rng, INFO_GARBAGE)
            ]
            for handler in control:
                replies = list(handler)
                if not replies or replies[0].ok is None:
                    self.control_unanswered += 1
                elif isinstance(wire.decode(replies[0].ok.payload.to_bytes(), wire.MessageKind.ControlReply), wire.ErrorReply):
                    self.control_errors += 1
            self.info_replies += sum(reply.ok is not None for handler in info for reply in handler)
        for wid, sid, _ in self.sessions:
            for payload in garbage(rng, RESULT_GARBAGE // len(self.sessions)):
                self._put(session, keyexpr.step_results(ns, wid, lid, sid), payload)
                self.result_puts += 1
            for payload in garbage(rng, LEARNER_EVENT_GARBAGE):
                self._put(session, keyexpr.step_errors(ns, wid, lid, sid), payload)
            self._put(session, keyexpr.step_errors(ns, wid, lid, sid), step_error(sid, FAR_SEQ))
            self.foreign_step_errors += 1
            for payload in garbage(rng, LEARNER_EVENT_GARBAGE):
                self._put(session, keyexpr.worker_goodbye(ns, wid), payload[:-1] if payload else payload)
        self.foreign_step_errors += self.own_key_puts
        ghost.undeclare()


def train(open_env, burst_for=None):
    """PPO on 8 envs of seed 9; ``burst_for(env)`` makes a :class:`Burst` run during it."""
    from stable_baselines3 import PPO

    env = open_env(NUM_ENVS, seed=9)
    ledger = StepLedger(NUM_ENVS)
    started: list[tuple[Burst, threading.Thread]] = []

    def start() -> None:
        burst = burst_for(env)
        burst.progress = lambda: ledger.vector_steps
        thread = threading.Thread(target=burst.run, name="garbage-burst", daemon=True)
        thread.start()
        started.append((burst, thread))

    def join() -> None:
        burst, thread = started[0]
        t0 = time.monotonic()
        thread.join(BURST_TIMEOUT_S)
        burst.waited_s = time.monotonic() - t0
        assert not thread.is_alive(), f"the burst took longer than {BURST_TIMEOUT_S} s"
        if burst.error is not None:
            raise burst.error

    hooks = {BURST_START: start, BURST_END: join} if burst_for else {}
    model = PPO("MlpPolicy", env, n_steps=N_STEPS, batch_size=128, n_epochs=1, seed=0, device="cpu")
    try:
        model.learn(TOTAL_STEPS, callback=LedgerCallback(ledger, hooks))
    finally:
        for burst, thread in started:
            burst.stop.set()
            thread.join(BURST_TIMEOUT_S)
    weights = [p.detach().clone() for p in model.policy.parameters()]
    dropped = (env.dropped_messages, env._fleet.foreign_step_errors, env.transport.foreign_messages)
    env.close()
    return ledger, weights, dropped, started[0][0] if started else None


def test_a_burst_of_malformed_messages_changes_nothing(worker, open_env, info_probe, learner_log, caplog, fault_table) -> None:
    ids = [worker(capacity=8).worker_id, worker(capacity=8).worker_id]
    clean, clean_weights, clean_dropped, _ = train(open_env)
    before = {wid: info_probe()[wid].dropped_messages for wid in ids}

    def burst_for(env) -> Burst:
        sessions = [(s.worker_id, s.session_id, s.k * s.spec.action_dim) for s in env._fleet.sessions]
        return Burst(worker.namespace, worker.endpoints, env.learner_id, sessions, ids)

    dirty, dirty_weights, dirty_dropped, burst = train(open_env, burst_for)

    assert dirty.returns == clean.returns and len(clean.returns) >= 2 * NUM_ENVS
    assert dirty.lost_env_steps == 0
    assert all(bool((a == b).all()) for a, b in zip(clean_weights, dirty_weights, strict=True))
    assert clean_dropped == (0, 0, 0)
    # Every step error of the burst (garbage, a forged one, the worker's own unsealed refusals of
    # another version's steps) fails its session's seal: counted as foreign, none reaches the
    # fleet; a garbage goodbye may, rarely, decode and name another worker: foreign too.
    dropped, step_errors, foreign = dirty_dropped
    assert (dropped, step_errors) == (burst.result_puts, 0)
    expected = LEARNER_EVENT_GARBAGE * len(burst.sessions) + burst.foreign_step_errors
    assert expected <= foreign <= expected + LEARNER_EVENT_GARBAGE * len(burst.sessions), (foreign, expected)
    learner_log("ignoring a malformed goodbye")
    malformed_events = LEARNER_EVENT_GARBAGE * len(burst.sessions)
    assert sum("ignoring a malformed" in r.getMessage() for r in caplog.records) >= malformed_events
    counted: dict[str, int] = {}

    def all_counted() -> bool:
        counted.update({wid: info.dropped_messages - before[wid] for wid, info in info_probe().items() if wid in ids})
        return all(counted.get(wid, -1) >= burst.step_puts[wid] for wid in ids)

    wait_for(all_counted, 15.0, "the workers count every step message of the burst", period_s=0.1)
    assert counted == burst.step_puts
    assert burst.control_unanswered == 0 and burst.control_errors >= 0.9 * CONTROL_GARBAGE * len(ids)
    assert burst.info_replies == INFO_GARBAGE * len(ids)
    step_puts = sum(burst.step_puts.values())
    learner_puts = burst.result_puts + 2 * (LEARNER_EVENT_GARBAGE + 1) * len(burst.sessions)
    fault_table.record(
        f"burst of malformed messages during `model.learn` (PPO, 2 workers): {step_puts} step payloads "
        f"({burst.own_key_puts} on the learner's own session keys), {CONTROL_GARBAGE * len(ids)} control and "
        f"{INFO_GARBAGE * len(ids)} info queries, {learner_puts} results / step errors / goodbyes to the "
        "learner, a ghost worker token",
        "no change to the run: the same episode returns and policy weights as the run without the burst; "
        f"one warning `ignoring a malformed goodbye on <key>: ...` per malformed goodbye ({malformed_events} sent); "
        "every step error of the burst not sealed with its session's key, counted in the learner's foreign_messages",
        None,
        dirty.lost_env_steps,
        f"sent while the learner took vector steps {BURST_START // NUM_ENVS}..{burst.finished_at_step} "
        f"(training waited {burst.waited_s:.2f} s for its end at step {BURST_END // NUM_ENVS}); workers' "
        f"dropped_messages rose by exactly the step payloads sent ({dict(sorted(counted.items()))}); "
        f"{burst.control_errors} of {CONTROL_GARBAGE * len(ids)} control requests got an error reply, "
        f"none went unanswered; learner dropped_messages = {dirty_dropped[0]} (the garbage results), "
        f"{dirty_dropped[1]} step errors not about the step in flight ignored; {len(clean.returns)} episodes compared",
    )
