"""One open session on one worker, as the learner holds it: which global envs it hosts, its
spaces, its key, its step-request publisher and reusable request buffer, and its sequence number.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lookout.wire import EnvSpec, OpenReply, SessionKey, StepRequestEncoder

if TYPE_CHECKING:
    from lookout.client.transport import Transport

log = logging.getLogger("lookout.session")


def selector(env_indices: np.ndarray) -> slice | np.ndarray:
    """A slice when ``env_indices`` is a contiguous ascending run (one memcpy per step), else
    the index array itself."""
    if env_indices.size and np.array_equal(env_indices, np.arange(env_indices[0], env_indices[0] + env_indices.size)):
        return slice(int(env_indices[0]), int(env_indices[0]) + int(env_indices.size))
    return env_indices


@dataclass(eq=False)
class Session:
    """Session ``session_id`` of this learner on worker ``worker_id``."""

    worker_id: str
    session_id: int
    #: The 16 random bytes the worker named the session by; every request on it carries them
    #: (an identifier: what proves a request is ours is its seal, by the transport's key).
    capability: bytes = field(repr=False)
    #: Global env index of each slot: slot ``k`` is env ``env_indices[k]`` of the run.
    env_indices: np.ndarray
    spec: EnvSpec
    publisher: Any = field(repr=False)
    #: The session's key: its step replies open with it.
    key: SessionKey = field(repr=False)
    encoder: StepRequestEncoder = field(repr=False)
    #: Where the session's envs sit in the learner's (N, ...) arrays.
    sel: slice | np.ndarray = field(repr=False)
    #: ``seq`` of the last step request sent (0 before the first).
    seq: int = 0

    @classmethod
    def open(
        cls, transport: Transport, worker_id: str, opened: OpenReply, env_indices: np.ndarray, spec: EnvSpec
    ) -> Session:
        """The learner side of a session the worker just opened (its ``OpenReply``)."""
        return cls(
            worker_id=worker_id,
            session_id=opened.session_id,
            capability=opened.capability,
            env_indices=env_indices,
            spec=spec,
            publisher=transport.publisher(worker_id, opened.session_id),
            key=transport.session_key(worker_id, opened.session_id),
            encoder=StepRequestEncoder(
                opened.session_id, opened.capability, int(env_indices.size) * spec.action_dim,
                transport.session_key(worker_id, opened.session_id),
            ),
            sel=selector(env_indices),
        )

    @property
    def k(self) -> int:
        """Envs in the session."""
        return int(self.env_indices.size)

    def close(self) -> None:
        """Undeclares the publisher (the worker-side session is closed by the caller)."""
        try:
            self.publisher.undeclare()
        except Exception as err:  # noqa: BLE001 - an already closed publisher is fine
            log.debug("undeclaring the publisher of session %d failed: %s", self.session_id, err)
