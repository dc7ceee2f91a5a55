"""The learner's Zenoh side: the only module that imports ``zenoh``.

One :class:`Transport` per ``ZenohVecEnv`` owns one Zenoh session and, on it:

- the learner's liveliness token ``lookout/<ns>/learner/<lid>`` (a worker frees every session
  of a learner whose token disappears), unless it only looks (``announce=False``: ``lookout
  status`` and ``lookout workers list`` hold no sessions);
- the learner's info queryable ``lookout/<ns>/learner/<lid>/info``, when given an ``info``
  function: it answers a ``LearnerInfo`` for ``lookout status``;
- a liveliness subscriber on the worker tokens (``history=True``) and a goodbye subscriber:
  a token's ``DELETE`` marks the worker lost, a ``PUT`` marks it joined (the learner then
  looks for a rebalance, see :mod:`lookout.client.rebalance`). A ``Goodbye`` is only a hint
  (anyone can publish one on a worker's key): it gives the reason the loss is logged with,
  and the worker is dropped only once its token goes; a goodbye from a worker whose token is
  still there after :data:`GOODBYE_CONFIRM_S` is counted in ``foreign_messages`` and ignored;
- the step results subscriber (default FIFO handler; blocking ``recv()`` is the fastest
  receive path measured, see ``reference/zenoh-notes.md``) and a step-error subscriber;
- a watchdog thread that enforces the step deadline without per-step cost: ``recv()`` has no
  timeout, so when the armed deadline passes, or a worker is lost or refuses a step while the
  learner waits, an empty sample is put on the learner's own results key, which wakes the
  blocked ``recv()``. It also samples the learner's :class:`lookout.client.meter.StepMeter`.

Control requests are ``session.get`` queries with a timeout; both reply arms are handled.
A control or info reply counts only when it comes on the key of the worker it is from and from
the Zenoh peer that first answered as that worker (see :meth:`Transport.worker_infos`).

Every session's key lives here (:meth:`Transport.key_share` starts an ``Open``'s key exchange,
the sealed ``Opened`` reply ends it): a request on a session goes sealed with its key and the
session's next control seq, and only a reply sealed with the same counts; a step error counts
only sealed with its session's key. Anything else on our keys is counted in
``foreign_messages`` and ignored.
"""

from __future__ import annotations

import atexit
import json
import logging
import os
import threading
import time
import weakref
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import zenoh

from lookout.client.meter import StepMeter
from lookout import wire
from lookout.wire import keyexpr
from lookout.wire.errors import DecodeError, ProtocolVersionMismatch, Unauthenticated, WorkerErrorReply, WorkerTimeout

log = logging.getLogger("lookout.transport")

#: Most step errors kept between two polls of the learner loop; older ones are dropped.
MAX_QUEUED_STEP_ERRORS = 1024
#: First and longest pause before asking a ``Busy`` worker again, seconds.
BUSY_RETRY_FIRST_S = 0.02
BUSY_RETRY_MAX_S = 0.5

#: A decoded info message (``WorkerInfo`` or ``LearnerInfo``).
T = TypeVar("T")

#: Least time left for asking the silent workers one by one after a wildcard info query, seconds.
MIN_INFO_FALLBACK_S = 0.05

#: How long after a worker's goodbye its liveliness token is looked for: still there, the
#: goodbye was not the worker's (a real one withdraws its token right after), seconds.
GOODBYE_CONFIRM_S = 2.0

#: Request types that act on an open session: sealed with its key.
SESSION_REQUESTS = (wire.ResetRequest, wire.CloseRequest, wire.GetAttrRequest, wire.SetAttrRequest, wire.RenderRequest)

#: How often the watchdog checks the armed deadline, seconds.
WATCHDOG_PERIOD_S = 0.05
#: How long :meth:`Transport.close` waits for the Zenoh session to close, seconds. Closing
#: waits for Zenoh's pending link set-ups, and one to a peer that accepts TCP but does not
#: answer (a SIGSTOPped worker after its lease ran out) lasts Zenoh's ``open_timeout``
#: (10 s), after which ``close()`` raises ``close operation timed out``.
SESSION_CLOSE_TIMEOUT_S = 2.0

