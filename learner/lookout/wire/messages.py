"""The lookout wire messages as Python values (the Rust definitions are in ``proto/src/``).

Plain dataclasses, one per Rust struct, with the same field names and order; enums become
:class:`ErrorCode` (an ``IntEnum`` whose names are the Rust variant names) or one dataclass per
variant (``ControlRequest::Open`` is :class:`OpenRequest`, ``ControlReply::Opened`` is
:class:`Opened`, ...). The big arrays of the hot-path messages are numpy arrays that view the
received payload (``numpy.frombuffer``): read-only, flat, in the wire's row-major order.
:mod:`lookout.wire.codec` encodes and decodes them.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

#: One ``EpisodeEnd`` row (81 bytes, packed, no padding), as documented on the Rust struct.
EPISODE_DTYPE = np.dtype(
    [
        ("slot", "<u4"),
        ("length", "<u4"),
        ("episode_return", "<f8"),
        ("mean_ball_confidence", "<f8"),
        ("std_ball_confidence", "<f8"),
        ("mean_robot_confidence", "<f8"),
        ("std_robot_confidence", "<f8"),
        ("ball_visible_fraction", "<f8"),
        ("mean_visible_robots", "<f8"),
        ("ball_localised_fraction", "<f8"),
        ("robots_localised_fraction", "<f8"),
        ("worker_lost", "u1"),
    ]
)

#: The metrics of an ended episode (``lookout_proto::EpisodeMetrics``: the thesis' confidences
#: and visibility, the localised fractions of SPEC 12.3): every ``EPISODE_DTYPE`` field after
#: the return.
METRIC_FIELDS: tuple[str, ...] = EPISODE_DTYPE.names[3:-1]


class ErrorCode(enum.IntEnum):
    """Why a worker refused a request (``lookout_proto::ErrorCode``, wire ``u32``)."""

    BadRequest = 0
    VersionMismatch = 1
    UnknownSession = 2
    CapacityExhausted = 3
    UnknownPreset = 4
    InvalidConfig = 5
    UnknownAttribute = 6
    Internal = 7
    #: The worker has as many control requests in flight as it allows; retry shortly.
    Busy = 8


# --------------------------------------------------------------------------- presence
@dataclass
class WorkerInfo:
    """A worker's description of itself (reply of its info queryable)."""

    worker_id: str
    version: str
    protocol_version: int
    host: str
    cores: int
    capacity: int
    free_slots: int
    presets: list[str]
    sessions: int
    env_steps_total: int
    env_steps_per_s: float
    dropped_messages: int
    #: Of those, step requests without their session's capability (not from its owner).
    forged_messages: int
    #: Control requests the worker refused (error replies, ``Busy`` included).
    refused_requests: int
    uptime_s: float


@dataclass
class LearnerSession:
    """One open session of a learner, as its :class:`LearnerInfo` lists it."""

    worker_id: str
    session_id: int
    envs: int


@dataclass
class LearnerInfo:
    """A learner's description of itself (reply of its info queryable, for ``lookout status``)."""

    learner_id: str
    version: str
    protocol_version: int
    host: str
    pid: int
    preset: str
    num_envs: int
    sessions: list[LearnerSession]
    env_steps_total: int
    env_steps_per_s: float
    dropped_messages: int
    lost_workers: int
    moved_envs: int
    uptime_s: float


@dataclass
class Goodbye:
    """A worker shutting down."""

    worker_id: str
    reason: str


# --------------------------------------------------------------------------- spaces
@dataclass
class ObsPart:
    """A named slice of the observation vector."""

    name: str
    dims: int


@dataclass
class EnvSpec:
    """Observation and action spaces of a session and its resolved configuration."""

    preset: str
    profile: str
    obs_dim: int
    obs_parts: list[ObsPart]
    map_shape: tuple[int, int, int] | None
    action_dim: int
    action_low: float
    action_high: float
    episode_steps: int
    dt_s: float
    config_toml: str

    @property
    def map_len(self) -> int:
        """Bytes of one env's map observation, 0 without maps."""
        if self.map_shape is None:
            return 0
        c, r, w = self.map_shape
        return c * r * w


# --------------------------------------------------------------------------- control requests
@dataclass
class OpenRequest:
    """``ControlRequest::Open`` (variant 0)."""

    learner_id: str
    session_id: int
    preset: str
    config_overrides: str
    profile: str
    run_seed: int
    env_indices: list[int]
    #: The episode number each slot starts at on the first reset, one per slot; empty means 0
    #: for every slot (a reopened slot continues its numbering instead of replaying episode 0).
    first_episodes: list[int] = field(default_factory=list)


@dataclass
class ResetRequest:
    """``ControlRequest::Reset`` (variant 1)."""

    learner_id: str
    session_id: int
    #: The session's 16-byte capability, as its ``Opened`` reply gave it.
    capability: bytes
    reseed: int | None
    options_json: str


@dataclass
class CloseRequest:
    """``ControlRequest::Close`` (variant 2)."""

    learner_id: str
    session_id: int
    #: The session's 16-byte capability, as its ``Opened`` reply gave it.
    capability: bytes


