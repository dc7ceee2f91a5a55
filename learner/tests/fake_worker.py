"""A Python stand-in for ``lookout-worker``: the worker side of the protocol over real Zenoh,
stepping :mod:`toy_env` dynamics. Lets the ``ZenohVecEnv`` tests run (placement, auto-reset,
seeding, worker loss, step timeouts, version mismatch) without the Rust daemon. Its messages
go through the codec (``lookout.wire.encode``) as a worker's do, and are sealed with each
session's key (``wire.Handshake``, ``wire.SessionKey``) as a worker's are.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field

import numpy as np
import zenoh

from lookout import wire
from lookout.wire import keyexpr
from lookout.wire.errors import DecodeError

from toy_env import ACTION_DIM, EPISODE_STEPS, OBS_DIM, toy_map, toy_obs, toy_reward


#: The metrics a fake worker names, and their values in every episode it ends.
FAKE_METRICS = [
    wire.MetricSpec("mean_score", "score", "1", wire.Better.Higher, True),
    wire.MetricSpec("score_spread", "score spread", "1", wire.Better.Neither, False),
]
FAKE_METRIC_VALUES = [0.5, 0.125]


def fake_capability(session_id: int) -> bytes:
    """The capability a fake worker names session ``session_id`` by (fixed: fakes keep no secrets)."""
    return bytes([session_id % 256]) * 16


# --------------------------------------------------------------------------- the fake worker
@dataclass
class FakeSession:
    env_indices: list[int]
    run_seed: int
    episode: list[int]
    step: list[int] = field(default_factory=list)
    ret: list[float] = field(default_factory=list)
    last_seq: int = 0
    attrs: list[dict] = field(default_factory=list)
    key: wire.SessionKey | None = None


class FakeWorker:
    """Worker ``worker_id`` in ``namespace``, listening on ``endpoint``."""

    def __init__(
        self,
        namespace: str,
        worker_id: str,
        endpoint: str,
        *,
        capacity: int = 8,
        map_shape: tuple[int, int, int] | None = None,
        episode_steps: int = EPISODE_STEPS,
        protocol_version: int = wire.PROTOCOL_VERSION,
        presets: tuple[str, ...] = ("pattern_base",),
        connect: list[str] | None = None,
        obs_skew: float = 0.0,
    ) -> None:
        self.ns, self.wid = namespace, worker_id
        self.obs_skew = obs_skew  # added to every observation: a worker of another sim build
        self.capacity, self.map_shape, self.episode_steps = capacity, map_shape, episode_steps
        self.protocol_version, self.presets = protocol_version, list(presets)
        self.hang = False  # stop answering step requests (a hung worker)
        self.sessions: dict[tuple[str, int], FakeSession] = {}
        self.steps_served = 0
        self._lock = threading.Lock()
        config = zenoh.Config()
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("listen/endpoints", json.dumps([endpoint]))
        if connect:
            config.insert_json5("connect/endpoints", json.dumps(connect))
        self.session = zenoh.open(config)
        ns, wid = namespace, worker_id
        self._entities = [
            self.session.declare_queryable(keyexpr.worker_info(ns, wid), self._on_info),
            self.session.declare_queryable(keyexpr.worker_control(ns, wid), self._on_control),
            self.session.declare_subscriber(keyexpr.step_actions_all(ns, wid), self._on_step),
        ]
        self.token = self.session.liveliness().declare_token(keyexpr.worker_token(ns, wid))
        self.closed = False

    def _versioned(self, payload: bytes) -> bytes:
        if self.protocol_version == wire.PROTOCOL_VERSION:
            return payload
        return payload[:4] + self.protocol_version.to_bytes(2, "little") + payload[6:]

    def free_slots(self) -> int:
        return self.capacity - sum(len(s.env_indices) for s in self.sessions.values())

    def _on_info(self, query: zenoh.Query) -> None:
        info = wire.WorkerInfo(
            self.wid, "0.0.0-fake", self.protocol_version, "fakehost", 1, self.capacity,
            self.free_slots(), self.presets, ["default"], "default", [], "", len(self.sessions), 0, 0.0, 0, 0, 0, 1.0,
        )
        query.reply(query.key_expr, self._versioned(wire.encode(info)))

    def _spec(self) -> wire.EnvSpec:
        parts = [wire.ObsPart("index", 1), wire.ObsPart("episode", 1), wire.ObsPart("step", 1), wire.ObsPart("mix", 1)]
        spaces = wire.Spaces(OBS_DIM, parts, self.map_shape, ACTION_DIM, -1.0, 1.0)
        return wire.EnvSpec("pattern_base", "default", spaces, self.episode_steps, 0.1, FAKE_METRICS, "")

    def _on_control(self, query: zenoh.Query) -> None:
        payload, key, seq = query.payload.to_bytes(), None, 0
        try:
            req, key, seq = self._unsealed(payload)
            reply = self._handle(req)
            if isinstance(reply, tuple):
                reply, key = reply
        except DecodeError as err:
            reply = wire.ErrorReply(wire.ErrorCode.BadRequest, str(err))
        except Exception as err:  # noqa: BLE001
            code = wire.ErrorCode.VersionMismatch if "version" in str(err) else wire.ErrorCode.Internal
            reply = wire.ErrorReply(code, str(err))
        bytes_ = wire.encode(reply)
        if key is not None:
            bytes_ = key.seal(bytes_, seq)
        query.reply(query.key_expr, self._versioned(bytes_))

    def _unsealed(self, payload: bytes) -> tuple[wire.ControlRequest, wire.SessionKey | None, int]:
        """(the request, its session's key, its control seq) of a control payload: sealed on
        a session, else plain (key ``None``)."""
        try:
            return wire.decode(payload, wire.MessageKind.ControlRequest), None, 0
        except wire.errors.TrailingBytes:
            req = wire.decode(payload[: -wire.SEAL_LEN], wire.MessageKind.ControlRequest)
        s = self.sessions.get((req.learner_id, req.session_id))
        if s is None or s.key is None:
            raise DecodeError(f"no session {req.session_id} to open a sealed request of")
        req, seq = s.key.open(payload, wire.MessageKind.ControlRequest)
        return req, s.key, seq

    def _obs(self, s: FakeSession) -> tuple[np.ndarray, np.ndarray]:
        vec = np.concatenate([toy_obs(s.run_seed, i, e, t, self.episode_steps) for i, e, t in zip(s.env_indices, s.episode, s.step)])
        vec += np.float32(self.obs_skew)
        if self.map_shape is None:
            return vec, np.zeros(0, np.uint8)
        maps = np.concatenate([toy_map(i, e, t, self.map_shape).ravel() for i, e, t in zip(s.env_indices, s.episode, s.step)])
        return vec, maps

    def _handle(self, req: wire.ControlRequest) -> wire.ControlReply:
        key = (req.learner_id, req.session_id)
        with self._lock:
            if isinstance(req, wire.OpenRequest):
                if req.preset not in self.presets:
                    return wire.ErrorReply(wire.ErrorCode.UnknownPreset, f"no preset {req.preset!r}")
                if len(req.env_indices) > self.free_slots():
                    return wire.ErrorReply(wire.ErrorCode.CapacityExhausted, f"worker {self.wid} has {self.free_slots()} free slots, {len(req.env_indices)} requested")
                k = len(req.env_indices)
                firsts = req.first_episodes or [0] * k
                handshake = wire.Handshake()
                session_key = handshake.worker_key(req.learner_share)
                self.sessions[key] = FakeSession(
                    list(req.env_indices), req.run_seed, [e - 1 for e in firsts], [0] * k, [0.0] * k, 0, [{} for _ in range(k)],
                    session_key,
                )
                opened = wire.OpenReply(req.session_id, fake_capability(req.session_id), handshake.share, self._spec())
                return opened, session_key
            s = self.sessions.get(key)
            if s is None or req.capability != fake_capability(req.session_id):
                return wire.ErrorReply(wire.ErrorCode.UnknownSession, f"no session {req.session_id}")
            if isinstance(req, wire.ResetRequest):
                if req.reseed is not None:
                    s.run_seed, s.episode = req.reseed, [-1] * len(s.env_indices)
                s.episode = [e + 1 for e in s.episode]
                s.step = [0] * len(s.env_indices)
                s.ret = [0.0] * len(s.env_indices)
                vec, maps = self._obs(s)
                return wire.ObservationBatch(req.session_id, len(s.env_indices), vec, maps.tobytes())
            if isinstance(req, wire.CloseRequest):
                del self.sessions[key]
                return wire.Closed()
            slots = req.slots or list(range(len(s.env_indices)))
            if isinstance(req, wire.GetAttrRequest):
                if req.name == "episode_index":
                    return wire.AttrReply([json.dumps(s.episode[k]) for k in slots])
                if any(req.name not in s.attrs[k] for k in slots):
                    return wire.ErrorReply(wire.ErrorCode.UnknownAttribute, f"no attribute {req.name!r}")
                return wire.AttrReply([s.attrs[k][req.name] for k in slots])
            if isinstance(req, wire.SetAttrRequest):
                for k in slots:
                    s.attrs[k][req.name] = req.value_json
                return wire.AttrSet()
            frames = np.stack([np.full((2, 4, 3), s.env_indices[k] % 256, np.uint8) for k in slots])
            return wire.RenderReply(4, 2, frames.tobytes())

    def _on_step(self, sample: zenoh.Sample) -> None:
        if self.hang:
            return
        chunks = str(sample.key_expr).split("/")
        lid, sid = chunks[5], int(chunks[6])
        with self._lock:
            s = self.sessions.get((lid, sid))
            if s is None or s.key is None:
                err = wire.StepError(sid, 0, wire.ErrorCode.UnknownSession, f"no session {sid}")
                self.session.put(keyexpr.step_errors(self.ns, self.wid, lid, sid), self._versioned(wire.encode(err)))
                return
            req, _ = s.key.open(sample.payload.to_bytes(), wire.MessageKind.StepRequest)
            k = len(s.env_indices)
            if len(req.actions) != k * ACTION_DIM:
                err = wire.StepError(sid, req.seq, wire.ErrorCode.BadRequest, f"expected {k * ACTION_DIM} actions, got {len(req.actions)}")
                sealed = s.key.seal(wire.encode(err), req.seq)
                self.session.put(keyexpr.step_errors(self.ns, self.wid, lid, sid), self._versioned(sealed))
                return
            if req.seq <= s.last_seq:
                return
            s.last_seq = req.seq
            actions = np.asarray(req.actions, np.float32).reshape(k, ACTION_DIM)
            rewards = np.array([toy_reward(a) for a in actions], np.float32)
            ended, term_vec, term_maps = [], [], []
            for slot in range(k):
                s.step[slot] += 1
                s.ret[slot] += float(rewards[slot])
            trunc = np.array([t >= self.episode_steps for t in s.step], np.uint8)
            if trunc.any():
                vec, maps = self._obs(s)
                d, ml = OBS_DIM, 0 if self.map_shape is None else int(np.prod(self.map_shape))
                for slot in np.flatnonzero(trunc):
                    ended.append(wire.EpisodeEnd(int(slot), s.step[slot], s.ret[slot], False))
                    term_vec.append(vec[slot * d : (slot + 1) * d])
                    term_maps.append(maps[slot * ml : (slot + 1) * ml])
                    s.episode[slot] += 1
                    s.step[slot] = 0
                    s.ret[slot] = 0.0
            vec, maps = self._obs(s)
            reply = wire.StepReply(
                sid, req.seq, k, 7, rewards, bytes(k), trunc.tobytes(),
                ended,
                FAKE_METRIC_VALUES * len(ended),
                np.concatenate(term_vec) if term_vec else np.zeros(0, np.float32),
                np.concatenate(term_maps).tobytes() if term_maps else b"",
                vec, maps.tobytes(),
            )
            self.steps_served += 1
            sealed = s.key.seal(wire.encode(reply), req.seq)
        self.session.put(keyexpr.step_results(self.ns, self.wid, lid, sid), self._versioned(sealed))

    def goodbye(self, reason: str = "SIGTERM") -> None:
        payload = wire.encode(wire.Goodbye(self.wid, reason))
        self.session.put(keyexpr.worker_goodbye(self.ns, self.wid), self._versioned(payload))

    def close(self) -> None:
        """The worker disappears (its liveliness token with it)."""
        if self.closed:
            return
        self.closed = True
        self.token.undeclare()
        for entity in self._entities:
            entity.undeclare()
        self.session.close()
