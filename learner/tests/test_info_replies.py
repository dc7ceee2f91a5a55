"""A worker's info reply counts only when it comes from the worker it names: on the key queried
or that worker's own info key, from the Zenoh peer that first answered as that worker (the
trust-on-first-use rule of control replies, one pin for both). And a worker that answers only
on its own info key, as an access control built by ``lookout acl`` lets it, is still found.

The learner's ``Transport`` connects to a fake worker and to an impostor, a second Zenoh
session listening on an endpoint of its own (peers do not route for each other)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterator

import pytest
import zenoh

from lookout.client.transport import Transport, make_config
from lookout import wire
from lookout.wire import keyexpr
from lookout_test_support import free_port, loopback_config

#: What the impostor claims: a worker with more free slots than any.
IMPOSTOR_FREE_SLOTS = 999
TIMEOUT_S = 2.0
#: How long a declaration may take to reach the other side, seconds.
PROPAGATION_S = 5.0


def info(worker_id: str, free_slots: int) -> wire.WorkerInfo:
    return wire.WorkerInfo(
        worker_id, "0.0.0-test", wire.PROTOCOL_VERSION, "host", 1, 1000, free_slots, ["pattern_base"], [], "", [], "", 0, 0, 0.0, 0, 0, 0, 1.0
    )


class Peer:
    """A Zenoh session listening on a free loopback port, whose queryables count their queries."""

    def __init__(self) -> None:
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        config = zenoh.Config()
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("listen/endpoints", json.dumps([self.endpoint]))
        self.session = zenoh.open(config)
        self.entities: list = []
        self.queries = 0

    def answer(self, key: str, payload: bytes, reply_key: str | None = None, only_on: str | None = None) -> None:
        """A queryable on ``key`` answering ``payload`` on ``reply_key`` (default: the key
        queried); with ``only_on``, only queries on exactly that key are answered (as an
        access control drops a worker's answer on a wildcard key)."""

        def on_query(query: zenoh.Query) -> None:
            self.queries += 1
            if only_on is None or str(query.key_expr) == only_on:
                query.reply(reply_key or query.key_expr, payload)

        self.entities.append(self.session.declare_queryable(key, on_query))

    def token(self, key: str) -> None:
        self.entities.append(self.session.liveliness().declare_token(key))

    def close(self) -> None:
        for entity in self.entities:
            entity.undeclare()
        self.session.close()


@pytest.fixture
def peers(fake_workers) -> Iterator[tuple[object, Peer, Transport]]:
    """``(real worker w0, impostor, learner transport)``; the transport has pinned w0 by one
    info query before the impostor declares anything."""
    worker = fake_workers(worker_id="w0")
    impostor = Peer()
    ns = fake_workers.namespace
    transport = Transport(ns, "l1", make_config(loopback_config([worker_endpoint(fake_workers), impostor.endpoint])))
    try:
        wait_for(lambda: [i.worker_id for i in transport.worker_infos(TIMEOUT_S, "w0")] == ["w0"], "w0's info")
        assert transport.foreign_messages == 0 and "w0" in transport._worker_zids
        yield worker, impostor, transport
    finally:
        transport.close()
        impostor.close()


def worker_endpoint(fake_workers) -> str:
    (endpoint,) = fake_workers.endpoints
    return endpoint


def wait_for(condition: Callable[[], bool], what: str, timeout_s: float = PROPAGATION_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"no {what} within {timeout_s} s"
        time.sleep(0.05)


def heard(impostor: Peer, ask: Callable[[], list], expected: list[tuple[str, int]]) -> None:
    """Asks until the impostor's queryables were reached (its declarations take a moment to
    arrive), checking every answer against ``expected``."""

    def once() -> bool:
        before = impostor.queries
        assert infos(ask()) == expected
        return impostor.queries > before

    wait_for(once, "query reaching the impostor")


def infos(answers: list) -> list[tuple[str, int]]:
    return sorted((a.worker_id, a.free_slots) for a in answers if isinstance(a, wire.WorkerInfo))


def test_an_impostor_answering_as_a_known_worker_is_not_counted(peers) -> None:
    worker, impostor, transport = peers
    ns = transport.namespace
    fake = wire.encode(info("w0", IMPOSTOR_FREE_SLOTS))
    impostor.answer(keyexpr.worker_infos(ns), fake)
    impostor.answer(keyexpr.worker_info(ns, "w0"), fake, reply_key=keyexpr.worker_info(ns, "w0"))
    real = [("w0", worker.free_slots())]
    before = transport.foreign_messages
    heard(impostor, lambda: transport.worker_infos(TIMEOUT_S), real)
    heard(impostor, lambda: transport.worker_infos(TIMEOUT_S, "w0"), real)
    assert transport.foreign_messages >= before + 2, "the impostor's answers are counted as foreign"


def test_the_pin_of_an_info_reply_holds_for_control_replies(peers) -> None:
    _, impostor, transport = peers
    ns = transport.namespace
    impostor.answer(keyexpr.worker_control(ns, "w0"), wire.encode(wire.ErrorReply(wire.ErrorCode.Internal, "impostor")))
    close = [("w0", wire.CloseRequest("l1", 1, bytes(16)))]
    before = transport.foreign_messages

    def once() -> bool:
        """Always the real worker's answer; true once the impostor's came first (and was
        counted): the learner takes the first acceptable reply and looks at no later one."""
        (reply,) = transport.control_many(close, TIMEOUT_S)
        assert isinstance(reply, wire.ErrorReply) and reply.code == wire.ErrorCode.UnknownSession, reply
        return transport.foreign_messages > before

    wait_for(once, "impostor's control reply arriving first")
    assert impostor.queries >= 1


def test_an_info_naming_another_worker_than_its_key_is_not_counted(peers) -> None:
    worker, impostor, transport = peers
    ns = transport.namespace
    # On w9's key, naming w0 (pinned to the real one) and, on a wildcard, naming a bad id.
    impostor.answer(keyexpr.worker_info(ns, "w9"), wire.encode(info("w0", IMPOSTOR_FREE_SLOTS)))
    impostor.answer(keyexpr.worker_infos(ns), wire.encode(info("w9/../x", IMPOSTOR_FREE_SLOTS)))
    before = transport.foreign_messages
    heard(impostor, lambda: transport.worker_infos(TIMEOUT_S, "w9"), [])
    heard(impostor, lambda: transport.worker_infos(TIMEOUT_S), [("w0", worker.free_slots())])
    assert transport.foreign_messages >= before + 3


def test_an_unpinned_worker_is_pinned_by_its_first_info_reply(peers) -> None:
    _, impostor, transport = peers
    ns = transport.namespace
    impostor.answer(keyexpr.worker_info(ns, "w7"), wire.encode(info("w7", 3)))
    wait_for(lambda: infos(transport.worker_infos(TIMEOUT_S, "w7")) == [("w7", 3)], "w7's info")
    assert transport._worker_zids["w7"] == str(impostor.session.info.zid())


def test_a_worker_answering_only_on_its_own_key_is_found(peers) -> None:
    """As through ``lookout acl``'s access control: the wildcard query gets no answer from w5,
    so the learner asks each worker with a token and no answer on its own key."""
    worker, impostor, transport = peers
    ns = transport.namespace
    own = keyexpr.worker_info(ns, "w5")
    impostor.answer(own, wire.encode(info("w5", 4)), reply_key=own, only_on=own)
    impostor.token(keyexpr.worker_token(ns, "w5"))
    wait_for(lambda: "w5" in transport.alive(), "w5's token")

    def reaches_w5() -> bool:
        transport.worker_infos(TIMEOUT_S)
        return impostor.queries > 0

    wait_for(reaches_w5, "query reaching w5")
    before = impostor.queries
    assert infos(transport.worker_infos(TIMEOUT_S)) == [("w0", worker.free_slots()), ("w5", 4)]
    assert impostor.queries == before + 2, "one wildcard query, then one on w5's own key"
