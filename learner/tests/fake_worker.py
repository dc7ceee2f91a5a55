"""A Python stand-in for ``lookout-worker``: the worker side of the protocol over real Zenoh,
stepping :mod:`toy_env` dynamics. Lets the ``ZenohVecEnv`` tests run (placement, auto-reset,
seeding, worker loss, step timeouts, version mismatch) without the Rust daemon.

Also the encoders of the worker-sent messages, checked byte for byte against the golden files.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass, field

import numpy as np
import zenoh

from lookout.wire import codec, keyexpr
from lookout.wire import messages as m
from lookout.wire.codec import Kind, Writer
from lookout.wire.errors import DecodeError

from toy_env import ACTION_DIM, EPISODE_STEPS, OBS_DIM, toy_map, toy_obs, toy_reward


def fake_capability(session_id: int) -> bytes:
    """The capability a fake worker names session ``session_id`` by (fixed: fakes keep no secrets)."""
    return bytes([session_id % 256]) * 16


# --------------------------------------------------------------------------- worker-side encoders
def encode_worker_info(i: m.WorkerInfo) -> bytes:
    w = Writer(Kind.WorkerInfo).string(i.worker_id).string(i.version).u16(i.protocol_version)
    w.string(i.host).u32(i.cores).u32(i.capacity).u32(i.free_slots).strings(i.presets)
    w.u32(i.sessions).u64(i.env_steps_total).f64(i.env_steps_per_s).u64(i.dropped_messages)
    return w.u64(i.forged_messages).u64(i.refused_requests).f64(i.uptime_s).bytes()


def encode_control_reply(r: m.ControlReply) -> bytes:
    w = Writer(Kind.ControlReply)
    if isinstance(r, m.Opened):
        s = r.spec
        w.u32(0).u64(r.session_id).capability(r.capability).string(s.preset).string(s.profile).u32(s.obs_dim)
        w.u64(len(s.obs_parts))
        for part in s.obs_parts:
            w.string(part.name).u32(part.dims)
        w.option(s.map_shape, lambda shape: [w.u32(x) for x in shape])
        w.u32(s.action_dim).f32(s.action_low).f32(s.action_high).u32(s.episode_steps)
        w.f64(s.dt_s).string(s.config_toml)
    elif isinstance(r, m.ObservationBatch):
        w.u32(1).u64(r.session_id).u32(r.num_envs).array(r.obs, "<f4").array(r.maps, "u1")
    elif isinstance(r, m.Closed):
        w.u32(2)
    elif isinstance(r, m.Attr):
        w.u32(3).strings(r.values_json)
    elif isinstance(r, m.AttrSet):
        w.u32(4)
    elif isinstance(r, m.Rendered):
        w.u32(5).u32(r.width_px).u32(r.height_px).array(r.frames, "u1")
    elif isinstance(r, m.ErrorReply):
        w.u32(6).u32(int(r.code)).string(r.message)
    else:
        w.u32(7).u32(r.coverage_rows).u32(r.coverage_cols).u64(len(r.games))
        for g in r.games:
            w.u64(g.game).f64(g.episode_return).u32(g.length).f64(g.mean_ball_confidence)
            w.f64(g.std_ball_confidence).f64(g.mean_robot_confidence).f64(g.std_robot_confidence)
            w.f64(g.ball_visible_fraction).f64(g.mean_visible_robots)
            w.f64(g.ball_localised_fraction).f64(g.robots_localised_fraction).f64(g.field_coverage)
            w.array(g.coverage_counts, "<u4")
    return w.bytes()


def encode_step_reply(r: m.StepReply) -> bytes:
    w = Writer(Kind.StepReply).u64(r.session_id).u64(r.seq).u32(r.num_envs).u32(r.step_time_us)
    w.array(r.rewards, "<f4").array(r.terminated, "u1").array(r.truncated, "u1")
    episodes = np.ascontiguousarray(r.episodes, m.EPISODE_DTYPE)
    w.u64(episodes.size)
    w.out += episodes.tobytes()
    w.array(r.terminal_obs, "<f4").array(r.terminal_maps, "u1").array(r.obs, "<f4").array(r.maps, "u1")
    return w.bytes()


def encode_step_error(e: m.StepError) -> bytes:
    return Writer(Kind.StepError).u64(e.session_id).u64(e.seq).u32(int(e.code)).string(e.message).bytes()


def encode_goodbye(g: m.Goodbye) -> bytes:
    return Writer(Kind.Goodbye).string(g.worker_id).string(g.reason).bytes()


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
        protocol_version: int = codec.PROTOCOL_VERSION,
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
        if self.protocol_version == codec.PROTOCOL_VERSION:
            return payload
        return payload[:4] + self.protocol_version.to_bytes(2, "little") + payload[6:]

    def free_slots(self) -> int:
        return self.capacity - sum(len(s.env_indices) for s in self.sessions.values())

    def _on_info(self, query: zenoh.Query) -> None:
        info = m.WorkerInfo(
            self.wid, "0.0.0-fake", self.protocol_version, "fakehost", 1, self.capacity,
            self.free_slots(), self.presets, len(self.sessions), 0, 0.0, 0, 0, 0, 1.0,
        )
        query.reply(query.key_expr, self._versioned(encode_worker_info(info)))

    def _spec(self) -> m.EnvSpec:
        parts = [m.ObsPart("index", 1), m.ObsPart("episode", 1), m.ObsPart("step", 1), m.ObsPart("mix", 1)]
        return m.EnvSpec("pattern_base", "default", OBS_DIM, parts, self.map_shape, ACTION_DIM, -1.0, 1.0, self.episode_steps, 0.1, "")

    def _on_control(self, query: zenoh.Query) -> None:
        try:
            req = codec.decode_control_request(query.payload.to_bytes())
            reply = self._handle(req)
        except DecodeError as err:
            reply = m.ErrorReply(m.ErrorCode.BadRequest, str(err))
        except Exception as err:  # noqa: BLE001
            code = m.ErrorCode.VersionMismatch if "version" in str(err) else m.ErrorCode.Internal
            reply = m.ErrorReply(code, str(err))
        query.reply(query.key_expr, self._versioned(encode_control_reply(reply)))

    def _obs(self, s: FakeSession) -> tuple[np.ndarray, np.ndarray]:
        vec = np.concatenate([toy_obs(s.run_seed, i, e, t, self.episode_steps) for i, e, t in zip(s.env_indices, s.episode, s.step)])
        vec += np.float32(self.obs_skew)
        if self.map_shape is None:
            return vec, np.zeros(0, np.uint8)
        maps = np.concatenate([toy_map(i, e, t, self.map_shape).ravel() for i, e, t in zip(s.env_indices, s.episode, s.step)])
        return vec, maps

    def _handle(self, req: m.ControlRequest) -> m.ControlReply:
        key = (req.learner_id, req.session_id)
        with self._lock:
            if isinstance(req, m.OpenRequest):
                if req.preset not in self.presets:
                    return m.ErrorReply(m.ErrorCode.UnknownPreset, f"no preset {req.preset!r}")
                if len(req.env_indices) > self.free_slots():
                    return m.ErrorReply(m.ErrorCode.CapacityExhausted, f"worker {self.wid} has {self.free_slots()} free slots, {len(req.env_indices)} requested")
                k = len(req.env_indices)
                firsts = req.first_episodes or [0] * k
                self.sessions[key] = FakeSession(
                    list(req.env_indices), req.run_seed, [e - 1 for e in firsts], [0] * k, [0.0] * k, 0, [{} for _ in range(k)]
                )
                return m.Opened(req.session_id, fake_capability(req.session_id), self._spec())
            s = self.sessions.get(key)
            if s is None or req.capability != fake_capability(req.session_id):
                return m.ErrorReply(m.ErrorCode.UnknownSession, f"no session {req.session_id}")
            if isinstance(req, m.ResetRequest):
                if req.reseed is not None:
                    s.run_seed, s.episode = req.reseed, [-1] * len(s.env_indices)
                s.episode = [e + 1 for e in s.episode]
                s.step = [0] * len(s.env_indices)
                s.ret = [0.0] * len(s.env_indices)
                vec, maps = self._obs(s)
                return m.ObservationBatch(req.session_id, len(s.env_indices), vec, maps)
            if isinstance(req, m.CloseRequest):
                del self.sessions[key]
                return m.Closed()
            slots = req.slots or list(range(len(s.env_indices)))
            if isinstance(req, m.GetAttrRequest):
                if req.name == "episode_index":
                    return m.Attr([json.dumps(s.episode[k]) for k in slots])
                if any(req.name not in s.attrs[k] for k in slots):
                    return m.ErrorReply(m.ErrorCode.UnknownAttribute, f"no attribute {req.name!r}")
                return m.Attr([s.attrs[k][req.name] for k in slots])
            if isinstance(req, m.SetAttrRequest):
                for k in slots:
                    s.attrs[k][req.name] = req.value_json
                return m.AttrSet()
            frames = np.stack([np.full((2, 4, 3), s.env_indices[k] % 256, np.uint8) for k in slots])
            return m.Rendered(4, 2, frames.ravel())

    def _on_step(self, sample: zenoh.Sample) -> None:
        if self.hang:
            return
        chunks = str(sample.key_expr).split("/")
        lid, sid = chunks[5], int(chunks[6])
        req = codec.decode_step_request(sample.payload.to_bytes())
        with self._lock:
            s = self.sessions.get((lid, sid))
            k = len(s.env_indices) if s else 0
            if s is None or req.actions.size != k * ACTION_DIM:
                err = m.StepError(sid, req.seq, m.ErrorCode.BadRequest, f"expected {k * ACTION_DIM} actions, got {req.actions.size}")
                self.session.put(keyexpr.step_errors(self.ns, self.wid, lid, sid), self._versioned(encode_step_error(err)))
                return
            if req.seq <= s.last_seq:
                return
            s.last_seq = req.seq
            actions = req.actions.reshape(k, ACTION_DIM)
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
                    ended.append((slot, s.step[slot], s.ret[slot], 0.5, 0.125, 0.25, 0.0625, 0.75, 1.5, 0.5, 0.25, 0))
                    term_vec.append(vec[slot * d : (slot + 1) * d])
                    term_maps.append(maps[slot * ml : (slot + 1) * ml])
                    s.episode[slot] += 1
                    s.step[slot] = 0
                    s.ret[slot] = 0.0
            vec, maps = self._obs(s)
            reply = m.StepReply(
                sid, req.seq, k, 7, rewards, np.zeros(k, np.uint8), trunc,
                np.array(ended, m.EPISODE_DTYPE),
                np.concatenate(term_vec) if term_vec else np.zeros(0, np.float32),
                np.concatenate(term_maps) if term_maps else np.zeros(0, np.uint8),
                vec, maps,
            )
            self.steps_served += 1
        self.session.put(keyexpr.step_results(self.ns, self.wid, lid, sid), self._versioned(encode_step_reply(reply)))

    def goodbye(self, reason: str = "SIGTERM") -> None:
        payload = encode_goodbye(m.Goodbye(self.wid, reason))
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
