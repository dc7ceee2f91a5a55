"""``ZenohVecEnv``: a Stable-Baselines3 ``VecEnv`` whose envs run in Rust ``lookout-worker``
processes on any number of hosts, reached over Zenoh.

## Description
Whatever environment the workers serve (``lookout-env-api``): the simulation of
``sim-server/sim`` (its observation layout, normalisation, action mapping and rewards are
documented there, ``cargo doc -p lookout-sim``, and nowhere else), the CartPole example, or a
user's own. This class knows none of them: it builds its spaces from the ``EnvSpec`` the
workers send, and names the episode metrics as the spec does.

## Action Space
``Box(action_low, action_high, (action_dim,), float32)`` from the spec.

## Observation Space
``Box(0, 1, (obs_dim,), float32)``, the concatenation of ``spec.obs_parts``; with a
``spec.map_shape`` a ``Dict({"vec": that Box, "map": Box(0, 255, map_shape, uint8)})``.

## Rewards
Computed by the worker's environment.

## Starting State
Drawn by the environment from the episode's stream: env ``i`` of a run seeded ``s`` draws
episode ``e`` from (s, i, e) only, so the same seed gives the same trajectories on one worker
or ten, whichever worker hosts env i.

## Episode End
Termination or truncation as the environment decides (the time limit is
``spec.episode_steps`` steps). Auto-reset happens on the worker in the same step:
``infos[i]["terminal_observation"]`` holds the last observation, ``infos[i]["TimeLimit.truncated"]``
is ``truncated and not terminated``, and ``infos[i]["episode"] = {"r", "l", "t"}`` plus
``infos[i]["lookout.metrics"]`` (the env's metrics, named by its spec; see :mod:`lookout.client.infos`). An env whose
worker is lost (liveliness token gone, after its goodbye or not, or no reply within ``step_timeout_s``) returns
a truncated step with its last observation as ``terminal_observation`` and
``infos[i]["lookout.worker_lost"] = True``; its slot is reopened on the remaining workers
(waiting up to ``capacity_wait_s`` for capacity) and continues with its next episode.

## Rebalancing
A worker that joins mid-run, or comes back after a cut, gets envs at their next episode
boundary when the placement is uneven by at least ``rebalance_min_envs`` envs; the move is
invisible to SB3 (the same observations, checked bit for bit) and keeps one data-plane message
per worker per step. See :mod:`lookout.client.rebalance`.

## Arguments
| argument             | meaning                                                              | default          |
|----------------------|----------------------------------------------------------------------|------------------|
| `num_envs`           | envs in the vector (global indices 0..N-1, the determinism key)      | -                |
| `env`                | preset name, one of the workers' `presets`                            | `"pattern_base"` |
| `seed`               | run seed (None: random); `seed(s)` replaces it at the next `reset()` | None             |
| `namespace`          | Zenoh key namespace `lookout/<ns>/`                                   | `"default"`      |
| `zenoh_config`       | Zenoh config file path, dict of its JSON5 structure, or `zenoh.Config`| None: `$ZENOH_CONFIG`, else local (peer, multicast on `lo`) |
| `connect`            | Zenoh endpoints to connect to, e.g. `["tcp/10.0.0.2:7447"]`           | None             |
| `multicast`          | force multicast scouting on/off (None: as the config says)            | None             |
| `step_timeout_s`     | a worker that does not answer a step within this is dropped, s        | 5.0              |
| `env_overrides`      | TOML text or nested dict merged over the preset                       | None             |
| `profile`            | the env's profile, one the workers list in `WorkerInfo.profiles`; `""`: the workers' `default_profile` | `""` |
| `discover_timeout_s` | how long to look for a first worker, s                                | 10.0             |
| `capacity_wait_s`    | how long to wait for enough free slots, s                             | 60.0             |
| `control_timeout_s`  | timeout of one control request (open, reset, attributes, render), s   | 10.0             |
| `render_px_per_m`    | scale of `render()` images, pixels per metre of the scene             | 40               |
| `rebalance`          | move envs to joining workers at episode boundaries                    | True             |
| `rebalance_min_envs` | move only when at least this many envs are above their fair share    | None: max(1, N // 8) |

## Version History
* v0: protocol version 1.
* v1: protocol version 4, metrics named by the spec.
"""

from __future__ import annotations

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

