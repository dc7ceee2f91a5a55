"""``ZenohVecEnv``: a Stable-Baselines3 ``VecEnv`` whose envs run in Rust ``lookout-worker``
processes on any number of hosts, reached over Zenoh.

## Description
The active-vision head-control problem of the thesis: four robots and a ball move on a
9 m x 6 m field; robot 0 carries a camera on a pan/tilt neck, and the policy moves the neck
to keep a world model of the ball and the other robots confident. The simulation, the
observation layout, its normalisation and the action mapping live in the Rust sim library
(``sim-server/src/env.rs``) and nowhere else: this class builds its spaces from the
``EnvSpec`` the worker sends.

## Action Space
``Box(action_low, action_high, (action_dim,), float32)`` from the spec: ``Box(-1, 1, (4,))``
for the ``pattern_*`` presets, ``Box(-1, 1, (2,))`` for ``position_*``, ``velocity_*`` and
``absolute_*``. Component x maps to a = (x + 1) / 2 on the worker (``sim-server/src/action.rs``).

## Observation Space
``Box(0, 1, (obs_dim,), float32)``, the concatenation of ``spec.obs_parts``; with a ``*_maps``
preset a ``Dict({"vec": that Box, "map": Box(0, 255, (2, rows, cols), uint8)})``. For
``pattern_base`` (18 floats; source of truth ``sim-server/src/observation.rs``):

| Idx   | Field                                   | Unit                       | Min | Max |
|-------|-----------------------------------------|----------------------------|-----|-----|
| 0-1   | agent position x/9, y/6                 | field fraction (of m)      | 0   | 1   |
| 2-3   | agent heading (sin yaw+1)/2, (cos yaw+1)/2 | -                       | 0   | 1   |
| 4-5   | neck pan, tilt (normalised joint range) | joint-range fraction (rad) | 0   | 1   |
| 6-8   | ball estimate x/9, y/6, confidence      | field fraction, -          | 0   | 1   |
| 9-17  | 3 robot estimates x/9, y/6, confidence  | field fraction, -          | 0   | 1   |

## Rewards
Computed by the worker (``sim-server/src/reward.rs``): visibility of the ball and the robots,
plus the demonstration term in the ``*_demo`` presets.

## Starting State
Motion sources drawn from the episode's random stream, neck at pan 0 and tilt 0, world model
empty. Env ``i`` of a run seeded ``s`` draws episode ``e`` from the stream (s, i, e) only, so
the same seed gives the same trajectories on one worker or ten, whichever worker hosts env i.

## Episode End
Truncation after ``spec.episode_steps`` steps (4000 = 400 s by default); the ``reference``
profile terminates instead. Auto-reset happens on the worker in the same step:
``infos[i]["terminal_observation"]`` holds the last observation, ``infos[i]["TimeLimit.truncated"]``
is ``truncated and not terminated``, and ``infos[i]["episode"] = {"r", "l", "t"}`` plus
``infos[i]["lookout.metrics"]`` (the confidence metrics; see :mod:`lookout.infos`). An env whose
worker is lost (liveliness token gone, goodbye, or no reply within ``step_timeout_s``) returns
a truncated step with its last observation as ``terminal_observation`` and
``infos[i]["lookout.worker_lost"] = True``; its slot is reopened on the remaining workers
(waiting up to ``capacity_wait_s`` for capacity) and continues with its next episode.

## Arguments
| argument             | meaning                                                              | default          |
|----------------------|----------------------------------------------------------------------|------------------|
| `num_envs`           | envs in the vector (global indices 0..N-1, the determinism key)      | -                |
| `env`                | preset name, one of the workers' `presets`                            | `"pattern_base"` |
| `seed`               | run seed (None: random); `seed(s)` replaces it at the next `reset()` | None             |
| `namespace`          | Zenoh key namespace `lookout/<ns>/`                                   | `"default"`      |
| `zenoh_config`       | Zenoh config file path, dict of its JSON5 structure, or `zenoh.Config`| None (defaults)  |
| `connect`            | Zenoh endpoints to connect to, e.g. `["tcp/10.0.0.2:7447"]`           | None             |
| `step_timeout_s`     | a worker that does not answer a step within this is dropped, s        | 5.0              |
| `env_overrides`      | TOML text or nested dict merged over the preset                       | None             |
| `profile`            | simulation profile, `"default"` or `"reference"`                      | `"default"`      |
| `discover_timeout_s` | how long to look for a first worker, s                                | 10.0             |
| `capacity_wait_s`    | how long to wait for enough free slots, s                             | 60.0             |
| `control_timeout_s`  | timeout of one control request (open, reset, attributes, render), s   | 10.0             |
| `render_px_per_m`    | scale of `render()` images, pixels per meter of field                 | 40               |

## Version History
* v0: protocol version 1.
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import re
import secrets
import socket
import time
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvObs, VecEnvStepReturn

from lookout import codec, infos as info_dicts, keyexpr
from lookout import messages as m
from lookout.errors import (
    CapacityShort,
    DecodeError,
    LookoutError,
    Malformed,
    NoWorkersFound,
    ProtocolVersionMismatch,
    StepRefused,
    WorkerErrorReply,
    WorkerTimeout,
)
from lookout.overrides import overrides_toml
from lookout.placement import NotEnoughSlots, WorkerSlots, place
from lookout.session import Session
from lookout.transport import Transport, make_config

log = logging.getLogger("lookout.vec_env")

#: How often discovery re-asks the workers while it waits, seconds.
POLL_S = 0.25
#: How often a capacity wait repeats its message, seconds.
WAIT_LOG_EVERY_S = 5.0


def spaces_from_spec(spec: m.EnvSpec) -> tuple[spaces.Space, spaces.Box]:
    """The gymnasium observation and action spaces of a session's ``EnvSpec``."""
    vec = spaces.Box(0.0, 1.0, (spec.obs_dim,), np.float32)
    obs: spaces.Space = vec
    if spec.map_shape is not None:
        obs = spaces.Dict({"vec": vec, "map": spaces.Box(0, 255, tuple(spec.map_shape), np.uint8)})
    action = spaces.Box(spec.action_low, spec.action_high, (spec.action_dim,), np.float32)
    return obs, action


