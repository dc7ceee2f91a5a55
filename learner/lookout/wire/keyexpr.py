"""Every Zenoh key expression the learner uses, as a function: the Python mirror of
``proto/src/keyexpr.rs`` (same names, same shapes; a test checks them against the Rust docs
table). No other Python module spells a key.

All keys live under ``lookout/<ns>/``; ``<ns>``, worker ids and learner ids must pass
:func:`validate_segment`.
"""

from __future__ import annotations

import re

ROOT = "lookout"
DEFAULT_NAMESPACE = "default"
_SEGMENT = re.compile(r"[A-Za-z0-9_.\-]+")
_ALLOWED = "use only ASCII letters, digits, '_', '-' and '.'"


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


def step_actions(ns: str, worker_id: str, learner_id: str, session_id: int) -> str:
    """``lookout/<ns>/worker/<wid>/session/<lid>/<sid>/actions``: where the learner publishes."""
    return _key(ns, "worker", worker_id, "session", learner_id, str(session_id), "actions")


def step_actions_all(ns: str, worker_id: str) -> str:
    """``lookout/<ns>/worker/<wid>/session/*/*/actions``."""
    return _key(ns, "worker", worker_id, "session", "*", "*", "actions")


def step_results(ns: str, worker_id: str, learner_id: str, session_id: int) -> str:
    """``lookout/<ns>/worker/<wid>/session/<lid>/<sid>/results``: where a worker answers."""
    return _key(ns, "worker", worker_id, "session", learner_id, str(session_id), "results")


def step_errors(ns: str, worker_id: str, learner_id: str, session_id: int) -> str:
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


def robot_state(ns: str, robot_id: str) -> str:
    """``lookout/<ns>/robot/<rid>/state``: a robot's world-model state (the deploy node reads it)."""
    return _key(ns, "robot", robot_id, "state")


def neck_goal(ns: str, robot_id: str) -> str:
    """``lookout/<ns>/robot/<rid>/neck_goal``: the head-behaviour node's neck joint goals."""
    return _key(ns, "robot", robot_id, "neck_goal")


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
