"""The lookout wire codec in Python: the bytes of ``proto/src/`` (bincode 2, fixed-width
little-endian integers, no padding, behind a 7-byte header).

Layout of every message: ``b"LKT\\0"``, ``u16`` protocol version, ``u8`` kind, then the body.
In the body a ``String`` is a ``u64`` length + UTF-8, a ``Vec<T>`` a ``u64`` count + elements,
an ``Option<T>`` a ``u8`` tag + value, an enum a ``u32`` variant index + payload.

The learner *encodes* what it sends (control requests, :class:`StepRequestEncoder`, its own
``LearnerInfo``) and *decodes* what it receives (worker info, control replies, step replies and
errors, goodbyes, other learners' info for ``lookout status``).
The hot path is numpy-only: :func:`decode_step_reply` walks the eight arrays of a
``StepReply`` with ``numpy.frombuffer`` at computed offsets (no Python object per env), and
:class:`StepRequestEncoder` writes actions into one preallocated ``bytearray``. Control messages
are rare and go through the small :class:`Reader` / :class:`Writer`.

Decoding is total: any byte string gives a message or a :class:`lookout.wire.errors.DecodeError`
subclass (checked in the Rust order: size, magic, length, version, kind), never a hang or a
crash, and a hostile length prefix is refused before anything of that size is touched.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np

from lookout.wire import messages as m
from lookout.wire.errors import (
    BadMagic,
    Malformed,
    ProtocolVersionMismatch,
    TooLarge,
    TrailingBytes,
    Truncated,
    UnknownKind,
    WrongKind,
)

MAGIC = b"LKT\0"
#: The protocol version this learner speaks (``lookout_proto::PROTOCOL_VERSION``).
PROTOCOL_VERSION = 2
HEADER_LEN = 7
#: The largest payload (and the largest length inside one) accepted, bytes (64 MiB).
MAX_MESSAGE_BYTES = 64 * 1024 * 1024


class Kind(enum.IntEnum):
    """Byte 6 of the header: which message follows."""

    WorkerInfo = 1
    ControlRequest = 2
    ControlReply = 3
    StepRequest = 4
    StepReply = 5
    StepError = 6
    Goodbye = 7
    #: The head-behaviour node's input and output (``proto/src/head.rs``); the learner never
    #: sends or receives them, but knows their kind bytes.
    RobotState = 8
    NeckGoal = 9
    #: A learner's description of itself (``proto/src/info.rs``), for ``lookout status``.
    LearnerInfo = 10


_HEADER = struct.Struct("<4sHB")
#: Bytes of a session capability (``lookout_proto::Capability``), on the wire without a length.
CAPABILITY_LEN = 16
_U8, _U16, _U32, _U64 = (struct.Struct(f) for f in ("<B", "<H", "<I", "<Q"))
_F32, _F64 = struct.Struct("<f"), struct.Struct("<d")
_F32_DT, _U8_DT = np.dtype("<f4"), np.dtype("u1")
T = TypeVar("T")


def header(kind: Kind) -> bytes:
    """The 7 header bytes this learner writes in front of a message of ``kind``."""
    return _HEADER.pack(MAGIC, PROTOCOL_VERSION, kind)


_HEADERS = {kind: header(kind) for kind in Kind}


def peek_kind(buf: bytes | bytearray | memoryview) -> Kind:
    """Checks the header of ``buf`` (size, magic, length, version, kind) and returns its kind."""
    if len(buf) > MAX_MESSAGE_BYTES:
        raise TooLarge(MAX_MESSAGE_BYTES)
    seen = min(len(buf), 4)
    if bytes(buf[:seen]) != MAGIC[:seen]:
        raise BadMagic()
    if len(buf) < HEADER_LEN:
        raise Truncated()
    _, version, kind = _HEADER.unpack_from(buf, 0)
    if version != PROTOCOL_VERSION:
        raise ProtocolVersionMismatch(PROTOCOL_VERSION, version)
    try:
        return Kind(kind)
    except ValueError:
        raise UnknownKind(kind, int(max(Kind))) from None


def check_header(buf: bytes | bytearray | memoryview, expected: Kind) -> None:
    """Like :func:`peek_kind`, and the kind must be ``expected`` (else :class:`WrongKind`)."""
    if buf[:HEADER_LEN] == _HEADERS[expected] and len(buf) <= MAX_MESSAGE_BYTES:
        return  # the common case, one comparison
    found = peek_kind(buf)
    if found != expected:
        raise WrongKind(f"{expected.name} (kind {expected.value})", f"{found.name} (kind {found.value})")


# --------------------------------------------------------------------------- reader / writer
class Reader:
    """Sequential reader of a message body; every read is bounds-checked."""

    __slots__ = ("buf", "pos")

    def __init__(self, buf: bytes | bytearray | memoryview, pos: int = HEADER_LEN) -> None:
        self.buf = buf
        self.pos = pos

    def _fixed(self, st: struct.Struct) -> int | float:
        if self.pos + st.size > len(self.buf):
            raise Truncated()
        (value,) = st.unpack_from(self.buf, self.pos)
        self.pos += st.size
        return value

    def u8(self) -> int:
        return self._fixed(_U8)  # type: ignore[return-value]

    def u16(self) -> int:
        return self._fixed(_U16)  # type: ignore[return-value]

    def u32(self) -> int:
        return self._fixed(_U32)  # type: ignore[return-value]

    def u64(self) -> int:
        return self._fixed(_U64)  # type: ignore[return-value]

    def f32(self) -> float:
        return self._fixed(_F32)

    def f64(self) -> float:
        return self._fixed(_F64)

    def bool(self) -> bool:
        value = self.u8()
        if value > 1:
            raise Malformed(f"invalid bool value {value} (expected 0 or 1)")
        return value == 1

    def count(self, elem_size: int) -> int:
        """A ``u64`` element count, checked against the limit and the bytes left."""
        n = self.u64()
        if n * elem_size > MAX_MESSAGE_BYTES:
            raise TooLarge(MAX_MESSAGE_BYTES)
        if self.pos + n * elem_size > len(self.buf):
            raise Truncated()
        return n

    def capability(self) -> bytes:
        """A session capability: 16 bytes, no length prefix."""
        end = self.pos + CAPABILITY_LEN
        if end > len(self.buf):
            raise Truncated()
        value, self.pos = bytes(self.buf[self.pos : end]), end
        return value

    def string(self) -> str:
        n = self.count(1)
        raw = bytes(self.buf[self.pos : self.pos + n])
        self.pos += n
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as err:
            raise Malformed(f"invalid UTF-8 in a string: {err}") from None

    def strings(self) -> list[str]:
        return [self.string() for _ in range(self.count(8))]

    def bytes_array(self, dtype: np.dtype | str) -> np.ndarray:
        """A ``Vec<T>`` as a flat read-only numpy view of the payload."""
        dtype = np.dtype(dtype)
        n = self.count(dtype.itemsize)
        arr = np.frombuffer(self.buf, dtype, n, self.pos)
        self.pos += n * dtype.itemsize
        return arr

    def u32_list(self) -> list[int]:
        return self.bytes_array("<u4").tolist()

    def u64_list(self) -> list[int]:
        return self.bytes_array("<u8").tolist()

    def option(self, read: Callable[[], T]) -> T | None:
        tag = self.u8()
        if tag > 1:
            raise Malformed(f"invalid Option tag {tag} (expected 0 or 1)")
        return read() if tag else None

    def variant(self, count: int, what: str) -> int:
        index = self.u32()
        if index >= count:
            raise Malformed(f"invalid {what} variant index {index} (expected 0 to {count - 1})")
        return index

    def error_code(self) -> m.ErrorCode:
        return m.ErrorCode(self.variant(len(m.ErrorCode), "ErrorCode"))

    def finish(self) -> None:
        extra = len(self.buf) - self.pos
        if extra:
            raise TrailingBytes(extra)


class Writer:
    """Builds one message: header, then fields appended in wire order."""

    __slots__ = ("out",)

    def __init__(self, kind: Kind) -> None:
        self.out = bytearray(header(kind))

    def u8(self, v: int) -> Writer:
        self.out += _U8.pack(v)
        return self

    def u16(self, v: int) -> Writer:
        self.out += _U16.pack(v)
        return self

    def u32(self, v: int) -> Writer:
        self.out += _U32.pack(v)
        return self

    def u64(self, v: int) -> Writer:
        self.out += _U64.pack(v)
        return self

    def f32(self, v: float) -> Writer:
        self.out += _F32.pack(v)
        return self

    def f64(self, v: float) -> Writer:
        self.out += _F64.pack(v)
        return self

    def bool(self, v: bool) -> Writer:
        return self.u8(1 if v else 0)

    def capability(self, v: bytes) -> Writer:
        self.out += _capability(v)
        return self

    def string(self, v: str) -> Writer:
        raw = v.encode("utf-8")
        self.out += _U64.pack(len(raw)) + raw
        return self

    def strings(self, vs: Sequence[str]) -> Writer:
        self.u64(len(vs))
        for v in vs:
            self.string(v)
        return self

    def array(self, values: Sequence[float] | np.ndarray, dtype: np.dtype | str) -> Writer:
        arr = np.ascontiguousarray(values, dtype=np.dtype(dtype)).reshape(-1)
        self.out += _U64.pack(arr.size) + arr.tobytes()
        return self

    def option(self, v: T | None, write: Callable[[T], object]) -> Writer:
        if v is None:
            return self.u8(0)
        self.u8(1)
        write(v)
        return self

    def bytes(self) -> bytes:
        return bytes(self.out)


def _capability(v: bytes) -> bytes:
    if len(v) != CAPABILITY_LEN:
        raise ValueError(f"a session capability is {CAPABILITY_LEN} bytes, got {len(v)}")
    return bytes(v)


# --------------------------------------------------------------------------- learner -> worker
def encode_control_request(req: m.ControlRequest) -> bytes:
    """Encodes a ``ControlRequest`` (kind 2): ``u32`` variant index, then the request."""
    w = Writer(Kind.ControlRequest)
    if isinstance(req, m.OpenRequest):
        w.u32(0).string(req.learner_id).u64(req.session_id).string(req.preset)
        w.string(req.config_overrides).string(req.profile).u64(req.run_seed)
        w.array(req.env_indices, "<u4").array(req.first_episodes, "<u8")
    elif isinstance(req, m.ResetRequest):
        w.u32(1).string(req.learner_id).u64(req.session_id).capability(req.capability)
        w.option(req.reseed, w.u64).string(req.options_json)
    elif isinstance(req, m.CloseRequest):
        w.u32(2).string(req.learner_id).u64(req.session_id).capability(req.capability)
    elif isinstance(req, m.GetAttrRequest):
        w.u32(3).string(req.learner_id).u64(req.session_id).capability(req.capability).string(req.name)
        w.array(req.slots, "<u4")
    elif isinstance(req, m.SetAttrRequest):
        w.u32(4).string(req.learner_id).u64(req.session_id).capability(req.capability).string(req.name)
        w.string(req.value_json).array(req.slots, "<u4")
    elif isinstance(req, m.RenderRequest):
        w.u32(5).string(req.learner_id).u64(req.session_id).capability(req.capability).array(req.slots, "<u4")
        w.u32(req.px_per_m)
    elif isinstance(req, m.EvaluateRequest):
        w.u32(6).string(req.learner_id).u64(req.session_id).string(req.preset)
        w.string(req.config_overrides).string(req.profile).u64(req.run_seed)
        w.array(req.games, "<u8").string(req.policy)
    else:
        raise TypeError(f"not a control request: {req!r}")
    return w.bytes()


def encode_learner_info(info: m.LearnerInfo) -> bytes:
    """Encodes a ``LearnerInfo`` (kind 10), the reply of this learner's info queryable."""
    w = Writer(Kind.LearnerInfo).string(info.learner_id).string(info.version).u16(info.protocol_version)
    w.string(info.host).u32(info.pid).string(info.preset).u32(info.num_envs).u64(len(info.sessions))
    for s in info.sessions:
        w.string(s.worker_id).u64(s.session_id).u32(s.envs)
    w.u64(info.env_steps_total).f64(info.env_steps_per_s).u64(info.dropped_messages)
    return w.u64(info.lost_workers).u64(info.moved_envs).f64(info.uptime_s).bytes()