from lookout.client import infos as info_dicts
from lookout.client.fleet import Fleet, FleetSettings, reply_error
from lookout.client.meter import StepMeter
from lookout.client.overrides import overrides_toml
from lookout.client.rebalance import Rebalancer
from lookout.client.session import Session
from lookout.client.sim_presets import gym_id
from lookout.client.transport import Transport, make_config
from lookout.version import __version__
from lookout import wire
from lookout.wire import keyexpr
from lookout.wire.errors import AccessRefused, DecodeError, LookoutError, Malformed

log = logging.getLogger("lookout.vec_env")


def spaces_from_spec(spec: wire.EnvSpec) -> tuple[spaces.Space, spaces.Box]:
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
        multicast: bool | None = None,
        step_timeout_s: float = 5.0,
        env_overrides: None | str | Mapping[str, Any] = None,
        profile: str = "",
        discover_timeout_s: float = 10.0,
        capacity_wait_s: float = 60.0,
        control_timeout_s: float = 10.0,
        render_px_per_m: int = 40,
        learner_id: str | None = None,
        rebalance: bool = True,
        rebalance_min_envs: int | None = None,
    ) -> None:
        # Everything close() looks at exists before anything can fail.
        self._closed = False
        self.waiting = False
        self.transport: Transport | None = None
        self._fleet: Fleet | None = None
        self._rebalancer: Rebalancer | None = None
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, not {num_envs}")
        self.env_name = env
        self.namespace = keyexpr.validate_segment(namespace)
        self.learner_id = keyexpr.validate_segment(learner_id or default_learner_id())
        self.step_timeout_s = float(step_timeout_s)
        self.render_px_per_m = int(render_px_per_m)
        settings = FleetSettings(
            env_name=env,
            profile=profile,
            overrides_toml=overrides_toml(env_overrides),
            discover_timeout_s=float(discover_timeout_s),
            capacity_wait_s=float(capacity_wait_s),
            control_timeout_s=float(control_timeout_s),
        )
        run_seed = secrets.randbits(63) if seed is None else _check_seed(seed)
        self._n = num_envs
        self._pending_seed: int | None = None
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
        #: Env steps taken and their recent rate, as the learner's info queryable reports them.
        self.meter = StepMeter(self._t0)
        try:
            config = make_config(zenoh_config, connect, multicast=multicast)
            self.transport = Transport(self.namespace, self.learner_id, config, info=self.learner_info, meter=self.meter)
            self._fleet = Fleet(self.transport, settings, run_seed)
            self._fleet.open(np.arange(num_envs), None, settings.discover_timeout_s)
            if rebalance:
                min_envs = max(1, num_envs // 8) if rebalance_min_envs is None else rebalance_min_envs
                self._rebalancer = Rebalancer(self._fleet, min_envs, self._new_obs, self._writer)
        except BaseException:
            self.close()
            raise
        observation_space, action_space = spaces_from_spec(self.env_spec)
        super().__init__(num_envs, observation_space, action_space)
        # Rendered frames (``VecVideoRecorder``) play at the control rate.
        self.metadata["render_fps"] = max(1, round(1.0 / self.env_spec.dt_s))

    # ================================================================= the VecEnv contract
    def reset(self) -> VecEnvObs:
        fleet = self._open_fleet()
        dead: list[tuple[Session, str]] = []
        if self.waiting:  # a pending step is cancelled: collect and discard it
            try:
                _, dead = self._collect(*self._new_batch())
            finally:
                self.waiting = False
        known = {s for s, _ in dead}
        dead += [d for d in fleet.dead_sessions() if d[0] not in known]
        options_json = self._options_json()
        reseed, self._pending_seed = self._pending_seed, None
        if reseed is not None:
            fleet.run_seed = reseed
            target = np.zeros(self._n, np.int64)
        else:
            target = self._ep_num + 1
        obs = self._new_obs()
        write = self._writer(obs)
        reopened = fleet.reopen(dead, target) if dead else []
        fleet.reset([s for s in fleet.sessions if s not in reopened], reseed, options_json, target, write)
        fleet.reset(reopened, None, options_json, target, write)
        self._ep_num = target
        self._last_options_json = options_json
        self.reset_infos = [{} for _ in range(self._n)]
        self._reset_seeds()
        self._reset_options()
        if self._rebalancer is not None:
            self._rebalancer.after_step(np.ones(self._n, bool), self._ep_num, obs, options_json)
        self._last_obs = obs
        self._ready = True
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        fleet = self._open_fleet()
        if not self._ready:
            raise RuntimeError("call reset() before step(): the envs have no episode yet")
        if self.waiting:
            raise RuntimeError("step_async() called twice without step_wait()")
        action_dim = self.env_spec.action_dim
        actions = np.ascontiguousarray(actions, np.float32)
        if actions.size != self._n * action_dim:
            raise ValueError(f"expected {self._n} x {action_dim} actions, got shape {actions.shape}")
        actions = actions.reshape(self._n, action_dim)
        if fleet.has_events():
            fleet.poll_events()
        self._deadline = time.monotonic() + self.step_timeout_s
        assert self.transport is not None
        self.transport.arm(self._deadline)
        lost = fleet.lost_workers
        for s in fleet.sessions:
            if s.worker_id not in lost:
                s.seq += 1
                s.publisher.put(s.encoder.encode(s.seq, actions[s.sel]))
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, flags = self._new_batch()
        try:
            ended, dead = self._collect(obs, rewards, flags)
        finally:
            self.waiting = False
        terminated, truncated = flags.view(bool)
        infos = info_dicts.new_infos(self._n)
        if ended:
            elapsed = time.monotonic() - self._t0
            for s, reply in ended:
                info_dicts.fill_episode_ends(infos, reply, s.env_indices, self.env_spec, elapsed)
        self.meter.env_steps_total += self._n
        if dead:
            fleet = self._open_fleet()
            lost = np.sort(np.concatenate([s.env_indices for s, _ in dead]))
            target = self._ep_num + 1
            fleet.reset(fleet.reopen(dead, target), None, self._last_options_json, target, self._writer(obs))
            info_dicts.fill_worker_lost(infos, lost, self._last_obs)
            truncated[lost] = True
            terminated[lost] = False
        dones = terminated | truncated
        self._ep_num[dones] += 1
        if self._fleet is not None and self._fleet.returned:
            self._fleet.close_stale()
        if self._rebalancer is not None and dones.any():
            self._rebalancer.after_step(dones, self._ep_num, obs, self._last_options_json)
        self._last_obs = obs
        return obs, rewards, dones, infos

    def close(self) -> None:
        """Drains a pending step, closes every session, the token and the Zenoh session.
        Idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            if self.waiting and self._fleet is not None:
                try:
                    self._collect(*self._new_batch())
                except LookoutError as err:
                    log.debug("ignoring %s while draining the last step", err)
                self.waiting = False
            if self._fleet is not None:
                self._fleet.close()
        finally:
            if self.transport is not None:
                self.transport.close()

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
        fleet = self._open_fleet()
        out: list[Any] = [None] * len(targets)
        groups = fleet.group(targets)
        lid = self.learner_id
        requests = [(s.worker_id, wire.GetAttrRequest(lid, s.session_id, s.capability, attr_name, slots)) for s, slots, _ in groups]
        for (s, slots, positions), res in zip(groups, fleet.control(requests), strict=True):
            if not isinstance(res, wire.AttrReply) or len(res.values_json) != len(slots):
                raise _attr_error(s, f"GetAttr {attr_name!r}", res)
            for where, text in zip(positions, res.values_json, strict=True):
                try:
                    value = json.loads(text)
                except json.JSONDecodeError as err:
                    raise Malformed(f"worker {s.worker_id} sent {attr_name!r} as invalid JSON: {err}") from None
                for pos in where:
                    out[pos] = value
        return out

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        fleet = self._open_fleet()
        value_json = json.dumps(value, default=_json_default)
        targets = self._indices(indices)
        groups = fleet.group(targets)
        lid = self.learner_id
        requests = [
            (s.worker_id, wire.SetAttrRequest(lid, s.session_id, s.capability, attr_name, value_json, slots)) for s, slots, _ in groups
        ]
        for (s, _, _), res in zip(groups, fleet.control(requests), strict=True):
            if not isinstance(res, wire.AttrSet):
                raise _attr_error(s, f"SetAttr {attr_name!r}", res)
        fleet.record_attr(attr_name, targets, value_json)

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
    def env_spec(self) -> wire.EnvSpec:
        """The wire ``EnvSpec`` the workers sent (spaces, episode length, resolved config TOML)."""
        assert self._fleet is not None and self._fleet.spec is not None
        return self._fleet.spec

    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:
        """The gymnasium ``EnvSpec`` of the preset, ``lookout/<Preset>-v0`` as ``import lookout``
        registers it, in the meaning SB3 and gymnasium give ``spec`` (``VecMonitor`` reads its
        ``id``); None for an env with no registered id (e.g. ``cartpole``). The workers' own
        spec is :attr:`env_spec`."""
        return gym.registry.get(gym_id(self.env_name))

    @property
    def run_seed(self) -> int:
        """The run seed the envs' streams derive from now."""
        assert self._fleet is not None
        return self._fleet.run_seed

    @property
    def moved_envs(self) -> int:
        """Envs moved to another worker by rebalancing so far."""
        return 0 if self._rebalancer is None else self._rebalancer.moved_envs

    def learner_info(self) -> wire.LearnerInfo:
        """What this learner's info queryable answers (``lookout status`` shows it). Called on
        a Zenoh thread at any time, also while the envs are still being placed."""
        fleet, now = self._fleet, time.monotonic()
        sessions = [] if fleet is None else list(fleet.sessions)
        return wire.LearnerInfo(
            self.learner_id, __version__, wire.PROTOCOL_VERSION, socket.gethostname(), os.getpid(),
            self.env_name, self._n, [wire.LearnerSession(s.worker_id, s.session_id, s.k) for s in sessions],
            self.meter.env_steps_total, self.meter.env_steps_per_s(now), self.dropped_messages,
            0 if fleet is None else fleet.worker_losses, self.moved_envs, now - self._t0,
        )

    def placement(self) -> list[tuple[str, list[int]]]:
        """``(worker_id, global env indices)`` of every open session."""
        return [(s.worker_id, s.env_indices.tolist()) for s in self._open_fleet().sessions]

    # ================================================================= data plane internals
    def _collect(
        self, obs: VecEnvObs, rewards: np.ndarray, flags: np.ndarray
    ) -> tuple[list[tuple[Session, wire.StepReplyView]], list[tuple[Session, str]]]:
        """Receives one reply per live session until all arrived, their worker is lost, or the
        deadline passes, each written into the batch arrays as it arrives (``flags``: 2 x N,
        terminated and truncated; see :class:`lookout.wire.StepReplyReader`); late, duplicate
        and unauthenticated messages are counted and dropped. Returns the sessions whose reply
        ended episodes (with the reply) and the dead sessions (with why), and sets
        :attr:`last_step_time_us`."""
        assert self.transport is not None and self._fleet is not None
        transport, fleet = self.transport, self._fleet
        lost = fleet.lost_workers
        vec, maps = (obs["vec"], obs["map"]) if isinstance(obs, dict) else (obs, None)
        ended: list[tuple[Session, wire.StepReplyView]] = []
        slowest = answered = 0
        # Sessions of workers lost before step_async were sent nothing.
        dead = [(s, lost[s.worker_id]) for s in fleet.sessions if s.worker_id in lost]
        pending = {s.results_key: s for s in fleet.sessions if s.worker_id not in lost}
        try:
            while pending:
                if fleet.has_events():
                    fleet.poll_events()
                    for key, s in list(pending.items()):
                        if s.worker_id in lost:
                            dead.append((s, lost[s.worker_id]))
                            del pending[key]
                    continue
                if time.monotonic() >= self._deadline:
                    self._check_access(list(pending.values()), answered)
                    reason = f"no step reply within {self.step_timeout_s:g} s"
                    for s in pending.values():
                        fleet.exclude(s.worker_id, reason)
                        dead.append((s, reason))
                    break
                key, payload = transport.recv()
                if not payload:
                    continue  # a wake-up: re-check events and the deadline
                s = pending.get(key)
                if s is None:
                    self.dropped_messages += 1
                    continue
                try:
                    step_time_us, fault, reply = s.reader.read_into(payload, s.seq, s.rows, vec, maps, rewards, flags)
                except DecodeError as err:
                    self.dropped_messages += 1
                    log.debug("dropped a step message: %s", err)
                    continue
                del pending[key]
                if fault:
                    log.warning(">> [learner] worker %s is faulty: %s", s.worker_id, fault)
                    fleet.exclude(s.worker_id, fault)
                    dead.append((s, fault))
                    continue
                answered += 1
                slowest = max(slowest, step_time_us)
                if reply is not None:
                    ended.append((s, reply))
        finally:
            transport.disarm()
        self.last_step_time_us = slowest
        return ended, dead

    def _check_access(self, silent: list[Session], answered: int) -> None:
        """At a step deadline: raises :class:`AccessRefused` when no step of the run was ever
        answered (``answered``: the replies of this step read so far) and every silent worker still holds its token and answers an info query (an
        access control that drops this learner's steps, silently, as Zenoh's does)."""
        assert self.transport is not None
        if self.meter.env_steps_total or answered or not silent:
            return
        workers = sorted({s.worker_id for s in silent})
        if not set(workers) <= self.transport.alive():
            return
        for wid in workers:
            if not any(isinstance(i, wire.WorkerInfo) for i in self.transport.worker_infos(1.0, wid)):
                return
        raise AccessRefused(self.learner_id, workers, self.step_timeout_s)

    def _new_batch(self) -> tuple[VecEnvObs, np.ndarray, np.ndarray]:
        """Fresh arrays of one step: observations, rewards and flags (2 x N ``uint8``:
        terminated, truncated), zero where no reply writes."""
        return self._new_obs(), np.zeros(self._n, np.float32), np.zeros((2, self._n), np.uint8)

    def _new_obs(self) -> VecEnvObs:
        spec = self.env_spec
        vec = np.empty((self._n, spec.obs_dim), np.float32)
        if spec.map_shape is None:
            return vec
        return {"vec": vec, "map": np.empty((self._n, *spec.map_shape), np.uint8)}

    def _writer(self, obs: VecEnvObs):
        """A function writing one session's flat observations into ``obs``."""
        if isinstance(obs, dict):
            vec_out, map_out = obs["vec"], obs["map"]

            def write_dict(s: Session, vec: np.ndarray, maps: np.ndarray) -> None:
                vec_out[s.sel] = vec.reshape(s.k, s.spec.obs_dim)
                map_out[s.sel] = maps.reshape(s.k, *s.spec.map_shape)

            return write_dict

        def write_box(s: Session, vec: np.ndarray, maps: np.ndarray) -> None:
            obs[s.sel] = vec.reshape(s.k, s.spec.obs_dim)

        return write_box

    # ================================================================= helpers
    def _render(self, targets: list[int]) -> list[np.ndarray]:
        fleet = self._open_fleet()
        out: list[Any] = [None] * len(targets)
        groups = fleet.group(targets)
        lid, px = self.learner_id, self.render_px_per_m
        requests = [(s.worker_id, wire.RenderRequest(lid, s.session_id, s.capability, slots, px)) for s, slots, _ in groups]
        for (s, slots, positions), res in zip(groups, fleet.control(requests), strict=True):
            if not isinstance(res, wire.RenderReply):
                raise reply_error(s.worker_id, "Render", res)
            frame_bytes = res.height_px * res.width_px * 3
            if frame_bytes == 0 or len(res.frames) != len(slots) * frame_bytes:
                raise Malformed(
                    f"worker {s.worker_id} rendered {len(res.frames)} bytes for {len(slots)} frames of {res.width_px} x {res.height_px}"
                )
            images = np.frombuffer(res.frames, np.uint8).reshape(-1, res.height_px, res.width_px, 3).copy()
            for where, image in zip(positions, images, strict=True):
                for pos in where:
                    out[pos] = image
        return out

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return [range(self._n)[i] for i in self._get_indices(indices)]

    def _options_json(self) -> str:
        first = self._options[0]
        if any(o != first for o in self._options):
            raise ValueError("lookout workers take one reset options object for all envs; got different ones per env")
        return json.dumps(first, default=_json_default) if first else "{}"

    def _open_fleet(self) -> Fleet:
        if self._closed or self._fleet is None:
            raise RuntimeError("this ZenohVecEnv is closed")
        return self._fleet


def _attr_error(s: Session, what: str, res: Any) -> Exception:
    if isinstance(res, wire.ErrorReply) and res.code == wire.ErrorCode.UnknownAttribute:
        return AttributeError(f"worker {s.worker_id}: {res.message}")
    return reply_error(s.worker_id, what, res)


def _check_seed(seed: int) -> int:
    seed = int(seed)
    if not 0 <= seed < 2**64:
        raise ValueError(f"seed must be in [0, 2**64), not {seed}")
    return seed


def _json_default(value: Any) -> Any:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot send {type(value).__name__} {value!r} as JSON")
