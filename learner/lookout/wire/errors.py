"""Every exception the learner raises, each with a message that says what to do.

Two families:

- :class:`DecodeError` and its subclasses: bytes from the network that are not the expected
  lookout message, one per ``lookout_proto::DecodeError`` variant (same names); the codec
  raises them with the Rust texts.
- :class:`LookoutError` subclasses for the distributed system: no workers, too little capacity,
  a worker's error reply, a refused or timed-out step.
"""

from __future__ import annotations


class LookoutError(Exception):
    """Base class of every lookout error."""


# --------------------------------------------------------------------------- wire decoding
class DecodeError(LookoutError, ValueError):
    """Bytes that are not the expected lookout message. The codec (``lookout._wire``, the Rust
    ``lookout_proto``) raises the subclass named after the ``lookout_proto::DecodeError``
    variant, with that variant's text, so a log line reads the same on both sides."""


class Truncated(DecodeError):
    """The payload ends before the message does."""


class BadMagic(DecodeError):
    """The payload does not start with ``b"LKT\\0"``."""


class ProtocolVersionMismatch(DecodeError):
    """The peer speaks another protocol version; names both, and the peer when known."""

    def __init__(self, ours: int, theirs: int, peer: str | None = None) -> None:
        self.ours = ours
        self.theirs = theirs
        self.peer = peer
        who = f" ({peer})" if peer else ""
        super().__init__(
            f"protocol version mismatch: this peer speaks v{ours}, the message{who} is "
            f"v{theirs} (run the same lookout release on the learner and every worker)"
        )


class UnknownKind(DecodeError):
    """The header's kind byte names no message, or one this codec does not decode (kinds 8 and
    9, a deployment node's input and output, are ``lookout-deploy``'s)."""


class WrongKind(DecodeError):
    """The payload holds another message than the one asked for."""


class Unauthenticated(DecodeError):
    """A message on a session whose seal is not its session's key's: forged, altered, replayed
    (a sequence number already used) or reflected by another peer, or of another session."""


class Malformed(DecodeError):
    """The body is not a valid encoding of the message (bad enum index, bool, UTF-8, ...), or
    its values cannot be used (spaces out of bounds, sizes that do not match)."""

    def __init__(self, what: str) -> None:
        super().__init__(f"malformed message body: {what}")


class TooLarge(DecodeError):
    """The payload, or a length inside it, exceeds ``MAX_MESSAGE_BYTES``."""


class TrailingBytes(DecodeError):
    """A complete message was decoded but bytes remain."""


# --------------------------------------------------------------------------- the system
class NoWorkersFound(LookoutError):
    """No worker answered in the namespace within the discovery timeout."""

    def __init__(self, namespace: str, timeout_s: float, detail: str = "") -> None:
        self.namespace = namespace
        self.timeout_s = timeout_s
        extra = f"; {detail}" if detail else ""
        super().__init__(
            f"no lookout workers found in namespace {namespace!r} within {timeout_s:g} s{extra} "
            f"(start one with `lookout-worker --namespace {namespace}` or `lookout workers start --namespace {namespace}`, or pass "
            "connect=['tcp/<host>:<port>'] / --connect to reach workers on other hosts)"
        )


class AccessRefused(LookoutError):
    """No step of the run was ever answered, though every worker it was placed on holds its
    liveliness token and answers info queries: an access control drops this learner's messages
    (its learner id is not its login's)."""

    def __init__(self, learner_id: str, workers: list[str], step_timeout_s: float) -> None:
        self.learner_id = learner_id
        self.workers = workers
        super().__init__(
            f"no step of this learner (id {learner_id!r}) was answered within {step_timeout_s:g} s, though "
            + (f"workers {', '.join(workers)} hold their liveliness tokens and answer queries" if len(workers) > 1
               else f"worker {workers[0]} holds its liveliness token and answers queries")
            + ": an access control (ACL, `lookout acl`) drops this learner's messages, which it allows only "
            "under the learner id of its login; start it with `--learner-id <the id of your login>` "
            "(ZenohVecEnv(learner_id=...)); see docs/security.md, \"Access control per identity\""
        )


class CapacityShort(LookoutError):
    """The workers of the namespace have fewer free env slots than the run needs."""

    def __init__(self, namespace: str, needed: int, free: int, waited_s: float) -> None:
        self.namespace = namespace
        self.needed = needed
        self.free = free
        self.waited_s = waited_s
        super().__init__(
            f"capacity short in namespace {namespace!r}: {needed} env slots needed, "
            f"{free} free on the workers found, after waiting {waited_s:g} s "
            "(start more workers, give them more slots, or ask for fewer envs)"
        )


class WorkerErrorReply(LookoutError):
    """A worker answered a control request with ``ControlReply::Error``."""

    def __init__(self, worker_id: str, request: str, code: str, message: str) -> None:
        self.worker_id = worker_id
        self.request = request
        self.code = code
        self.message = message
        super().__init__(f"worker {worker_id} refused {request}: {code}: {message}")


class WorkerTimeout(LookoutError):
    """A worker did not answer a control request in time."""

    def __init__(self, worker_id: str, request: str, timeout_s: float) -> None:
        self.worker_id = worker_id
        self.request = request
        self.timeout_s = timeout_s
        super().__init__(
            f"worker {worker_id} did not answer {request} within {timeout_s:g} s "
            "(is it overloaded, hung, or on an unreachable network?)"
        )


class StepRefused(LookoutError):
    """A worker refused a step request (``StepError``): a bug or a version skew, not a fault."""

    def __init__(self, worker_id: str, code: str, message: str) -> None:
        self.worker_id = worker_id
        self.code = code
        self.message = message
        super().__init__(f"worker {worker_id} refused a step: {code}: {message}")