# Offsets of a StepRequest: session_id 7, seq 15, capability 23, actions count 39, data 47.
_STEP_REQUEST_PREFIX = struct.Struct("<4sHBQQ16sQ")
STEP_REQUEST_ACTIONS_AT = 47


class StepRequestEncoder:
    """One session's reusable ``StepRequest`` buffer.

    The header, ``session_id``, the session's ``capability`` and the action count are written once; :meth:`encode` writes the
    sequence number with ``struct.pack_into`` and the actions by one numpy copy into
    :attr:`actions` (a float32 view of the buffer), and returns the buffer itself: hand it to
    ``put`` before the next :meth:`encode` (Zenoh copies it).
    """

    __slots__ = ("buf", "actions")

    def __init__(self, session_id: int, capability: bytes, num_actions: int) -> None:
        self.buf = bytearray(STEP_REQUEST_ACTIONS_AT + 4 * num_actions)
        _STEP_REQUEST_PREFIX.pack_into(
            self.buf, 0, MAGIC, PROTOCOL_VERSION, Kind.StepRequest, session_id, 0, _capability(capability), num_actions
        )
        self.actions = np.frombuffer(self.buf, _F32_DT, num_actions, STEP_REQUEST_ACTIONS_AT)

    def encode(self, seq: int, actions: np.ndarray) -> bytearray:
        """Writes ``seq`` and ``actions`` (any shape with ``num_actions`` elements, cast to f32)."""
        _U64.pack_into(self.buf, 15, seq)
        self.actions[:] = actions.reshape(-1)
        return self.buf


