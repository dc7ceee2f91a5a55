"""Every Zenoh key expression the learner uses, as a function: the Python mirror of
``proto/src/keyexpr.rs`` (same names, same shapes; a test checks them against the Rust docs
table). No other Python module spells a key.

All keys live under ``lookout/<ns>/``; ``<ns>``, worker ids and learner ids must pass
:func:`validate_segment`. An id (or session id) given as :data:`ANY` makes the key the pattern
of every such key; :func:`worker_uses` and :func:`learner_uses` say, that way, which keys a
worker and a learner send and receive on (``lookout acl`` builds Zenoh access control from
them, :mod:`lookout.commands.acl`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "lookout"
DEFAULT_NAMESPACE = "default"
_SEGMENT = re.compile(r"[A-Za-z0-9_.\-]+")
_ALLOWED = "use only ASCII letters, digits, '_', '-' and '.'"
#: One chunk of any value (Zenoh's ``*``), in place of an id: the key becomes a pattern. Never
#: a valid id (:func:`validate_segment` refuses it).
ANY = "*"


def validate_segment(segment: str) -> str:
    """Returns ``segment`` if it is one non-empty key chunk of ``[A-Za-z0-9_.-]``, else raises
    ``ValueError`` naming the first bad character."""
    if not segment:
        raise ValueError(f"empty namespace or id: it must be at least one character ({_ALLOWED})")
    if not _SEGMENT.fullmatch(segment):
        bad = next(c for c in segment if not _SEGMENT.fullmatch(c))
        raise ValueError(
            f"invalid namespace or id {segment!r}: character {bad!r} is not allowed ({_ALLOWED})"
        )
    return segment


def _key(ns: str, *rest: str) -> str:
    return "/".join((ROOT, ns, *rest))


def namespace_all(ns: str) -> str:
    """``lookout/<ns>/**``."""
    return _key(ns, "**")


def worker_token(ns: str, worker_id: str) -> str:
    """``lookout/<ns>/worker/<wid>``: a worker's liveliness token."""
    return _key(ns, "worker", worker_id)


def worker_tokens(ns: str) -> str:
    """``lookout/<ns>/worker/*``: every worker's liveliness token."""
    return _key(ns, "worker", "*")


def worker_info(ns: str, worker_id: str) -> str:
    """``lookout/<ns>/worker/<wid>/info``: a worker's info queryable."""
    return _key(ns, "worker", worker_id, "info")


def worker_infos(ns: str) -> str:
    """``lookout/<ns>/worker/*/info``: every worker's info queryable."""
    return _key(ns, "worker", "*", "info")


def worker_control(ns: str, worker_id: str) -> str:
    """``lookout/<ns>/worker/<wid>/control``: a worker's control queryable."""
    return _key(ns, "worker", worker_id, "control")


def worker_goodbye(ns: str, worker_id: str) -> str:
    """``lookout/<ns>/worker/<wid>/goodbye``."""
    return _key(ns, "worker", worker_id, "goodbye")


def worker_goodbyes(ns: str) -> str:
    """``lookout/<ns>/worker/*/goodbye``: every worker's goodbye."""
    return _key(ns, "worker", "*", "goodbye")


def step_actions(ns: str, worker_id: str, learner_id: str, session_id: int | str) -> str:
    """``lookout/<ns>/worker/<wid>/session/<lid>/<sid>/actions``: where the learner publishes."""
    return _key(ns, "worker", worker_id, "session", learner_id, str(session_id), "actions")


def step_actions_all(ns: str, worker_id: str) -> str:
    """``lookout/<ns>/worker/<wid>/session/*/*/actions``."""
    return _key(ns, "worker", worker_id, "session", "*", "*", "actions")


def step_results(ns: str, worker_id: str, learner_id: str, session_id: int | str) -> str:
    """``lookout/<ns>/worker/<wid>/session/<lid>/<sid>/results``: where a worker answers."""
    return _key(ns, "worker", worker_id, "session", learner_id, str(session_id), "results")


def step_errors(ns: str, worker_id: str, learner_id: str, session_id: int | str) -> str:
    """``lookout/<ns>/worker/<wid>/session/<lid>/<sid>/errors``."""
    return _key(ns, "worker", worker_id, "session", learner_id, str(session_id), "errors")


def learner_step_results(ns: str, learner_id: str) -> str:
    """``lookout/<ns>/worker/*/session/<lid>/*/results``: the learner's one result subscription."""
    return _key(ns, "worker", "*", "session", learner_id, "*", "results")


def learner_step_errors(ns: str, learner_id: str) -> str:
    """``lookout/<ns>/worker/*/session/<lid>/*/errors``: the learner's one error subscription."""
    return _key(ns, "worker", "*", "session", learner_id, "*", "errors")


def learner_token(ns: str, learner_id: str) -> str:
    """``lookout/<ns>/learner/<lid>``: the learner's liveliness token."""
    return _key(ns, "learner", learner_id)


def learner_tokens(ns: str) -> str:
    """``lookout/<ns>/learner/*``."""
    return _key(ns, "learner", "*")


def learner_info(ns: str, learner_id: str) -> str:
    """``lookout/<ns>/learner/<lid>/info``: a learner's info queryable (``lookout status``)."""
    return _key(ns, "learner", learner_id, "info")


def learner_infos(ns: str) -> str:
    """``lookout/<ns>/learner/*/info``: every learner's info queryable."""
    return _key(ns, "learner", "*", "info")


def parse_worker_goodbye(ns: str, key: str) -> str | None:
    """The worker id of a :func:`worker_goodbye` key of namespace ``ns``; ``None`` otherwise."""
    chunks = key.split("/")
    if len(chunks) != 5 or chunks[:3] != [ROOT, ns, "worker"] or chunks[4] != "goodbye":
        return None
    return chunks[3] if _SEGMENT.fullmatch(chunks[3]) else None