# A Zenoh session left open with Python callbacks declared hangs the interpreter at exit:
# zenoh-python runs callbacks on non-daemon threads, which `threading._shutdown` joins before
# `atexit` hooks run. So every transport still open then is closed first, by the hook that
# `concurrent.futures` uses for the same reason (ZenohVecEnv users forget close()).
_OPEN: weakref.WeakSet[Transport] = weakref.WeakSet()


def _close_open_transports() -> None:
    for transport in list(_OPEN):
        transport.close()


_register = getattr(threading, "_register_atexit", atexit.register)
_register(_close_open_transports)


#: The Zenoh lease this learner announces, ms (as the Rust programs' ``--lease-ms``): a worker
#: notices a hung learner after about 0.75 x this.
DEFAULT_LEASE_MS = 1000

#: Link protocols whose endpoints get a warning (as in the Rust programs): Zenoh 1.10's ``tls/``
#: link reads and writes one rustls stream from two threads (eclipse-zenoh/zenoh#2557) and drops
#: links under load; ``quic/`` takes the same certificates.
RACY_LINK_PROTOCOLS = ("tls",)
RACY_LINK_WARNING = (
    "Zenoh 1.10's tls/ link races its reads against its writes (eclipse-zenoh/zenoh#2557): under training "
    "traffic it drops links (each one a lost worker to the learner) and can corrupt memory; quic/ endpoints "
    'take the same certificates (docs/operations.md, section 4, "Why not tls/")'
)


def racy_endpoints(endpoints: Sequence[str]) -> list[str]:
    """Those of ``endpoints`` whose protocol is one of :data:`RACY_LINK_PROTOCOLS`, each once."""
    return [e for e in dict.fromkeys(endpoints) if e.partition("/")[0] in RACY_LINK_PROTOCOLS]


def config_endpoints(config: zenoh.Config) -> list[str]:
    """The listen and connect endpoints of ``config`` (a list, or one list per mode)."""
    endpoints: list[str] = []
    for key in ("listen/endpoints", "connect/endpoints"):
        value = json.loads(config.get_json(key))
        for group in value.values() if isinstance(value, dict) else [value]:
            endpoints += group or []
    return endpoints


def local_default_config() -> zenoh.Config:
    """What ``lookout-worker`` uses without ``--config``: peer mode, multicast scouting on the
    loopback interface only, listening on ``tcp/127.0.0.1:<any port>``, so a learner and the
    workers on one host find each other with no set-up and no traffic leaves the machine."""
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "true")
    config.insert_json5("scouting/multicast/interface", '"lo"')
    config.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
    return config


def make_config(
    zenoh_config: None | str | os.PathLike[str] | Mapping[str, Any] | zenoh.Config = None,
    connect: Sequence[str] | None = None,
    listen: Sequence[str] | None = None,
    lease_ms: int = DEFAULT_LEASE_MS,
    multicast: bool | None = None,
) -> zenoh.Config:
    """The learner's Zenoh config, built as the Rust programs build theirs: ``zenoh_config``
    (a JSON5 file path, a dict of the JSON5 structure, a ``zenoh.Config``; ``None`` means
    ``$ZENOH_CONFIG`` if set, else :func:`local_default_config`), then ``connect`` /
    ``listen`` endpoints, ``multicast`` scouting (``None`` keeps the config's) and the lease
    on top. TLS, user/password and access control come
    from the file unchanged."""
    if isinstance(zenoh_config, zenoh.Config):
        config = zenoh_config
    elif isinstance(zenoh_config, (str, os.PathLike)):
        path = Path(zenoh_config)
        if not path.is_file():
            raise FileNotFoundError(f"zenoh config file {str(path)!r} does not exist")
        config = zenoh.Config.from_file(str(path))
    elif isinstance(zenoh_config, Mapping):
        config = zenoh.Config.from_json5(json.dumps(zenoh_config))
    elif zenoh_config is None:
        config = zenoh.Config.from_env() if os.environ.get("ZENOH_CONFIG") else local_default_config()
    else:
        raise TypeError(f"zenoh_config must be None, a path, a dict or a zenoh.Config, not {zenoh_config!r}")
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    if listen is not None:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if multicast is not None:
        config.insert_json5("scouting/multicast/enabled", "true" if multicast else "false")
    config.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
    racy = racy_endpoints(config_endpoints(config))
    if racy:
        log.warning(">> [learner] %s: %s", ", ".join(racy), RACY_LINK_WARNING)
    return config