def encode_step_request(session_id: int, seq: int, actions: np.ndarray, capability: bytes) -> bytes:
    """One ``StepRequest`` as new bytes (tests and tools; the learner reuses an encoder)."""
    actions = np.asarray(actions, dtype=np.float32)
    return bytes(StepRequestEncoder(session_id, capability, actions.size).encode(seq, actions))


# --------------------------------------------------------------------------- worker -> learner
#: The largest spaces a learner accepts from a worker, before it allocates anything for them:
#: a 100-byte reply claiming ``obs_dim = 2**31`` is refused instead of costing tens of GB.
MAX_OBS_DIM = 1 << 16
MAX_ACTION_DIM = 1 << 10
MAX_MAP_BYTES = 1 << 24


def _env_spec(r: Reader) -> m.EnvSpec:
    preset, profile, obs_dim = r.string(), r.string(), r.u32()
    parts = [m.ObsPart(r.string(), r.u32()) for _ in range(r.count(12))]
    map_shape = r.option(lambda: (r.u32(), r.u32(), r.u32()))
    spec = m.EnvSpec(
        preset=preset,
        profile=profile,
        obs_dim=obs_dim,
        obs_parts=parts,
        map_shape=map_shape,
        action_dim=r.u32(),
        action_low=r.f32(),
        action_high=r.f32(),
        episode_steps=r.u32(),
        dt_s=r.f64(),
        config_toml=r.string(),
    )
    _check_spec_bounds(spec)
    return spec