@dataclass
class GetAttrRequest:
    """``ControlRequest::GetAttr`` (variant 3)."""

    learner_id: str
    session_id: int
    #: The session's 16-byte capability, as its ``Opened`` reply gave it.
    capability: bytes
    name: str
    slots: list[int]


@dataclass
class SetAttrRequest:
    """``ControlRequest::SetAttr`` (variant 4)."""

    learner_id: str
    session_id: int
    #: The session's 16-byte capability, as its ``Opened`` reply gave it.
    capability: bytes
    name: str
    value_json: str
    slots: list[int]


@dataclass
class RenderRequest:
    """``ControlRequest::Render`` (variant 5)."""

    learner_id: str
    session_id: int
    #: The session's 16-byte capability, as its ``Opened`` reply gave it.
    capability: bytes
    slots: list[int]
    px_per_m: int


@dataclass
class EvaluateRequest:
    """``ControlRequest::Evaluate`` (variant 6): play games ``games`` (env indices; game j is
    episode 0 of env j of a run seeded ``run_seed``) with the worker's scripted ``policy``."""

    learner_id: str
    session_id: int
    preset: str
    config_overrides: str
    profile: str
    run_seed: int
    games: list[int]
    policy: str


ControlRequest = (
    OpenRequest | ResetRequest | CloseRequest | GetAttrRequest | SetAttrRequest | RenderRequest | EvaluateRequest
)

# --------------------------------------------------------------------------- control replies


@dataclass
class Opened:
    """``ControlReply::Opened`` (variant 0)."""

    session_id: int
    #: The 16 random bytes that name the session: every later request on it carries them.
    capability: bytes
    spec: EnvSpec


@dataclass
class ObservationBatch:
    """``ControlReply::Reset`` (variant 1): first observations of every env of a session."""

    session_id: int
    num_envs: int
    obs: np.ndarray = field(repr=False)  # float32, num_envs * obs_dim
    maps: np.ndarray = field(repr=False)  # uint8, num_envs * map_len (empty without maps)


@dataclass
class Closed:
    """``ControlReply::Closed`` (variant 2)."""


@dataclass
class Attr:
    """``ControlReply::Attr`` (variant 3): one JSON value per requested slot."""

    values_json: list[str]


@dataclass
class AttrSet:
    """``ControlReply::AttrSet`` (variant 4)."""


@dataclass
class Rendered:
    """``ControlReply::Rendered`` (variant 5): ``K x height x width x 3`` RGB bytes."""

    width_px: int
    height_px: int
    frames: np.ndarray = field(repr=False)  # uint8

    def images(self) -> np.ndarray:
        """The frames as a ``(K, height, width, 3)`` uint8 array."""
        return self.frames.reshape(-1, self.height_px, self.width_px, 3)


@dataclass
class ErrorReply:
    """``ControlReply::Error`` (variant 6)."""

    code: ErrorCode
    message: str


@dataclass
class GameResult:
    """One evaluated game of :class:`Evaluated`: the thesis metrics of the episode, its field
    coverage (mean fraction of the field in view per step) and coverage counts (``rows x cols``
    row-major, row = y; empty when not counted)."""

    game: int
    episode_return: float
    length: int
    mean_ball_confidence: float
    std_ball_confidence: float
    mean_robot_confidence: float
    std_robot_confidence: float
    ball_visible_fraction: float
    mean_visible_robots: float
    ball_localised_fraction: float
    robots_localised_fraction: float
    field_coverage: float
    coverage_counts: np.ndarray = field(repr=False, compare=False)  # uint32


@dataclass
class Evaluated:
    """``ControlReply::Evaluated`` (variant 7): one result per requested game, in order."""

    coverage_rows: int
    coverage_cols: int
    games: list[GameResult]


ControlReply = Opened | ObservationBatch | Closed | Attr | AttrSet | Rendered | ErrorReply | Evaluated

# --------------------------------------------------------------------------- data plane


@dataclass
class StepRequest:
    """The actions of one vector step of a session (decoded form; the learner encodes with
    :class:`lookout.wire.codec.StepRequestEncoder`)."""

    session_id: int
    seq: int
    capability: bytes
    actions: np.ndarray = field(repr=False)  # float32, num_envs * action_dim


@dataclass
class StepReply:
    """The outcome of one vector step of a session. Arrays are flat views of the payload."""

    session_id: int
    seq: int
    num_envs: int
    step_time_us: int
    rewards: np.ndarray = field(repr=False)  # float32, num_envs
    terminated: np.ndarray = field(repr=False)  # uint8, num_envs
    truncated: np.ndarray = field(repr=False)  # uint8, num_envs
    episodes: np.ndarray = field(repr=False)  # EPISODE_DTYPE, one row per ended episode
    terminal_obs: np.ndarray = field(repr=False)  # float32, len(episodes) * obs_dim
    terminal_maps: np.ndarray = field(repr=False)  # uint8, len(episodes) * map_len
    obs: np.ndarray = field(repr=False)  # float32, num_envs * obs_dim
    maps: np.ndarray = field(repr=False)  # uint8, num_envs * map_len


@dataclass
class StepError:
    """A step request the worker refused."""

    session_id: int
    seq: int
    code: ErrorCode
    message: str
