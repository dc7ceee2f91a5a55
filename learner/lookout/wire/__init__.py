"""The wire layer: the lookout protocol of ``proto/``, with no I/O.

- The messages and their bytes come from the Rust ``lookout-proto`` crate itself, compiled into
  this package as :mod:`lookout._wire` (``proto/src/python.rs`` says what it holds): every
  message struct is a class of the same name and fields (``OpenRequest``, ``OpenReply``,
  ``StepReply``, ...; the unit replies are ``Closed`` and ``AttrSet``), :func:`encode` takes
  any message, :func:`decode` gives one back (``decode(payload, MessageKind.ControlReply)``
  refuses another kind), :func:`decode_step_reply` views a step reply's arrays in the payload
  (numpy, no copy), :class:`StepRequestEncoder` writes a session's step requests and
  :class:`StepReplyReader` reads a session's sealed step replies straight into the learner's
  batch arrays (``proto/src/python_reader.rs``). Decoding is
  total: any byte string gives a message or a :class:`lookout.wire.errors.DecodeError`.
- A session's key: :class:`Handshake` is one side of an ``Open``'s X25519 exchange (its
  ``share`` travels in the ``OpenRequest``, ``opened()`` checks the sealed ``OpenReply`` and
  gives the key), :class:`SessionKey` seals what a side sends and opens what the other sealed
  (``lookout_proto``'s ``seal`` module: HKDF-SHA256, keyed BLAKE3, one key per direction); a
  payload that does not open raises :class:`lookout.wire.errors.Unauthenticated`.
- :mod:`lookout.wire.keyexpr`: every Zenoh key expression, as a function;
- :mod:`lookout.wire.errors`: every exception the learner raises.

Nothing here imports Zenoh, the client (:mod:`lookout.client`) or the commands
(:mod:`lookout.commands`).
"""

from __future__ import annotations

import inspect
from functools import cache
from typing import Any

import numpy as np

from lookout._wire import (
    CAPABILITY_LEN,
    EPISODE_FIELDS,
    HEADER_LEN,
    KEY_SHARE_LEN,
    SEAL_LEN,
    MAGIC,
    MAX_EVALUATE_GAMES,
    MAX_MESSAGE_BYTES,
    PROTOCOL_VERSION,
    STEP_SEQ_OFFSET,
    AttrReply,
    AttrSet,
    Better,
    Closed,
    CloseRequest,
    EnvSpec,
    EpisodeEnd,
    ErrorCode,
    ErrorReply,
    EvaluateReply,
    EvaluateRequest,
    GameResult,
    GetAttrRequest,
    Goodbye,
    Handshake,
    LearnerInfo,
    LearnerSession,
    MessageKind,
    MetricSpec,
    ObservationBatch,
    ObsPart,
    OpenReply,
    OpenRequest,
    RenderReply,
    RenderRequest,
    ResetRequest,
    SessionKey,
    SetAttrRequest,
    Spaces,
    StepError,
    StepReply,
    StepReplyReader,
    StepReplyView,
    StepRequest,
    StepRequestEncoder,
    WorkerInfo,
    decode,
    decode_step_reply,
    encode,
    peek_kind,
)

#: One ``EpisodeEnd`` row of a step reply's ``episodes`` (packed, no padding), as numpy lays
#: it over the payload; the ended episodes' metric values are the reply's ``episode_metrics``
#: (episodes x ``len(spec.metrics)`` float64, named by the session's ``EnvSpec.metrics``).
EPISODE_DTYPE = np.dtype(EPISODE_FIELDS)

#: A control request: the struct of one ``ControlRequest`` variant.
ControlRequest = OpenRequest | ResetRequest | CloseRequest | GetAttrRequest | SetAttrRequest | RenderRequest | EvaluateRequest
#: A control reply: the struct of one ``ControlReply`` variant.
ControlReply = OpenReply | ObservationBatch | Closed | AttrReply | AttrSet | RenderReply | ErrorReply | EvaluateReply


@cache
def field_names(message_type: type) -> tuple[str, ...]:
    """The fields of a message class, in wire order (its constructor's parameters, which the
    Rust struct's fields make)."""
    return tuple(inspect.signature(message_type).parameters)


def replace(message: Any, **changes: Any) -> Any:
    """A copy of ``message`` with some fields changed (messages are frozen), as
    ``dataclasses.replace`` does for a dataclass."""
    fields = {name: getattr(message, name) for name in field_names(type(message))}
    return type(message)(**{**fields, **changes})


def as_dict(message: Any) -> dict[str, Any]:
    """``message`` as plain data for JSON: nested messages as dicts, enums by name."""
    return {name: _plain(getattr(message, name)) for name in field_names(type(message))}


def spec_record(spec: EnvSpec) -> dict[str, Any]:
    """``spec`` as a run records it (``run.json``'s ``env_spec``): its fields as plain data, the
    spaces' fields in their place, as the wire has them."""
    record: dict[str, Any] = {}
    for name, value in as_dict(spec).items():
        record.update(value if name == "spaces" else {name: value})
    return record


def _plain(value: Any) -> Any:
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, Better | ErrorCode | MessageKind):
        return value.name
    if type(value).__module__ == "lookout._wire":
        return as_dict(value)
    return value


__all__ = [
    name for name in dir() if not name.startswith("_") and name not in ("annotations", "inspect", "cache", "Any", "np")
]