def _check_spec_bounds(spec: m.EnvSpec) -> None:
    if not 1 <= spec.obs_dim <= MAX_OBS_DIM or sum(p.dims for p in spec.obs_parts) != spec.obs_dim:
        raise Malformed(f"EnvSpec with obs_dim {spec.obs_dim} (parts {sum(p.dims for p in spec.obs_parts)}; at most {MAX_OBS_DIM})")
    if not 1 <= spec.action_dim <= MAX_ACTION_DIM:
        raise Malformed(f"EnvSpec with action_dim {spec.action_dim} (1 to {MAX_ACTION_DIM})")
    if spec.map_shape is not None and not 1 <= int(np.prod(spec.map_shape, dtype=np.int64)) <= MAX_MAP_BYTES:
        raise Malformed(f"EnvSpec with map_shape {spec.map_shape} (at most {MAX_MAP_BYTES} bytes)")
    if not (math.isfinite(spec.action_low) and math.isfinite(spec.action_high) and spec.action_low < spec.action_high):
        raise Malformed(f"EnvSpec with action bounds [{spec.action_low}, {spec.action_high}]")


def decode_worker_info(buf: bytes) -> m.WorkerInfo:
    """Decodes a ``WorkerInfo`` (kind 1)."""
    check_header(buf, Kind.WorkerInfo)
    r = Reader(buf)
    info = m.WorkerInfo(
        worker_id=r.string(),
        version=r.string(),
        protocol_version=r.u16(),
        host=r.string(),
        cores=r.u32(),
        capacity=r.u32(),
        free_slots=r.u32(),
        presets=r.strings(),
        sessions=r.u32(),
        env_steps_total=r.u64(),
        env_steps_per_s=r.f64(),
        dropped_messages=r.u64(),
        forged_messages=r.u64(),
        refused_requests=r.u64(),
        uptime_s=r.f64(),
    )
    r.finish()
    return info