class Transport:
    """One Zenoh session of a learner and everything it declares (see the module docs)."""

    def __init__(
        self,
        namespace: str,
        learner_id: str,
        config: zenoh.Config,
        *,
        info: Callable[[], wire.LearnerInfo] | None = None,
        meter: StepMeter | None = None,
        announce: bool = True,
    ) -> None:
        self.namespace = keyexpr.validate_segment(namespace)
        self.learner_id = keyexpr.validate_segment(learner_id)
        self._lock = threading.Lock()
        self._lost: dict[str, str] = {}  # worker id -> why, since the last take_lost()
        self._alive: set[str] = set()
        self._departed: set[str] = set()  # said goodbye or lost their token, not back since
        self._joined: set[str] = set()  # declared a token since the last take_joined()
        # Bounded: a flood of step errors (from a broken or hostile peer) cannot grow memory.
        self._step_errors: deque[tuple[str, wire.StepError]] = deque(maxlen=MAX_QUEUED_STEP_ERRORS)
        #: Messages on our keys whose payload disagrees with the key they came on, or replies
        #: from a peer other than the worker they name: counted and ignored.
        self.foreign_messages = 0
        # session id -> the handshake of its Open in flight; (worker id, session id) -> [the
        # session's key, its last control seq]
        self._handshakes: dict[int, wire.Handshake] = {}
        self._keys: dict[tuple[str, int], list[Any]] = {}
        # worker id -> the reason of its goodbye, for the loss its token's DELETE reports
        self._goodbyes_said: dict[str, str] = {}
        # worker id -> the Zenoh id of the peer that first answered as that worker, by a control
        # or an info reply (trust on first use; forgotten when the worker's token goes, so a
        # restarted worker is learned again)
        self._worker_zids: dict[str, str] = {}
        #: Bumped by every callback event (worker lost/joined, step error): the hot loop
        #: compares one int instead of taking the lock.
        self.events = 0
        self._deadline: float | None = None
        self._woken = False
        self._closed = False
        self._info, self._meter = info, meter
        ns, lid = self.namespace, self.learner_id
        self._wake_key = keyexpr.step_results(ns, "_wake", lid, 0)
        self.session = zenoh.open(config)
        try:
            live = self.session.liveliness()
            self._token = live.declare_token(keyexpr.learner_token(ns, lid)) if announce else None
            self._info_queryable = (
                self.session.declare_queryable(keyexpr.learner_info(ns, lid), self._on_info) if info else None
            )
            self._results = self.session.declare_subscriber(keyexpr.learner_step_results(ns, lid))
            self._errors = self.session.declare_subscriber(
                keyexpr.learner_step_errors(ns, lid), self._on_step_error
            )
            self._tokens = live.declare_subscriber(keyexpr.worker_tokens(ns), self._on_token, history=True)
            self._goodbyes = self.session.declare_subscriber(keyexpr.worker_goodbyes(ns), self._on_goodbye)
        except BaseException:
            self.session.close()
            raise
        self._stop = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, name="lookout-step-watchdog", daemon=True)
        self._watchdog.start()
        _OPEN.add(self)

    # ----------------------------------------------------------------- callbacks (zenoh threads)
    def _event(self) -> None:
        self.events += 1
        if self._deadline is not None:
            self.wake()

    def _on_token(self, sample: zenoh.Sample) -> None:
        wid = keyexpr.parse_worker_token(self.namespace, str(sample.key_expr))
        if wid is None:
            return
        with self._lock:
            if sample.kind == zenoh.SampleKind.DELETE:
                self._worker_zids.pop(wid, None)
                self._alive.discard(wid)
                self._departed.add(wid)
                said = self._goodbyes_said.pop(wid, None)
                self._lost[wid] = f"it said goodbye ({said})" if said else "its liveliness token disappeared"
            else:
                # A loss stays reported until take_lost(): a worker whose token is back before
                # the learner looked (restarted under the same id) no longer has our sessions.
                self._alive.add(wid)
                self._departed.discard(wid)
                self._joined.add(wid)
        self._event()

    def _on_goodbye(self, sample: zenoh.Sample) -> None:
        try:
            bye = wire.decode(sample.payload.to_bytes(), wire.MessageKind.Goodbye)
        except DecodeError as err:
            log.warning("ignoring a malformed goodbye on %s: %s", sample.key_expr, err)
            return
        key_wid = keyexpr.parse_worker_goodbye(self.namespace, str(sample.key_expr))
        if key_wid is None or bye.worker_id != key_wid:
            self.foreign_messages += 1
            log.warning("ignoring a goodbye naming worker %.64r published on %s", bye.worker_id, sample.key_expr)
            return
        with self._lock:
            self._goodbyes_said[bye.worker_id] = bye.reason[:200]
        timer = threading.Timer(GOODBYE_CONFIRM_S, self._confirm_goodbye, (bye.worker_id,))
        timer.daemon = True
        timer.start()

    def _confirm_goodbye(self, wid: str) -> None:
        """A goodbye is only a hint: a worker whose token is still there after it did not say
        it (a real one withdraws its token right after); counted and forgotten."""
        if self._closed:
            return
        try:
            still_there = wid in self._query_tokens(keyexpr.worker_token(self.namespace, wid), keyexpr.parse_worker_token, 1.0)
        except zenoh.ZError:
            return
        with self._lock:
            if not still_there or self._goodbyes_said.pop(wid, None) is None:
                return
        self.foreign_messages += 1
        log.warning(">> [learner] ignoring a goodbye published for worker %s, whose liveliness token is still there", wid)

    def _on_step_error(self, sample: zenoh.Sample) -> None:
        parts = keyexpr.parse_session_key(self.namespace, str(sample.key_expr))
        if parts is None or parts[1] != self.learner_id:
            self.foreign_messages += 1
            return
        wid, _, key_sid, _ = parts
        keyed = self._keys.get((wid, key_sid))
        try:
            if keyed is None:
                raise Unauthenticated(f"a step error for session {key_sid}, which this learner has not opened on {wid}")
            err, seq = keyed[0].open(sample.payload.to_bytes(), wire.MessageKind.StepError)
        except Unauthenticated:
            # The worker's refusal of a session it does not have cannot be sealed: the step's
            # deadline finds that out; a forger's cannot be told from it.
            self.foreign_messages += 1
            return
        except DecodeError as decode_err:
            log.warning("ignoring a malformed step error from worker %s: %s", wid, decode_err)
            return
        if err.session_id != key_sid or err.seq != seq:
            self.foreign_messages += 1
            return
        self._step_errors.append((wid, err))
        self._event()

    def _on_info(self, query: zenoh.Query) -> None:
        assert self._info is not None
        try:
            payload = wire.encode(self._info())
        except Exception as err:  # noqa: BLE001 - a status query must never break the learner
            log.warning("could not describe this learner for an info query: %s", err)
            query.reply_err(f"learner {self.learner_id} could not describe itself: {err}")
            return
        query.reply(keyexpr.learner_info(self.namespace, self.learner_id), payload)

    def _watch(self) -> None:
        while not self._stop.wait(WATCHDOG_PERIOD_S):
            if self._meter is not None:
                self._meter.sample(time.monotonic())
            deadline = self._deadline
            if deadline is not None and not self._woken and time.monotonic() >= deadline:
                self._woken = True
                self.wake()

    # ----------------------------------------------------------------- events (learner thread)
    def take_lost(self) -> dict[str, str]:
        """Workers lost since the last call, with the reason."""
        with self._lock:
            lost, self._lost = self._lost, {}
        return lost

    def take_joined(self) -> set[str]:
        """Workers that declared a liveliness token (joined or came back) since the last call."""
        with self._lock:
            joined, self._joined = self._joined, set()
        return joined

    def alive(self) -> set[str]:
        """Worker ids whose liveliness token is present."""
        with self._lock:
            return set(self._alive)

    def departed(self) -> set[str]:
        """Workers that said goodbye or lost their token and have not declared one again:
        never placed on, even while their info queryable still answers."""
        with self._lock:
            return set(self._departed)

    def take_step_errors(self) -> list[tuple[str, wire.StepError]]:
        """Step errors received since the last call, as ``(worker_id, error)``."""
        out = []
        while self._step_errors:
            out.append(self._step_errors.popleft())
        return out

    # ----------------------------------------------------------------- data plane
    def arm(self, deadline: float) -> None:
        """Wake :meth:`recv` at ``deadline`` (monotonic seconds) if it is still blocked."""
        self._woken = False
        self._deadline = deadline

    def disarm(self) -> None:
        self._deadline = None

    def wake(self) -> None:
        """Makes a blocked :meth:`recv` return ``b""``. The wake-up stays in this session: no
        other peer sees it, and an access control need not let it out."""
        if not self._closed:
            self.session.put(self._wake_key, b"", allowed_destination=zenoh.Locality.SESSION_LOCAL)

    def recv(self) -> tuple[str, bytes]:
        """The next step result as ``(key, payload)`` (blocking); an empty payload is a
        wake-up, not a message."""
        sample = self._results.recv()
        return str(sample.key_expr), sample.payload.to_bytes()

    def publisher(self, worker_id: str, session_id: int) -> zenoh.Publisher:
        """The publisher of a session's step requests."""
        key = keyexpr.step_actions(self.namespace, worker_id, self.learner_id, session_id)
        return self.session.declare_publisher(key)

    # ----------------------------------------------------------------- discovery and control
    def worker_tokens(self, timeout_s: float) -> set[str]:
        """Worker ids with a liveliness token, by a liveliness query."""
        return self._query_tokens(keyexpr.worker_tokens(self.namespace), keyexpr.parse_worker_token, timeout_s)

    def worker_infos(self, timeout_s: float, worker_id: str | None = None) -> list[wire.WorkerInfo | DecodeError]:
        """Every worker's ``WorkerInfo`` (or why its reply did not decode), or only
        ``worker_id``'s (workers answer on the key queried, so only then is an undecodable
        reply known to be that worker's).

        Every worker is asked by one wildcard query; when fewer replies come back than worker
        tokens are alive, each silent worker with a token is then asked on its own key within
        what is left of ``timeout_s``. That is how workers are found through an access control
        that lets a worker answer only on its own keys (``lookout acl``): it drops a worker's
        answer to the wildcard query, which comes on the key queried.

        An info counts only from the worker it names: on the key queried or that worker's own
        info key (``worker_id``'s when one is asked for), and from the Zenoh peer that first
        answered as that worker, the rule of control replies. Others are counted in
        :attr:`foreign_messages` and left out."""
        ns = self.namespace
        if worker_id:
            return self._worker_infos_of([worker_id], timeout_s)
        deadline = time.monotonic() + timeout_s
        key = keyexpr.worker_infos(ns)
        replies = list(self.session.get(key, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE))
        out = [info for reply in replies if (info := self._worker_info(key, None, reply)) is not None]
        alive = self.alive()
        silent = alive - {i.worker_id for i in out if isinstance(i, wire.WorkerInfo)}
        left = deadline - time.monotonic()
        if silent and sum(r.ok is not None for r in replies) < len(alive) and left >= MIN_INFO_FALLBACK_S:
            out += self._worker_infos_of(sorted(silent), left)
        return out

    def _worker_infos_of(self, worker_ids: Sequence[str], timeout_s: float) -> list[wire.WorkerInfo | DecodeError]:
        """The info replies of ``worker_ids``, each asked on its own key, all at once."""
        ns = self.namespace
        asked = [
            (wid, keyexpr.worker_info(ns, wid),
             self.session.get(keyexpr.worker_info(ns, wid), timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE))
            for wid in worker_ids
        ]
        return [info for wid, key, replies in asked for reply in replies if (info := self._worker_info(key, wid, reply)) is not None]

    def _worker_info(self, key: str, worker_id: str | None, reply: zenoh.Reply) -> wire.WorkerInfo | DecodeError | None:
        """What an info reply to a query on ``key`` (asked of ``worker_id``, or of all) counts
        as: the info, why it did not decode, or ``None`` (an error reply, or not from the
        worker it names: counted in :attr:`foreign_messages`)."""
        if reply.ok is None:
            log.warning("a worker info query failed: %s", _err_text(reply))
            return None
        reply_key = str(reply.ok.key_expr)
        try:
            info = wire.decode(reply.ok.payload.to_bytes(), wire.MessageKind.WorkerInfo)
        except DecodeError as err:
            if worker_id is not None and not (reply_key == key and self._pinned(worker_id, reply)):
                return None
            return with_peer(err, reply_key)
        wid = info.worker_id
        try:
            keyexpr.validate_segment(wid)
        except ValueError:
            wid = ""
        named = bool(wid) and (worker_id is None or wid == worker_id)
        if not named or reply_key not in (key, keyexpr.worker_info(self.namespace, wid)):
            self.foreign_messages += 1
            log.warning(">> [learner] ignoring an info reply naming worker %.64r on %s", info.worker_id, reply_key)
            return None
        return info if self._pinned(wid, reply) else None

    def learner_tokens(self, timeout_s: float) -> set[str]:
        """Learner ids with a liveliness token, by a liveliness query."""
        return self._query_tokens(keyexpr.learner_tokens(self.namespace), keyexpr.parse_learner_token, timeout_s)

    def learner_infos(self, timeout_s: float, learner_id: str | None = None) -> list[wire.LearnerInfo | DecodeError]:
        """Every learner's ``LearnerInfo`` (or why its reply did not decode), one query, or
        only ``learner_id``'s; learners of releases without the info queryable do not answer."""
        ns = self.namespace
        key = keyexpr.learner_info(ns, learner_id) if learner_id else keyexpr.learner_infos(ns)
        return self._query_infos(key, lambda payload: wire.decode(payload, wire.MessageKind.LearnerInfo), "learner", timeout_s)

    def _query_tokens(self, key: str, parse: Callable[[str, str], str | None], timeout_s: float) -> set[str]:
        """The ids ``parse`` finds in the liveliness tokens under ``key``."""
        found = set()
        for reply in self.session.liveliness().get(key, timeout=timeout_s):
            if reply.ok is not None:
                peer_id = parse(self.namespace, str(reply.ok.key_expr))
                if peer_id is not None:
                    found.add(peer_id)
        return found

    def _query_infos(self, key: str, decode: Callable[[bytes], T], what: str, timeout_s: float) -> list[T | DecodeError]:
        """The decoded replies of an info query on ``key`` (or why each did not decode)."""
        out: list[T | DecodeError] = []
        replies = self.session.get(key, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE)
        for reply in replies:
            if reply.ok is None:
                log.warning("a %s info query failed: %s", what, _err_text(reply))
                continue
            try:
                out.append(decode(reply.ok.payload.to_bytes()))
            except DecodeError as err:
                out.append(with_peer(err, str(reply.ok.key_expr)))
        return out

    def control_many(
        self,
        requests: Sequence[tuple[str, wire.ControlRequest]],
        timeout_s: float,
        on_result: Callable[[Any], None] = lambda result: None,
    ) -> list[wire.ControlReply | WorkerTimeout | WorkerErrorReply | DecodeError]:
        """Sends every ``(worker_id, request)`` at once, then collects the replies in order,
        handing each result to ``on_result`` as it is collected (a progress line of long
        requests).

        A reply that is a Zenoh error becomes a :class:`WorkerErrorReply`, no reply a
        :class:`WorkerTimeout`, an undecodable one its :class:`DecodeError`; a lookout
        ``ControlReply::Error`` is returned as the :class:`ErrorReply` value it is. A worker
        that answers ``Busy`` (too many control requests in flight) is asked again after a
        short, growing pause, until ``timeout_s`` has passed.
        """
        results = self._control_once(requests, timeout_s, on_result)
        deadline, pause_s = time.monotonic() + timeout_s, BUSY_RETRY_FIRST_S
        while True:
            busy = [i for i, r in enumerate(results) if isinstance(r, wire.ErrorReply) and r.code == wire.ErrorCode.Busy]
            if not busy or time.monotonic() + pause_s >= deadline:
                return results
            time.sleep(pause_s)
            pause_s = min(2 * pause_s, BUSY_RETRY_MAX_S)
            again = self._control_once([requests[i] for i in busy], max(0.1, deadline - time.monotonic()), on_result)
            for i, result in zip(busy, again, strict=True):
                results[i] = result

    # ----------------------------------------------------------------- session keys
    def key_share(self, session_id: int) -> bytes:
        """Starts the key exchange of session ``session_id``'s ``Open``: the share its
        ``OpenRequest`` carries (the ``Opened`` reply ends it, in :meth:`control_many`)."""
        handshake = self._handshakes[session_id] = wire.Handshake()
        return handshake.share

    def session_key(self, worker_id: str, session_id: int) -> wire.SessionKey:
        """The key of a session opened on ``worker_id``."""
        return self._keys[(worker_id, session_id)][0]

    def _sealed(self, wid: str, req: wire.ControlRequest) -> tuple[bytes, int | None]:
        """The payload of ``req``, sealed with its session's key and next control seq when it
        acts on a session (with that seq), else as encoded (``None``)."""
        payload = wire.encode(req)
        keyed = self._keys.get((wid, req.session_id)) if isinstance(req, SESSION_REQUESTS) else None
        if keyed is None:
            return payload, None
        keyed[1] += 1
        return keyed[0].seal(payload, keyed[1]), keyed[1]

    def _reply(self, wid: str, req: wire.ControlRequest, seq: int | None, payload: bytes) -> wire.ControlReply:
        """The reply in ``payload`` to ``req`` (sent with control seq ``seq``), when it is the
        worker's: raises :class:`Unauthenticated` for one that is not sealed as it must be."""
        if isinstance(req, wire.OpenRequest) and req.session_id in self._handshakes:
            try:
                refusal = wire.decode(payload, wire.MessageKind.ControlReply)
            except DecodeError:
                refusal = None  # sealed, as an Opened reply is
            if isinstance(refusal, wire.ErrorReply):
                return refusal  # a refusal of an Open has no key to be sealed with
            opened, key = self._handshakes[req.session_id].opened(payload)
            self._keys[(wid, req.session_id)] = [key, 0]
            return opened
        if seq is None:
            return wire.decode(payload, wire.MessageKind.ControlReply)
        reply, sealed_seq = self._keys[(wid, req.session_id)][0].open(payload, wire.MessageKind.ControlReply)
        if sealed_seq != seq:
            raise Unauthenticated(f"a reply sealed with control seq {sealed_seq}, not {seq}: a replay")
        if isinstance(req, wire.CloseRequest) and isinstance(reply, wire.Closed):
            self._keys.pop((wid, req.session_id), None)
        return reply

    def _control_once(
        self,
        requests: Sequence[tuple[str, wire.ControlRequest]],
        timeout_s: float,
        on_result: Callable[[Any], None] = lambda result: None,
    ) -> list[wire.ControlReply | WorkerTimeout | WorkerErrorReply | DecodeError]:
        handlers, seqs = [], []
        for wid, req in requests:
            key = keyexpr.worker_control(self.namespace, wid)
            payload, seq = self._sealed(wid, req)
            seqs.append(seq)
            handlers.append(
                self.session.get(key, payload=payload, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE)
            )
        results: list[wire.ControlReply | WorkerTimeout | WorkerErrorReply | DecodeError] = []
        for (wid, req), seq, handler in zip(requests, seqs, handlers, strict=True):
            what = type(req).__name__
            result: wire.ControlReply | WorkerTimeout | WorkerErrorReply | DecodeError
            result = WorkerTimeout(wid, what, timeout_s)
            for reply in handler:
                if not self._from_worker(wid, keyexpr.worker_control(self.namespace, wid), reply):
                    continue
                if reply.ok is None:
                    result = WorkerErrorReply(wid, what, "zenoh", _err_text(reply))
                    break
                try:
                    result = self._reply(wid, req, seq, reply.ok.payload.to_bytes())
                except Unauthenticated:
                    self.foreign_messages += 1
                    log.warning(">> [learner] ignoring a %s reply on worker %s's key not sealed with the session's key", what, wid)
                    continue
                except DecodeError as err:
                    result = with_peer(err, f"worker {wid}")
                break
            if isinstance(req, wire.OpenRequest) and not _busy(result):
                self._handshakes.pop(req.session_id, None)
            results.append(result)
            on_result(result)
        return results

    def _from_worker(self, wid: str, key: str, reply: zenoh.Reply) -> bool:
        """Whether ``reply`` to a query on ``key`` comes from worker ``wid``: on that key, and
        from the Zenoh peer that answered first as that worker (another peer answering as it is
        counted in :attr:`foreign_messages` and ignored)."""
        if reply.ok is not None and str(reply.ok.key_expr) != key:
            self.foreign_messages += 1
            return False
        return self._pinned(wid, reply)

    def _pinned(self, wid: str, reply: zenoh.Reply) -> bool:
        """Whether ``reply`` comes from the Zenoh peer (its session's Zenoh id) that first
        answered as worker ``wid``, pinning its peer when none has; a reply from another peer
        is counted in :attr:`foreign_messages`."""
        zid = str(reply.replier_id.zid) if reply.replier_id is not None else ""
        with self._lock:
            pinned = self._worker_zids.setdefault(wid, zid)
        if zid and pinned and zid != pinned:
            self.foreign_messages += 1
            log.warning(">> [learner] ignoring a reply from peer %s answering as worker %s (the worker is %s)", zid, wid, pinned)
            return False
        return True

    def close(self) -> None:
        """Stops the watchdog, undeclares everything and closes the session, waiting at most
        :data:`SESSION_CLOSE_TIMEOUT_S` for Zenoh; never raises for a peer that hangs.
        Idempotent."""
        if self._closed:
            return
        self._closed = True
        _OPEN.discard(self)
        self._deadline = None
        self._stop.set()
        self._watchdog.join(timeout=1.0)
        entities = (self._goodbyes, self._tokens, self._errors, self._results, self._info_queryable, self._token)
        for entity in (e for e in entities if e is not None):
            try:
                entity.undeclare()
            except Exception as err:  # noqa: BLE001 - closing must not fail half way
                log.debug("undeclare failed while closing: %s", err)
        closer = threading.Thread(target=self._close_session, name="lookout-zenoh-close", daemon=True)
        closer.start()
        closer.join(SESSION_CLOSE_TIMEOUT_S)
        if closer.is_alive():
            log.warning(
                ">> [learner] the Zenoh session did not close within %g s (a peer that accepts "
                "connections but does not answer, e.g. a stopped worker); it finishes in the background",
                SESSION_CLOSE_TIMEOUT_S,
            )

    def _close_session(self) -> None:
        try:
            self.session.close()
        except zenoh.ZError as err:
            log.warning(">> [learner] the Zenoh session did not close cleanly: %s", err)


def _busy(result: object) -> bool:
    """Whether ``result`` is a worker's ``Busy`` (the request is sent again)."""
    return isinstance(result, wire.ErrorReply) and result.code == wire.ErrorCode.Busy


def with_peer(err: DecodeError, peer: str) -> DecodeError:
    """``err`` naming the peer it came from."""
    if isinstance(err, ProtocolVersionMismatch):
        return ProtocolVersionMismatch(err.ours, err.theirs, peer=peer)
    err.add_note(f"received from {peer}")
    return err


def _err_text(reply: zenoh.Reply) -> str:
    err = reply.err
    if err is None:
        return "unknown error"
    return err.payload.to_bytes().decode("utf-8", errors="replace")
