"""One open session on one worker, as the learner holds it: which global envs it hosts (and
where they sit in the learner's batch arrays), its spaces, its step-request publisher, its
request encoder and reply reader (both keyed with the session's key), and its sequence number.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lookout.wire import EnvSpec, OpenReply, StepReplyReader, StepRequestEncoder, keyexpr

if TYPE_CHECKING:
    from lookout.client.transport import Transport

log = logging.getLogger("lookout.session")


def selector(env_indices: np.ndarray) -> slice | np.ndarray:
    """A slice when ``env_indices`` is a contiguous ascending run (one memcpy per step), else
    the index array itself."""
    if env_indices.size and np.array_equal(env_indices, np.arange(env_indices[0], env_indices[0] + env_indices.size)):
        return slice(int(env_indices[0]), int(env_indices[0]) + int(env_indices.size))
    return env_indices


def reader_rows(sel: slice | np.ndarray) -> int | np.ndarray:
    """What :meth:`StepReplyReader.read_into` takes for the rows of ``sel``: the first of a
    contiguous run, else the row of each slot (C-contiguous ``int64``)."""
    return sel.start if isinstance(sel, slice) else np.ascontiguousarray(sel, np.int64)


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
    encoder: StepRequestEncoder = field(repr=False)
    #: Opens the session's step replies with its key and writes them into the batch arrays.
    reader: StepReplyReader = field(repr=False)
    #: Where the session's envs sit in the learner's (N, ...) arrays.
    sel: slice | np.ndarray = field(repr=False)
    #: The same, as the reader takes it (:func:`reader_rows`).
    rows: int | np.ndarray = field(repr=False)
    #: The key expression its step replies arrive on.
    results_key: str = field(repr=False)
    #: ``seq`` of the last step request sent (0 before the first).
    seq: int = 0

    @classmethod
    def open(
        cls, transport: Transport, worker_id: str, opened: OpenReply, env_indices: np.ndarray, spec: EnvSpec
    ) -> Session:
        """The learner side of a session the worker just opened (its ``OpenReply``)."""
        key = transport.session_key(worker_id, opened.session_id)
        k = int(env_indices.size)
        sel = selector(env_indices)
        return cls(
            worker_id=worker_id,
            session_id=opened.session_id,
            capability=opened.capability,
            env_indices=env_indices,
            spec=spec,
            publisher=transport.publisher(worker_id, opened.session_id),
            encoder=StepRequestEncoder(opened.session_id, opened.capability, k * spec.action_dim, key),
            reader=StepReplyReader(key, opened.session_id, k, spec),
            sel=sel,
            rows=reader_rows(sel),
            results_key=keyexpr.step_results(transport.namespace, worker_id, transport.learner_id, opened.session_id),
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