# A LearnerSession: worker_id (u64 length + bytes), session_id u64, envs u32.
_LEARNER_SESSION_MIN_BYTES = 8 + 8 + 4


def decode_learner_info(buf: bytes) -> m.LearnerInfo:
    """Decodes a ``LearnerInfo`` (kind 10): what ``lookout status`` shows of a learner."""
    check_header(buf, Kind.LearnerInfo)
    r = Reader(buf)
    learner_id, version, protocol_version, host = r.string(), r.string(), r.u16(), r.string()
    pid, preset, num_envs = r.u32(), r.string(), r.u32()
    sessions = [m.LearnerSession(r.string(), r.u64(), r.u32()) for _ in range(r.count(_LEARNER_SESSION_MIN_BYTES))]
    info = m.LearnerInfo(
        learner_id=learner_id,
        version=version,
        protocol_version=protocol_version,
        host=host,
        pid=pid,
        preset=preset,
        num_envs=num_envs,
        sessions=sessions,
        env_steps_total=r.u64(),
        env_steps_per_s=r.f64(),
        dropped_messages=r.u64(),
        lost_workers=r.u64(),
        moved_envs=r.u64(),
        uptime_s=r.f64(),
    )
    r.finish()
    return info


# A GameResult: game u64, return f64, length u32, eight f64 metrics and the field coverage f64,
# coverage count u64 + data.
_GAME_RESULT_MIN_BYTES = 8 + 8 + 4 + 7 * 8 + 8


def _game_result(r: Reader) -> m.GameResult:
    game, episode_return, length = r.u64(), r.f64(), r.u32()
    metrics = [r.f64() for _ in range(9)]
    return m.GameResult(game, episode_return, length, *metrics, coverage_counts=r.bytes_array("<u4"))


def decode_control_reply(buf: bytes) -> m.ControlReply:
    """Decodes a ``ControlReply`` (kind 3) into one of its variant classes."""
    check_header(buf, Kind.ControlReply)
    r = Reader(buf)
    variant = r.variant(8, "ControlReply")
    reply: m.ControlReply
    if variant == 0:
        reply = m.Opened(session_id=r.u64(), capability=r.capability(), spec=_env_spec(r))
    elif variant == 1:
        reply = m.ObservationBatch(r.u64(), r.u32(), r.bytes_array(_F32_DT), r.bytes_array(_U8_DT))
    elif variant == 2:
        reply = m.Closed()
    elif variant == 3:
        reply = m.Attr(values_json=r.strings())
    elif variant == 4:
        reply = m.AttrSet()
    elif variant == 5:
        reply = m.Rendered(r.u32(), r.u32(), r.bytes_array(_U8_DT))
    elif variant == 6:
        reply = m.ErrorReply(code=r.error_code(), message=r.string())
    else:
        reply = m.Evaluated(r.u32(), r.u32(), [_game_result(r) for _ in range(r.count(_GAME_RESULT_MIN_BYTES))])
    r.finish()
    return reply


# StepReply: session_id 7, seq 15, num_envs 23, step_time_us 27, arrays from 31.
_STEP_REPLY_FIXED = struct.Struct("<QQII")
_STEP_REPLY_ARRAYS = (_F32_DT, _U8_DT, _U8_DT, m.EPISODE_DTYPE, _F32_DT, _U8_DT, _F32_DT, _U8_DT)
# Most steps end no episode and many presets have no maps: empty arrays share one constant.
_EMPTY = {dt: np.frombuffer(b"", dt) for dt in _STEP_REPLY_ARRAYS}
STEP_REPLY_ARRAYS_AT = 31