def default_learner_id() -> str:
    """``<host>-<pid>-<random>``, a valid key segment unique to this learner."""
    host = re.sub(r"[^A-Za-z0-9_.-]", "-", socket.gethostname())[:32] or "host"
    return f"{host}-{os.getpid()}-{secrets.token_hex(4)}"


class ZenohVecEnv(VecEnv):
    """SB3 ``VecEnv`` over lookout workers; see the module docs for spaces and semantics."""

    def __init__(
        self,
        num_envs: int,
        env: str = "pattern_base",
        *,
        seed: int | None = None,
        namespace: str = keyexpr.DEFAULT_NAMESPACE,
        zenoh_config: Any = None,
        connect: Sequence[str] | None = None,
        step_timeout_s: float = 5.0,
        env_overrides: None | str | Mapping[str, Any] = None,
        profile: str = "default",
        discover_timeout_s: float = 10.0,
        capacity_wait_s: float = 60.0,
        control_timeout_s: float = 10.0,
        render_px_per_m: int = 40,
        learner_id: str | None = None,
    ) -> None:
        # Everything close() looks at exists before anything can fail.
        self._closed = False
        self.waiting = False
        self._sessions: list[Session] = []
        self.transport: Transport | None = None
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, not {num_envs}")
        self.env_name = env
        self.namespace = keyexpr.validate_segment(namespace)
        self.learner_id = keyexpr.validate_segment(learner_id or default_learner_id())
        self.profile = profile
        self.step_timeout_s = float(step_timeout_s)
        self.discover_timeout_s = float(discover_timeout_s)
        self.capacity_wait_s = float(capacity_wait_s)
        self.control_timeout_s = float(control_timeout_s)
        self.render_px_per_m = int(render_px_per_m)
        self._overrides = overrides_toml(env_overrides)
        self._run_seed = secrets.randbits(63) if seed is None else _check_seed(seed)
        self._pending_seed: int | None = None
        self._session_ids = itertools.count(1)
        self._excluded: dict[str, str] = {}  # worker id -> why it is not used again
        self._lost_workers: dict[str, str] = {}
        self._events_seen = -1
        self._spec: m.EnvSpec | None = None
        self._n = num_envs
        self._ep_num = np.full(num_envs, -1, np.int64)  # current episode of each env's stream
        self._ready = False
        self._last_obs: VecEnvObs | None = None
        self._last_options_json = "{}"
        self._deadline = 0.0
        self._render_mode = "rgb_array"
        #: Data-plane messages that did not decode or arrived late/duplicated, dropped.
        self.dropped_messages = 0
        #: Worker-side stepping time of the last step, microseconds (the slowest session).
        self.last_step_time_us = 0
        self._t0 = time.monotonic()
        try:
            self.transport = Transport(self.namespace, self.learner_id, make_config(zenoh_config, connect))
            self._open(np.arange(num_envs), None, self.discover_timeout_s)
        except BaseException:
            self.close()
            raise
        assert self._spec is not None
        observation_space, action_space = spaces_from_spec(self._spec)
        super().__init__(num_envs, observation_space, action_space)

    # ================================================================= the VecEnv contract
    def reset(self) -> VecEnvObs:
        self._check_open()
        dead: list[tuple[Session, str]] = []
        if self.waiting:  # a pending step is cancelled: collect and discard it
            _, dead = self._collect()
            self.waiting = False
        dead += self._sessions_of_lost_workers()
        options_json = self._options_json()
        reseed, self._pending_seed = self._pending_seed, None
        if reseed is not None:
            self._run_seed = reseed
            target = np.zeros(self._n, np.int64)
        else:
            target = self._ep_num + 1
        obs = self._new_obs()
        reopened = self._reopen(dead, target) if dead else []
        old = [s for s in self._sessions if s not in reopened]
        self._reset_sessions(old, reseed, options_json, target, obs)
        self._reset_sessions(reopened, None, options_json, target, obs)
        self._ep_num = target
        self._last_options_json = options_json
        self.reset_infos = [{} for _ in range(self._n)]
        self._reset_seeds()
        self._reset_options()
        self._last_obs = obs
        self._ready = True
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._check_open()
        if not self._ready:
            raise RuntimeError("call reset() before step(): the envs have no episode yet")
        if self.waiting:
            raise RuntimeError("step_async() called twice without step_wait()")
        assert self._spec is not None
        actions = np.asarray(actions)
        if actions.size != self._n * self._spec.action_dim:
            raise ValueError(
                f"expected {self._n} x {self._spec.action_dim} actions, got shape {actions.shape}"
            )
        actions = actions.reshape(self._n, self._spec.action_dim)
        self._poll_events()
        self._deadline = time.monotonic() + self.step_timeout_s
        assert self.transport is not None
        self.transport.arm(self._deadline)
        for s in self._sessions:
            if s.worker_id not in self._lost_workers:
                s.seq += 1
                s.publisher.put(s.encoder.encode(s.seq, actions[s.sel]))
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        replies, dead = self._collect()
        self.waiting = False
        assert self._spec is not None
        n = self._n
        obs = self._new_obs()
        rewards = np.zeros(n, np.float32)
        terminated = np.zeros(n, bool)
        truncated = np.zeros(n, bool)
        infos = info_dicts.new_infos(n)
        elapsed = time.monotonic() - self._t0
        slowest = 0
        for s, r in replies.items():
            self._check_step_reply(s, r)
            rewards[s.sel] = r.rewards
            terminated[s.sel] = r.terminated
            truncated[s.sel] = r.truncated
            self._write_obs(obs, s, r.obs, r.maps)
            if r.episodes.shape[0]:
                info_dicts.fill_episode_ends(infos, r, s.env_indices, self._spec, elapsed)
            slowest = max(slowest, r.step_time_us)
        self.last_step_time_us = slowest
        if dead:
            lost = np.sort(np.concatenate([s.env_indices for s, _ in dead]))
            reopened = self._reopen(dead, self._ep_num + 1)
            self._reset_sessions(reopened, None, self._last_options_json, self._ep_num + 1, obs)
            info_dicts.fill_worker_lost(infos, lost, self._last_obs)
            truncated[lost] = True
            terminated[lost] = False
        dones = terminated | truncated
        self._ep_num[dones] += 1
        self._last_obs = obs
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Drains a pending step, closes every session, the token and the Zenoh session.
        Idempotent."""
        if self._closed:
            return
        self._closed = True
        transport = self.transport
        if transport is None:
            return
        try:
            if self.waiting:
                try:
                    self._collect()
                except LookoutError as err:
                    log.debug("ignoring %s while draining the last step", err)
                self.waiting = False
            lost = transport.alive()
            closable = [s for s in self._sessions if s.worker_id in lost]
            if closable:
                requests = [(s.worker_id, m.CloseRequest(self.learner_id, s.session_id)) for s in closable]
                transport.control_many(requests, min(2.0, self.control_timeout_s))
            for s in self._sessions:
                s.close()
            self._sessions = []
        finally:
            transport.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Sets the run seed used from the next ``reset()`` on: env ``i`` then draws episode
        ``e`` from the stream (seed, i, e), on whichever worker it runs. Returns the run seed
        once per env (unlike SB3's per-env ``seed + i``, the env index is part of the stream)."""
        if seed is None:
            seed = int(np.random.randint(0, np.iinfo(np.uint32).max, dtype=np.uint32))
        self._pending_seed = _check_seed(seed)
        self._seeds = [self._pending_seed] * self._n
        return list(self._seeds)

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        targets = self._indices(indices)
        if attr_name == "render_mode":
            return [self._render_mode] * len(targets)
        out: list[Any] = [None] * len(targets)
        groups = self._group(targets)
        requests = [(s.worker_id, m.GetAttrRequest(self.learner_id, s.session_id, attr_name, slots)) for s, slots, _ in groups]
        for (s, slots, positions), res in zip(groups, self._control(requests), strict=True):
            if not isinstance(res, m.Attr) or len(res.values_json) != len(slots):
                raise self._attr_error(s, f"GetAttr {attr_name!r}", res)
            for pos, text in zip(positions, res.values_json, strict=True):
                out[pos] = json.loads(text)
        return out

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        value_json = json.dumps(value, default=_json_default)
        groups = self._group(self._indices(indices))
        requests = [
            (s.worker_id, m.SetAttrRequest(self.learner_id, s.session_id, attr_name, value_json, slots))
            for s, slots, _ in groups
        ]
        for (s, _, _), res in zip(groups, self._control(requests), strict=True):
            if not isinstance(res, m.AttrSet):
                raise self._attr_error(s, f"SetAttr {attr_name!r}", res)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """The Rust envs have no Python methods; the gymnasium ones that map onto the protocol
        are served: ``render``, ``get_wrapper_attr(name)``, ``set_wrapper_attr(name, value)``."""
        if method_name == "render":
            return self._render(self._indices(indices))
        if method_name == "get_wrapper_attr":
            return self.get_attr(*method_args, indices=indices, **method_kwargs)
        if method_name == "set_wrapper_attr":
            self.set_attr(*method_args, indices=indices, **method_kwargs)
            return [None] * len(self._indices(indices))
        raise AttributeError(
            f"lookout envs run in Rust and have no method {method_name!r}; env_method serves "
            "'render', 'get_wrapper_attr' and 'set_wrapper_attr' (use get_attr/set_attr for attributes)"
        )

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Always False: the envs are not gymnasium objects (episode stats come in infos)."""
        return [False] * len(self._indices(indices))

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            warnings.warn(f"The render mode is {self.render_mode}, but this method assumes it is `rgb_array`.")
            return [None] * self._n
        return self._render(list(range(self._n)))

    # ================================================================= public extras
    @property
    def spec(self) -> m.EnvSpec:
        """The ``EnvSpec`` the workers sent (spaces, episode length, resolved config TOML)."""
        assert self._spec is not None
        return self._spec

    @property
    def run_seed(self) -> int:
        """The run seed the envs' streams derive from now."""
        return self._run_seed

    def placement(self) -> list[tuple[str, list[int]]]:
        """``(worker_id, global env indices)`` of every open session."""
        return [(s.worker_id, s.env_indices.tolist()) for s in self._sessions]

    # ================================================================= data plane internals
    def _collect(self) -> tuple[dict[Session, m.StepReply], list[tuple[Session, str]]]:
        """Receives one reply per live session until all arrived, their worker is lost, or the
        deadline passes; late, duplicate and undecodable messages are counted and dropped."""
        assert self.transport is not None
        transport = self.transport
        pending = {s.session_id: s for s in self._sessions}
        replies: dict[Session, m.StepReply] = {}
        dead: list[tuple[Session, str]] = []
        try:
            while pending:
                if transport.events != self._events_seen:
                    self._poll_events()
                    for sid, s in list(pending.items()):
                        if s.worker_id in self._lost_workers:
                            dead.append((s, self._lost_workers[s.worker_id]))
                            del pending[sid]
                    continue
                if time.monotonic() >= self._deadline:
                    for s in pending.values():
                        reason = f"no step reply within {self.step_timeout_s:g} s"
                        self._exclude(s.worker_id, reason)
                        dead.append((s, reason))
                    break
                payload = transport.recv()
                if not payload:
                    continue  # a wake-up: re-check events and the deadline
                try:
                    reply = codec.decode_step_reply(payload)
                except DecodeError as err:
                    self.dropped_messages += 1
                    log.debug("dropped a step message: %s", err)
                    continue
                s = pending.get(reply.session_id)
                if s is None or reply.seq != s.seq:
                    self.dropped_messages += 1
                    continue
                del pending[reply.session_id]
                replies[s] = reply
        finally:
            transport.disarm()
        return replies, dead

    def _poll_events(self) -> None:
        """Takes liveliness/goodbye losses and step errors from the transport."""
        assert self.transport is not None
        self._events_seen = self.transport.events
        for wid, why in self.transport.take_lost().items():
            if any(s.worker_id == wid for s in self._sessions):
                self._lost_workers[wid] = why
        errors = self.transport.take_step_errors()
        for wid, err in errors:
            if any(s.session_id == err.session_id and s.worker_id == wid for s in self._sessions):
                raise StepRefused(wid, err.code.name, err.message)

    def _sessions_of_lost_workers(self) -> list[tuple[Session, str]]:
        self._poll_events()
        return [(s, self._lost_workers[s.worker_id]) for s in self._sessions if s.worker_id in self._lost_workers]

    def _check_step_reply(self, s: Session, r: m.StepReply) -> None:
        spec, k, e = s.spec, s.k, r.episodes.shape[0]
        sizes = (r.num_envs, r.rewards.size, r.terminated.size, r.truncated.size)
        ok = sizes == (k, k, k, k)
        ok = ok and r.obs.size == k * spec.obs_dim and r.maps.size == k * spec.map_len
        ok = ok and r.terminal_obs.size == e * spec.obs_dim and r.terminal_maps.size == e * spec.map_len
        if not ok or (e and int(r.episodes["slot"].max()) >= k):
            raise Malformed(f"step reply of worker {s.worker_id} session {s.session_id} does not match its {k} envs")

    def _new_obs(self) -> VecEnvObs:
        spec = self.spec
        vec = np.empty((self._n, spec.obs_dim), np.float32)
        if spec.map_shape is None:
            return vec
        return {"vec": vec, "map": np.empty((self._n, *spec.map_shape), np.uint8)}

    def _write_obs(self, obs: VecEnvObs, s: Session, vec: np.ndarray, maps: np.ndarray) -> None:
        spec = s.spec
        if isinstance(obs, dict):
            obs["vec"][s.sel] = vec.reshape(s.k, spec.obs_dim)
            obs["map"][s.sel] = maps.reshape(s.k, *spec.map_shape)
        else:
            obs[s.sel] = vec.reshape(s.k, spec.obs_dim)

    # ================================================================= sessions and placement
    def _open(self, indices: np.ndarray, first_episodes: np.ndarray | None, find_timeout_s: float) -> list[Session]:
        """Opens sessions for the global env ``indices`` on the workers with free slots,
        waiting (bounded) for capacity; ``first_episodes`` (indexed by global env index) makes
        reopened slots continue their episode numbering."""
        assert self.transport is not None
        opened: list[Session] = []
        remaining = [int(i) for i in indices]
        t0 = time.monotonic()
        while remaining:
            workers = self._find_workers(len(remaining), find_timeout_s, t0)
            plan = place(remaining, [WorkerSlots(w.worker_id, w.free_slots) for w in workers])
            requests = []
            for wid, idx in plan:
                firsts = [] if first_episodes is None else [int(first_episodes[i]) for i in idx]
                req = m.OpenRequest(
                    self.learner_id, next(self._session_ids), self.env_name, self._overrides,
                    self.profile, self._run_seed, idx, firsts,
                )
                requests.append((wid, req))
            remaining = []
            for (wid, req), res in zip(requests, self.transport.control_many(requests, self.control_timeout_s), strict=True):
                if isinstance(res, m.Opened):
                    s = self._new_session(wid, req, res.spec)
                    self._sessions.append(s)
                    opened.append(s)
                elif isinstance(res, m.ErrorReply) and res.code == m.ErrorCode.CapacityExhausted:
                    log.info(">> [learner] worker %s is full (%s); placing its envs again", wid, res.message)
                    remaining += req.env_indices
                elif isinstance(res, WorkerTimeout):
                    self._exclude(wid, "it did not answer an Open request")
                    remaining += req.env_indices
                else:
                    raise self._reply_error(wid, "Open", res)
        self._spec = self._spec or opened[0].spec
        return opened

    def _reopen(self, dead: list[tuple[Session, str]], target: np.ndarray) -> list[Session]:
        """Drops the sessions of lost workers and reopens their envs elsewhere at episode
        ``target[i]`` (not yet reset)."""
        indices = np.sort(np.concatenate([s.env_indices for s, _ in dead]))
        for s, why in dead:
            log.warning(
                ">> [learner] worker %s lost (%s): envs %s truncated, reopening them on the other workers",
                s.worker_id, why, s.env_indices.tolist(),
            )
            self._drop_session(s)
        return self._open(indices, target, self.capacity_wait_s)

    def _reset_sessions(
        self, sessions: list[Session], reseed: int | None, options_json: str, target: np.ndarray, obs: VecEnvObs
    ) -> None:
        """Resets ``sessions`` and writes their first observations into ``obs``; a session
        whose worker is gone or does not answer is reopened elsewhere at ``target``."""
        if not sessions:
            return
        requests = [(s.worker_id, m.ResetRequest(self.learner_id, s.session_id, reseed, options_json)) for s in sessions]
        failed: list[tuple[Session, str]] = []
        for s, res in zip(sessions, self._control(requests), strict=True):
            if isinstance(res, m.ObservationBatch):
                if res.num_envs != s.k or res.obs.size != s.k * s.spec.obs_dim or res.maps.size != s.k * s.spec.map_len:
                    raise Malformed(f"reset reply of worker {s.worker_id} does not match its {s.k} envs")
                self._write_obs(obs, s, res.obs, res.maps)
            elif isinstance(res, WorkerTimeout):
                self._exclude(s.worker_id, "it did not answer a Reset request")
                failed.append((s, "it did not answer a Reset request"))
            else:
                raise self._reply_error(s.worker_id, "Reset", res)
        if failed:
            reopened = self._reopen(failed, target)
            self._reset_sessions(reopened, None, options_json, target, obs)

    def _find_workers(self, needed: int, no_worker_timeout_s: float, t0: float) -> list[m.WorkerInfo]:
        """Workers offering the preset with at least ``needed`` free slots in total; polls
        until they exist, raising NoWorkersFound / CapacityShort / the version mismatch."""
        assert self.transport is not None
        last_log = 0.0
        while True:
            answers = self.transport.worker_infos(min(2.0, self.control_timeout_s))
            infos = [a for a in answers if isinstance(a, m.WorkerInfo) and a.protocol_version == codec.PROTOCOL_VERSION]
            mismatched = [a for a in answers if isinstance(a, ProtocolVersionMismatch)]
            mismatched += [
                ProtocolVersionMismatch(codec.PROTOCOL_VERSION, a.protocol_version, f"worker {a.worker_id}")
                for a in answers if isinstance(a, m.WorkerInfo) and a.protocol_version != codec.PROTOCOL_VERSION
            ]
            usable = [w for w in infos if w.worker_id not in self._excluded and w.worker_id not in self._lost_workers]
            if infos and not any(self.env_name in w.presets for w in infos):
                offered = sorted({p for w in infos for p in w.presets})
                raise LookoutError(f"no worker in namespace {self.namespace!r} offers preset {self.env_name!r}; offered: {', '.join(offered)}")
            usable = [w for w in usable if self.env_name in w.presets]
            free = sum(w.free_slots for w in usable)
            waited = time.monotonic() - t0
            if usable and free >= needed:
                return usable
            if not usable and waited >= no_worker_timeout_s:
                if mismatched and not infos:
                    raise mismatched[0]
                tokens = self.transport.worker_tokens(1.0)
                detail = f"{len(tokens)} worker tokens seen but no usable info reply" if tokens else ""
                raise NoWorkersFound(self.namespace, no_worker_timeout_s, detail)
            if usable and waited >= self.capacity_wait_s:
                raise CapacityShort(self.namespace, needed, free, round(waited, 1))
            if usable and time.monotonic() - last_log >= WAIT_LOG_EVERY_S:
                last_log = time.monotonic()
                log.warning(
                    ">> [learner] waiting for %d free env slots in namespace %r: %d free on %d workers "
                    "(waiting up to %g s)", needed, self.namespace, free, len(usable), self.capacity_wait_s,
                )
            time.sleep(POLL_S)

    def _new_session(self, wid: str, req: m.OpenRequest, spec: m.EnvSpec) -> Session:
        if self._spec is not None and _space_key(spec) != _space_key(self._spec):
            raise LookoutError(
                f"worker {wid} reports other spaces for {self.env_name!r} than the first worker "
                f"({_space_key(spec)} vs {_space_key(self._spec)}): run one lookout release everywhere"
            )
        assert self.transport is not None
        return Session.open(self.transport, wid, req.session_id, np.asarray(req.env_indices, np.int64), spec)

    def _drop_session(self, s: Session) -> None:
        self._sessions.remove(s)
        s.close()
        if not any(o.worker_id == s.worker_id for o in self._sessions):
            self._lost_workers.pop(s.worker_id, None)

    def _exclude(self, wid: str, why: str) -> None:
        if wid not in self._excluded:
            log.warning(">> [learner] not using worker %s again in this run: %s", wid, why)
            self._excluded[wid] = why

    # ================================================================= control helpers
    def _control(self, requests: list[tuple[str, m.ControlRequest]]) -> list[Any]:
        assert self.transport is not None
        return self.transport.control_many(requests, self.control_timeout_s)

    def _reply_error(self, wid: str, what: str, res: Any) -> Exception:
        if isinstance(res, m.ErrorReply):
            if res.code == m.ErrorCode.VersionMismatch:
                found = re.search(r"speaks v(\d+)", res.message)
                theirs = int(found.group(1)) if found else -1
                return ProtocolVersionMismatch(codec.PROTOCOL_VERSION, theirs, f"worker {wid}")
            return WorkerErrorReply(wid, what, res.code.name, res.message)
        if isinstance(res, Exception):
            return res
        return LookoutError(f"worker {wid} answered {what} with an unexpected {type(res).__name__}")

    def _attr_error(self, s: Session, what: str, res: Any) -> Exception:
        if isinstance(res, m.ErrorReply) and res.code == m.ErrorCode.UnknownAttribute:
            return AttributeError(f"worker {s.worker_id}: {res.message}")
        return self._reply_error(s.worker_id, what, res)

    def _render(self, targets: list[int]) -> list[np.ndarray]:
        out: list[Any] = [None] * len(targets)
        groups = self._group(targets)
        requests = [(s.worker_id, m.RenderRequest(self.learner_id, s.session_id, slots, self.render_px_per_m)) for s, slots, _ in groups]
        for (s, slots, positions), res in zip(groups, self._control(requests), strict=True):
            if not isinstance(res, m.Rendered):
                raise self._reply_error(s.worker_id, "Render", res)
            images = res.images().copy()
            if images.shape[0] != len(slots):
                raise Malformed(f"worker {s.worker_id} rendered {images.shape[0]} frames for {len(slots)} envs")
            for pos, image in zip(positions, images, strict=True):
                out[pos] = image
        return out

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return [range(self._n)[i] for i in self._get_indices(indices)]

    def _group(self, targets: list[int]) -> list[tuple[Session, list[int], list[int]]]:
        """``(session, slots, positions in targets)`` for the sessions hosting ``targets``."""
        where: dict[int, tuple[Session, int]] = {}
        for s in self._sessions:
            for slot, i in enumerate(s.env_indices.tolist()):
                where[i] = (s, slot)
        groups: dict[int, tuple[Session, list[int], list[int]]] = {}
        for pos, i in enumerate(targets):
            s, slot = where[i]
            group = groups.setdefault(s.session_id, (s, [], []))
            group[1].append(slot)
            group[2].append(pos)
        return list(groups.values())

    def _options_json(self) -> str:
        first = self._options[0]
        if any(o != first for o in self._options):
            raise ValueError("lookout workers take one reset options object for all envs; got different ones per env")
        return json.dumps(first, default=_json_default) if first else "{}"

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("this ZenohVecEnv is closed")


def _space_key(spec: m.EnvSpec) -> tuple:
    return (spec.obs_dim, spec.map_shape, spec.action_dim, spec.action_low, spec.action_high)


def _check_seed(seed: int) -> int:
    seed = int(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed must be in [0, 2**64), not {seed}")
    return seed


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot send {type(value).__name__} {value!r} as JSON")