def parse_session_key(ns: str, key: str) -> tuple[str, str, int, str] | None:
    """``(worker_id, learner_id, session_id, channel)`` of a session key of namespace ``ns``
    (``.../worker/<wid>/session/<lid>/<sid>/<channel>``); ``None`` for any other key."""
    chunks = key.split("/")
    if len(chunks) != 8 or chunks[:3] != [ROOT, ns, "worker"] or chunks[4] != "session":
        return None
    wid, lid, sid, channel = chunks[3], chunks[5], chunks[6], chunks[7]
    if not (_SEGMENT.fullmatch(wid) and _SEGMENT.fullmatch(lid) and sid.isdigit() and len(sid) <= 20):
        return None
    return wid, lid, int(sid), channel


def _parse_token(ns: str, kind: str, key: str) -> str | None:
    chunks = key.split("/")
    if len(chunks) != 4 or chunks[:3] != [ROOT, ns, kind]:
        return None
    return chunks[3] if _SEGMENT.fullmatch(chunks[3]) else None


def parse_worker_token(ns: str, key: str) -> str | None:
    """The worker id of a :func:`worker_token` key of namespace ``ns``; ``None`` otherwise."""
    return _parse_token(ns, "worker", key)


def parse_learner_token(ns: str, key: str) -> str | None:
    """The learner id of a :func:`learner_token` key of namespace ``ns``; ``None`` otherwise."""
    return _parse_token(ns, "learner", key)


# --------------------------------------------------------------------------- who uses which key
@dataclass(frozen=True)
class Uses:
    """The keys one worker or one learner uses, by the message names of Zenoh's access
    control (``put``, ``delete``, ``query``, ``reply``, ``declare_subscriber``,
    ``declare_queryable``, ``liveliness_token``, ``declare_liveliness_subscriber``,
    ``liveliness_query``).

    ``sends``: what it publishes, queries, answers and declares (the messages that enter Zenoh
    from it: the ``ingress`` flow of its link at the router). ``receives``: what Zenoh delivers
    to it (``egress``): samples its subscribers get, queries its queryables get, replies to its
    queries, and the declarations of the namespace (key expressions only, no payload). A key
    of a pattern covers the keys it includes, so each pattern names exactly what may pass."""

    sends: dict[str, tuple[str, ...]]
    receives: dict[str, tuple[str, ...]]


def _declarations(ns: str) -> dict[str, tuple[str, ...]]:
    """Every declaration of namespace ``ns``: each peer sees which keys the others subscribe
    to, answer on and hold tokens on (Zenoh's routing needs them; ids are public anyway)."""
    everything = (namespace_all(ns),)
    return {
        "declare_subscriber": everything,
        "declare_queryable": everything,
        "liveliness_token": everything,
        "declare_liveliness_subscriber": everything,
    }


def worker_uses(ns: str, worker_id: str) -> Uses:
    """What worker ``worker_id`` declares and sends (``sim-server/worker/src/zenoh_io.rs``):
    its token, its control and info queryables and their replies, its step subscriber, the
    step results, step errors and goodbye under its own id, and a liveliness subscriber on the
    learners' tokens. It receives the steps of its sessions and the queries on its queryables,
    wildcard info queries (``worker/*/info``) included. It answers those on the key queried,
    which names no worker, so they are not among its replies: through an access control built
    from this, a learner asks each worker's own ``worker/<wid>/info`` (the learner's
    ``Transport.worker_infos`` does)."""
    wid = worker_id
    control, info = worker_control(ns, wid), worker_info(ns, wid)
    return Uses(
        sends={
            "liveliness_token": (worker_token(ns, wid),),
            "declare_queryable": (control, info),
            "reply": (control, info),
            "declare_subscriber": (step_actions_all(ns, wid),),
            "declare_liveliness_subscriber": (learner_tokens(ns),),
            "put": (step_results(ns, wid, ANY, ANY), step_errors(ns, wid, ANY, ANY), worker_goodbye(ns, wid)),
        },
        receives={
            "put": (step_actions_all(ns, wid),),
            "query": (control, info, worker_infos(ns)),
            **_declarations(ns),
        },
    )


def learner_uses(ns: str, learner_id: str) -> Uses:
    """What learner ``learner_id`` declares and sends (``lookout.client.transport``): its token
    and info queryable, the step actions of its own sessions, subscriptions to its own step
    results and errors and to every worker's goodbye and token, control and info queries to
    any worker, info queries to any learner (``lookout status``). It receives its own step
    results and errors, goodbyes, the replies to its queries and the info queries of others."""
    lid = learner_id
    return Uses(
        sends={
            "liveliness_token": (learner_token(ns, lid),),
            "declare_queryable": (learner_info(ns, lid),),
            "reply": (learner_info(ns, lid),),
            "declare_subscriber": (learner_step_results(ns, lid), learner_step_errors(ns, lid), worker_goodbyes(ns)),
            "declare_liveliness_subscriber": (worker_tokens(ns),),
            "liveliness_query": (worker_tokens(ns), learner_tokens(ns)),
            "put": (step_actions(ns, ANY, lid, ANY),),
            "query": (worker_control(ns, ANY), worker_infos(ns), learner_infos(ns)),
        },
        receives={
            "put": (learner_step_results(ns, lid), learner_step_errors(ns, lid), worker_goodbyes(ns)),
            "reply": (worker_control(ns, ANY), worker_infos(ns), learner_infos(ns)),
            "query": (learner_info(ns, lid), learner_infos(ns)),
            **_declarations(ns),
        },
    )