def decode_step_reply(buf: bytes) -> m.StepReply:
    """Decodes a ``StepReply`` (kind 5): eight ``numpy.frombuffer`` views, no per-env objects."""
    check_header(buf, Kind.StepReply)
    end = len(buf)
    if end < STEP_REPLY_ARRAYS_AT:
        raise Truncated()
    session_id, seq, num_envs, step_time_us = _STEP_REPLY_FIXED.unpack_from(buf, HEADER_LEN)
    pos = STEP_REPLY_ARRAYS_AT
    arrays = []
    unpack_count = _U64.unpack_from
    for dtype in _STEP_REPLY_ARRAYS:
        if pos + 8 > end:
            raise Truncated()
        (n,) = unpack_count(buf, pos)
        size = n * dtype.itemsize
        if size > MAX_MESSAGE_BYTES:
            raise TooLarge(MAX_MESSAGE_BYTES)
        pos += 8
        if pos + size > end:
            raise Truncated()
        arrays.append(np.frombuffer(buf, dtype, n, pos) if n else _EMPTY[dtype])
        pos += size
    if pos != end:
        raise TrailingBytes(end - pos)
    episodes = arrays[3]
    if episodes.size and int(episodes["worker_lost"].max()) > 1:
        raise Malformed("invalid bool value in EpisodeEnd.worker_lost (expected 0 or 1)")
    return m.StepReply(session_id, seq, num_envs, step_time_us, *arrays)


def decode_step_error(buf: bytes) -> m.StepError:
    """Decodes a ``StepError`` (kind 6)."""
    check_header(buf, Kind.StepError)
    r = Reader(buf)
    err = m.StepError(session_id=r.u64(), seq=r.u64(), code=r.error_code(), message=r.string())
    r.finish()
    return err


def decode_goodbye(buf: bytes) -> m.Goodbye:
    """Decodes a ``Goodbye`` (kind 7)."""
    check_header(buf, Kind.Goodbye)
    r = Reader(buf)
    bye = m.Goodbye(worker_id=r.string(), reason=r.string())
    r.finish()
    return bye


# --------------------------------------------------------------------------- worker side (tests)
def decode_control_request(buf: bytes) -> m.ControlRequest:
    """Decodes a ``ControlRequest`` (kind 2): what a worker does; used by tests and fakes."""
    check_header(buf, Kind.ControlRequest)
    r = Reader(buf)
    variant = r.variant(7, "ControlRequest")
    lid, sid = r.string(), r.u64()
    req: m.ControlRequest
    if variant == 0:
        req = m.OpenRequest(lid, sid, r.string(), r.string(), r.string(), r.u64(), r.u32_list(), r.u64_list())
    elif variant == 1:
        req = m.ResetRequest(lid, sid, r.capability(), r.option(r.u64), r.string())
    elif variant == 2:
        req = m.CloseRequest(lid, sid, r.capability())
    elif variant == 3:
        req = m.GetAttrRequest(lid, sid, r.capability(), r.string(), r.u32_list())
    elif variant == 4:
        req = m.SetAttrRequest(lid, sid, r.capability(), r.string(), r.string(), r.u32_list())
    elif variant == 5:
        req = m.RenderRequest(lid, sid, r.capability(), r.u32_list(), r.u32())
    else:
        req = m.EvaluateRequest(lid, sid, r.string(), r.string(), r.string(), r.u64(), r.u64_list(), r.string())
    r.finish()
    return req


def decode_step_request(buf: bytes) -> m.StepRequest:
    """Decodes a ``StepRequest`` (kind 4): what a worker does; used by tests and fakes."""
    check_header(buf, Kind.StepRequest)
    r = Reader(buf)
    req = m.StepRequest(session_id=r.u64(), seq=r.u64(), capability=r.capability(), actions=r.bytes_array(_F32_DT))
    r.finish()
    return req
