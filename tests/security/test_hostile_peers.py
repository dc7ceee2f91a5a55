"""Hostile peers inside a namespace (issue 12): every attack of the issue's table, and the
cheap findings of the paragraph under it, sent from a second Zenoh session while a learner
trains on one real ``lookout-worker``.

The victim is a short seeded PPO training (Stable-Baselines3, ``MlpPolicy``, CPU, one torch
thread) through ``ZenohVecEnv``: 4 envs of 40-step episodes, 2 rollouts of 48 steps, each
trained on in minibatches of 64 for 4 epochs, and a control-plane ``reset()`` of the env at
the end of the first rollout (``RESET_AT``) so every run also shows the control plane still
works after the attack. Each attack starts from a callback inside ``learn()`` after
``ATTACK_AT`` steps (some also finish after ``FINISH_AT``, in the second rollout) from a peer
that knows only what any member of the namespace knows: the learner ids of the liveliness
tokens, and that session ids count from 1. It never learns the victim's capability.
``test_the_training_without_an_attack_is_deterministic`` shows that two runs without an
attack are equal, bit for bit, so the rows' comparisons mean something.

For every attack the test asserts:

- the victim's training is the training without the attack, bit for bit: a SHA-256 per step
  over the actions PPO sent and every observation, reward, done flag and terminal
  observation it got, and one per tensor of the trained policy's ``state_dict()``;
- the worker process is alive, its log has no ``panicked``, and its peak RSS (``VmHWM`` of
  ``/proc/<pid>/status``) stays under ``RSS_BOUND_MB``;
- the attack is counted where the protocol says: the worker's ``forged_messages``,
  ``dropped_messages`` or ``refused_requests`` (its info reply), or, for what only a learner
  receives (goodbyes, step replies and errors, control replies), the victim's own counters.

The rows (what the victim saw, what was counted, the RSS) go to the fault table format of
``tests/faults/fault_table.py``: printed at the end, and written to ``$LOOKOUT_HOSTILE_TABLE``
(JSON and ``.md``) when that is set; ``docs/faults.md`` ("Hostile peers") holds a measured copy.

Issue 22 adds the attacks of a peer that sees the traffic, all without an access control:
reading a step request off ``lookout/<ns>/**`` and forging a close, a reset and steps with
what it read, replaying the victim's own step requests and step replies, a goodbye on the
worker's own key and a step reply on the worker's own results key. Every session is keyed by
its ``Open``'s X25519 exchange and every message on it sealed (``proto/src/seal.rs``), so
these fail too. Not done here (see ``docs/security.md``): an active man in the middle of the
``Open`` itself, and a peer that answers as a worker before the learner's first query to it;
without identities (TLS/QUIC and the access control) they work.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import torch
import zenoh
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnvWrapper

from lookout import ZenohVecEnv
from lookout.client.transport import make_config
from lookout import wire
from lookout.wire import keyexpr
from lookout.wire.errors import Malformed, Unauthenticated
from lookout_test_support import free_port, loopback_config, skip_reason, stop_process, unique_namespace, worker_binary
from tests.faults.fault_table import FaultTable, markdown

pytestmark = pytest.mark.worker

NUM_ENVS = 4
EPISODE_STEPS = 40
#: The victim's PPO: rollouts of ``N_STEPS`` steps of ``NUM_ENVS`` envs, ``ITERATIONS`` of them,
#: each trained on in minibatches of ``BATCH_SIZE`` for ``N_EPOCHS`` epochs.
N_STEPS, ITERATIONS, BATCH_SIZE, N_EPOCHS = 48, 2, 64, 4
#: Env steps of the victim's ``learn()``.
STEPS = ITERATIONS * N_STEPS
#: The attack starts after ``ATTACK_AT`` steps and finishes after ``FINISH_AT`` (in the second
#: rollout); the control-plane ``reset()`` comes at the end of the first rollout.
ATTACK_AT, RESET_AT, FINISH_AT = 20, N_STEPS, 70
SEED = 11
PRESET = "pattern_base"
#: The scripted baselines act through the position action space: evaluations use this preset,
#: the costliest such per step (it renders the CNN maps: about 370k env-steps/s on one quiet core
#: against 2.6 M without maps), so the largest evaluation (64 x 40,000 steps) is several seconds
#: of work, well past the cancel, on a quiet machine too.
EVAL_PRESET = "position_base_maps"
#: The worker's peak resident set may not pass this, MB (it starts near 15 MB; the issue's
#: GetAttr attack took it past 1 GB before the bounds).
RSS_BOUND_MB = 200
#: The victim's one session on the worker: fleets number their sessions from 1.
SESSION = 1
#: Slots of the worker, and what one learner may hold (``--max-slots-per-learner``).
CAPACITY, QUOTA = 32, 8
#: Bounded waits, seconds.
QUERY_TIMEOUT_S = 5.0
COUNT_TIMEOUT_S = 5.0
#: Where the rows go (JSON + ``.md``); unset: the terminal summary only.
TABLE_ENV_VAR = "LOOKOUT_HOSTILE_TABLE"
#: How long the largest evaluation runs before the victim steps on, seconds.
EVAL_RUN_S = 1.0
#: How long the flood's evaluations hold the worker's control permits, seconds.
FLOOD_HOLD_S = 0.6
#: What the forged ``Opened`` claims: a learner that believed it would allocate 8 GB per env.
FORGED_OPENED_OBS_DIM = 2**31

TABLE = FaultTable()


# --------------------------------------------------------------------------- the worker
class LoggedWorker:
    """A ``lookout-worker`` daemon whose log goes to a file (a pipe nobody reads would block
    it once full, and the attacks make it log)."""

    def __init__(self, binary: Path, namespace: str, log_path: Path) -> None:
        self.namespace, self.worker_id, self.log_path = namespace, "w0", log_path
        self.endpoint = f"tcp/127.0.0.1:{free_port()}"
        args = [
            str(binary), "--namespace", namespace, "--id", self.worker_id, "--capacity", str(CAPACITY),
            "--max-slots-per-learner", str(QUOTA), "--threads", "1", "--listen", self.endpoint,
            "--no-multicast-scouting", "--lease-ms", "1000",
        ]
        self._log = log_path.open("w")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=dict(os.environ, NO_COLOR="1"))

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def status_kb(self, field_name: str) -> int:
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith(field_name + ":"):
                return int(line.split()[1])
        raise AssertionError(f"no {field_name} in /proc/{self.proc.pid}/status")

    def check_healthy(self) -> tuple[float, float]:
        """Alive, no panic in the log, peak RSS under the bound; returns (VmRSS, VmHWM) in MB."""
        assert self.proc.poll() is None, f"the worker exited with {self.proc.returncode}:\n{self.log()[-4000:]}"
        assert "panicked" not in self.log(), self.log()[-4000:]
        rss, hwm = self.status_kb("VmRSS") / 1024, self.status_kb("VmHWM") / 1024
        assert hwm < RSS_BOUND_MB, f"worker peak RSS {hwm:.0f} MB, over the {RSS_BOUND_MB} MB bound"
        return rss, hwm

    def stop(self) -> None:
        stop_process(self.proc)
        self._log.close()


@pytest.fixture(scope="module")
def lab(tmp_path_factory) -> Iterator[LoggedWorker]:
    reason = skip_reason()
    if reason:
        pytest.skip(reason)
    binary = worker_binary()
    assert binary is not None
    worker = LoggedWorker(binary, unique_namespace("hostile"), tmp_path_factory.mktemp("hostile") / "w0.log")
    try:
        deadline = time.monotonic() + 20.0
        while "worker ready" not in worker.log():
            assert worker.proc.poll() is None, worker.log()
            assert time.monotonic() < deadline, f"the worker was not ready within 20 s:\n{worker.log()}"
            time.sleep(0.05)
        yield worker
    finally:
        worker.stop()
        assert "panicked" not in worker.log(), worker.log()[-4000:]


@pytest.fixture(scope="module", autouse=True)
def _table() -> Iterator[None]:
    yield
    if not TABLE.rows:
        return
    print("\n" + markdown(TABLE.document()))
    target = os.environ.get(TABLE_ENV_VAR)
    if target:
        TABLE.write(Path(target))


# --------------------------------------------------------------------------- the hostile peer
class Hostile:
    """A second Zenoh session in the victim's namespace: no token unless it declares one."""

    def __init__(self, lab: LoggedWorker) -> None:
        self.ns, self.wid = lab.namespace, lab.worker_id
        self.session = zenoh.open(make_config(loopback_config([lab.endpoint])))
        self.tokens: dict[str, zenoh.LivelinessToken] = {}

    def close(self) -> None:
        for token in self.tokens.values():
            token.undeclare()
        self.session.close()

    def learners(self) -> set[str]:
        """Learner ids of the namespace's liveliness tokens, as anyone can list them."""
        found = set()
        for reply in self.session.liveliness().get(keyexpr.learner_tokens(self.ns), timeout=QUERY_TIMEOUT_S):
            if reply.ok is not None:
                lid = keyexpr.parse_learner_token(self.ns, str(reply.ok.key_expr))
                if lid is not None:
                    found.add(lid)
        return found - set(self.tokens)

    def declare_learner(self, lid: str) -> None:
        self.tokens[lid] = self.session.liveliness().declare_token(keyexpr.learner_token(self.ns, lid))

    def drop_learner(self, lid: str) -> None:
        self.tokens.pop(lid).undeclare()

    def ask(self, request: wire.ControlRequest | bytes, timeout_s: float = QUERY_TIMEOUT_S):
        """A control query to the worker; returns the handler (iterate it for the reply)."""
        payload = request if isinstance(request, bytes) else wire.encode(request)
        return self.session.get(keyexpr.worker_control(self.ns, self.wid), payload=payload, timeout=timeout_s)

    def control(self, request: wire.ControlRequest | bytes, timeout_s: float = QUERY_TIMEOUT_S) -> wire.ControlReply:
        return first_reply(self.ask(request, timeout_s))

    def info(self) -> wire.WorkerInfo:
        for reply in self.session.get(keyexpr.worker_info(self.ns, self.wid), timeout=QUERY_TIMEOUT_S):
            if reply.ok is not None:
                return wire.decode(reply.ok.payload.to_bytes(), wire.MessageKind.WorkerInfo)
        raise AssertionError("the worker's info queryable did not answer")

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def open_own(self, lid: str, session_id: int, preset: str, overrides: str, envs: list[int]) -> OwnSession:
        """Opens a session of its own (a learner in its own right), with the key exchange."""
        handshake = wire.Handshake()
        request = wire.OpenRequest(lid, session_id, preset, overrides, "default", 1, envs, [], handshake.share)
        for reply in self.ask(request):
            assert reply.ok is not None, reply.err.payload.to_bytes()
            payload = reply.ok.payload.to_bytes()
            try:
                return OwnSession(self, *handshake.opened(payload))
            except Unauthenticated:
                raise AssertionError(wire.decode(payload, wire.MessageKind.ControlReply)) from None
        raise AssertionError("the open got no reply")


@dataclass
class OwnSession:
    """A session the hostile peer opened itself: its requests go sealed, as a learner's do."""

    hostile: Hostile
    opened: wire.OpenReply
    key: wire.SessionKey
    seq: int = 0

    @property
    def capability(self) -> bytes:
        return self.opened.capability

    def control(self, request: wire.ControlRequest) -> wire.ControlReply:
        self.seq += 1
        for reply in self.hostile.ask(self.key.seal(wire.encode(request), self.seq)):
            assert reply.ok is not None, reply.err.payload.to_bytes()
            answer, seq = self.key.open(reply.ok.payload.to_bytes(), wire.MessageKind.ControlReply)
            assert seq == self.seq
            return answer
        raise AssertionError("the control query got no reply")


def first_reply(handler) -> wire.ControlReply:
    for reply in handler:
        assert reply.ok is not None, reply.err.payload.to_bytes()
        return wire.decode(reply.ok.payload.to_bytes(), wire.MessageKind.ControlReply)
    raise AssertionError("the control query got no reply")


def refused(reply: wire.ControlReply, code: wire.ErrorCode, needle: str = "") -> wire.ErrorReply:
    assert isinstance(reply, wire.ErrorReply) and reply.code == code, reply
    assert needle in reply.message, reply.message
    assert len(reply.message) <= 512, f"an error reply of {len(reply.message)} bytes"
    return reply


def wait_until(condition: Callable[[], bool], what: str, timeout_s: float = COUNT_TIMEOUT_S) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"{what}: not within {timeout_s} s"
        time.sleep(0.02)


def counters(info: wire.WorkerInfo) -> dict[str, int]:
    return {"forged": info.forged_messages, "dropped": info.dropped_messages, "refused": info.refused_requests}


def delta(after: dict[str, int], before: dict[str, int]) -> dict[str, int]:
    return {k: after[k] - before[k] for k in after}


# --------------------------------------------------------------------------- the victim
@dataclass
class Run:
    """What the victim got and learned: one digest per step of what the env gave PPO (and of
    the actions PPO sent), a digest per trained parameter, and its own counters."""

    digests: list[str] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    step_s: list[float] = field(default_factory=list)
    #: ``{name: SHA-256}`` of every tensor of the trained policy's ``state_dict()``.
    params: dict[str, str] = field(default_factory=dict)
    #: How long the victim's mid-run ``reset()`` (a control request) took, seconds.
    reset_s: float = 0.0
    #: How long ``learn()`` took, seconds.
    learn_s: float = 0.0
    dropped_messages: int = 0
    foreign_messages: int = 0
    foreign_step_errors: int = 0
    lost_workers: int = 0


def _digest(*parts: object) -> str:
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, dict):
            for key in sorted(part):
                h.update(np.ascontiguousarray(part[key]).tobytes())
        else:
            h.update(np.ascontiguousarray(part).tobytes())
    return h.hexdigest()


def param_digests(policy: torch.nn.Module) -> dict[str, str]:
    """``{name: SHA-256 of its bytes}`` of every tensor of ``policy.state_dict()``."""
    return {name: _digest(t.detach().cpu().numpy()) for name, t in policy.state_dict().items()}


@dataclass
class Ctx:
    """What an attack gets: the hostile peer, the victim's id (read off its token) and, to
    check the victim's side of the counting only, its env."""

    hostile: Hostile
    victim: str
    env: ZenohVecEnv
    lab: LoggedWorker
    notes: dict[str, object] = field(default_factory=dict)
    state: dict[str, object] = field(default_factory=dict)


@dataclass
class Attack:
    name: str
    start: Callable[[Ctx], None]
    finish: Callable[[Ctx], None] | None = None
    #: The victim step before which ``start`` runs (``finish`` runs before ``FINISH_AT``).
    at: int = ATTACK_AT
    #: What is checked of the attacked run against the clean one once it is over.
    check: Callable[[Run, Run, Ctx], None] | None = None


class Recorder(VecEnvWrapper):
    """Between PPO and the ``ZenohVecEnv``: digests every reset and every step (the actions
    PPO sent, then the observations, rewards, dones and terminal observations it got, before
    PPO touches them), times each step, sums episode returns, and fails on an env flagged
    ``lookout.worker_lost``."""

    def __init__(self, venv: ZenohVecEnv, run: Run) -> None:
        super().__init__(venv)
        self.run = run
        self.steps = 0
        self._ep_ret = np.zeros(venv.num_envs)
        self._actions: np.ndarray | None = None
        self._t0 = 0.0

    def reset(self):
        obs = self.venv.reset()
        self.run.digests.append(_digest(obs))
        self._ep_ret[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.array(actions, copy=True)
        self._t0 = time.perf_counter()
        self.venv.step_async(actions)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self.run.step_s.append(time.perf_counter() - self._t0)
        terminal = [infos[i]["terminal_observation"] for i in np.flatnonzero(dones)]
        self.run.digests.append(_digest(self._actions, obs, rewards, dones, *terminal))
        self._ep_ret += rewards
        for i in np.flatnonzero(dones):
            self.run.returns.append(float(self._ep_ret[i]))
            self._ep_ret[i] = 0
            assert not infos[i].get("lookout.worker_lost", False), f"env {i} lost its worker at step {self.steps}"
        self.steps += 1
        return obs, rewards, dones, infos


class Victim(BaseCallback):
    """The attack's timing inside ``learn()``: ``attack.start`` after ``attack.at`` steps,
    ``attack.finish`` after ``FINISH_AT``; and, at the end of the first rollout (``RESET_AT``
    steps), a control-plane ``reset()`` of the env that the second rollout starts from."""

    def __init__(self, lab: LoggedWorker, env: ZenohVecEnv, run: Run, hostile: Hostile | None, attack: Attack | None) -> None:
        super().__init__()
        self.lab, self.env, self.run, self.hostile, self.attack = lab, env, run, hostile, attack
        self.ctx: Ctx | None = None

    def _on_step(self) -> bool:
        t = self.n_calls  # steps taken; what follows runs before step t (counting from 0)
        if self.attack is not None and t == self.attack.at:
            (victim,) = self.hostile.learners()
            self.ctx = Ctx(self.hostile, victim, self.env, self.lab)
            self.attack.start(self.ctx)
        if self.ctx is not None and t == FINISH_AT and self.attack.finish is not None:
            self.attack.finish(self.ctx)
        return True

    def _on_rollout_end(self) -> None:
        if self.n_calls != RESET_AT:
            return
        t0 = time.perf_counter()
        self.model._last_obs = self.training_env.reset()
        self.run.reset_s = time.perf_counter() - t0
        self.model._last_episode_starts = np.ones(self.training_env.num_envs, bool)


def run_victim(lab: LoggedWorker, attack: Attack | None = None) -> tuple[Run, Ctx | None]:
    """A short seeded PPO training through ``ZenohVecEnv`` (``ITERATIONS`` rollouts of
    ``N_STEPS`` steps of ``NUM_ENVS`` envs, one torch thread, CPU), attacked from a second
    session while ``learn()`` runs."""
    from stable_baselines3 import PPO

    # One thread: the same digests run to run and process to process. (With 2 threads each run
    # is also reproducible, but learns other bits than with 1, and next to another busy process
    # on 2 cores its learn() took 7 to 11 s instead of 0.2 s.)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    env = ZenohVecEnv(
        NUM_ENVS, PRESET, namespace=lab.namespace, zenoh_config=loopback_config([lab.endpoint]), seed=SEED,
        env_overrides={"episode_steps": EPISODE_STEPS}, discover_timeout_s=10.0, control_timeout_s=10.0,
        step_timeout_s=5.0,
    )
    hostile = Hostile(lab) if attack else None
    run = Run()
    victim = Victim(lab, env, run, hostile, attack)
    try:
        assert [s.session_id for s in env._fleet.sessions] == [SESSION]
        recorder = Recorder(env, run)
        model = PPO("MlpPolicy", recorder, n_steps=N_STEPS, batch_size=BATCH_SIZE, n_epochs=N_EPOCHS, seed=SEED,
                    device="cpu", verbose=0)
        initial = param_digests(model.policy)
        t0 = time.perf_counter()
        model.learn(total_timesteps=ITERATIONS * N_STEPS * NUM_ENVS, callback=victim)
        run.learn_s = time.perf_counter() - t0
        assert recorder.steps == STEPS and model.num_timesteps == STEPS * NUM_ENVS
        run.params = param_digests(model.policy)
        assert all(run.params[k] != initial[k] for k in initial), "PPO left a tensor untrained"
        run.dropped_messages = env.dropped_messages
        run.foreign_messages = env.transport.foreign_messages
        run.foreign_step_errors = env._fleet.foreign_step_errors
        run.lost_workers = len(env._fleet.lost_workers)
    finally:
        env.close()
        if hostile is not None:
            hostile.close()
        torch.set_num_threads(threads)
    assert attack is None or victim.ctx is not None, "the attack never ran"
    return run, victim.ctx


@pytest.fixture(scope="module")
def clean_run(lab) -> Run:
    run, _ = run_victim(lab)
    assert len(run.returns) >= NUM_ENVS, "the run should end a few episodes"
    return run


def test_the_training_without_an_attack_is_deterministic(lab, clean_run) -> None:
    """What the rows compare against: a second run without an attack learns the same
    parameters from the same steps, bit for bit (else a row's difference would say nothing
    about its attack)."""
    again, _ = run_victim(lab)
    assert again.digests == clean_run.digests, f"the two clean runs differ from step {_first_diff(again.digests, clean_run.digests)}"
    assert again.params == clean_run.params, sorted(k for k in again.params if again.params[k] != clean_run.params.get(k))


# --------------------------------------------------------------------------- the attacks
def wrong_capabilities() -> list[bytes]:
    return [bytes(16), b"\xff" * 16, os.urandom(16)]


def close_forged(ctx: Ctx) -> None:
    before = counters(ctx.hostile.info())
    for cap in wrong_capabilities():
        refused(ctx.hostile.control(wire.CloseRequest(ctx.victim, SESSION, cap)), wire.ErrorCode.UnknownSession,
                "is not named by this capability")
    after = counters(ctx.hostile.info())
    assert delta(after, before) == {"forged": 0, "dropped": 0, "refused": 3}
    ctx.notes["counted"] = "refused_requests +3"
    ctx.notes["worker_said"] = "UnknownSession: session 1 of learner <victim> on worker w0 is not named by this capability"


def reset_forged(ctx: Ctx) -> None:
    before = counters(ctx.hostile.info())
    reply = ctx.hostile.control(wire.ResetRequest(ctx.victim, SESSION, os.urandom(16), 12345, "{}"))
    refused(reply, wire.ErrorCode.UnknownSession, "is not named by this capability")
    assert delta(counters(ctx.hostile.info()), before)["refused"] == 1
    ctx.notes["counted"] = "refused_requests +1"


def seq_trap(ctx: Ctx) -> None:
    before = counters(ctx.hostile.info())
    actions = np.zeros(NUM_ENVS * ctx.env.action_space.shape[0], np.float32)
    key = keyexpr.step_actions(ctx.hostile.ns, ctx.hostile.wid, ctx.victim, SESSION)
    for cap in wrong_capabilities():
        ctx.hostile.put(key, wire.encode(wire.StepRequest(SESSION, 2**64 - 1, cap, actions)))
    wait_until(lambda: ctx.hostile.info().forged_messages >= before["forged"] + 3, "the worker counts 3 forged steps")
    d = delta(counters(ctx.hostile.info()), before)
    assert d["forged"] == 3 and d["dropped"] == 3, d
    ctx.notes["counted"] = "forged_messages +3, dropped_messages +3"


def seq_trap_check(run: Run, clean: Run) -> None:
    # Dropped without a StepError: the owner hears nothing of it.
    assert run.foreign_step_errors == clean.foreign_step_errors == 0


def goodbyes(ctx: Ctx) -> None:
    ns, wid = ctx.hostile.ns, ctx.hostile.wid
    before = ctx.env.transport.foreign_messages
    # Naming the victim's worker, on another worker's key; naming another worker, on w0's key.
    ctx.hostile.put(keyexpr.worker_goodbye(ns, "w1"), wire.encode(wire.Goodbye(wid, "forged")))
    ctx.hostile.put(keyexpr.worker_goodbye(ns, wid), wire.encode(wire.Goodbye("w1", "forged")))
    wait_until(lambda: ctx.env.transport.foreign_messages >= before + 2, "the victim ignores both goodbyes")
    ctx.notes["counted"] = "victim's foreign_messages +2 (the worker never sees goodbyes)"


def attrs(ctx: Ctx) -> None:
    h = ctx.hostile
    h.declare_learner("mallory")
    before = counters(h.info())
    own = h.open_own("mallory", 1, PRESET, f"episode_steps = {EPISODE_STEPS}", [0, 1])
    cap = own.capability
    big = json.dumps("x" * 200_000)
    t0 = time.monotonic()
    assert isinstance(own.control(wire.SetAttrRequest("mallory", 1, cap, "junk", big, [0])), wire.AttrSet)
    refused(own.control(wire.GetAttrRequest("mallory", 1, cap, "junk", [0] * 5000)), wire.ErrorCode.BadRequest)
    refused(own.control(wire.GetAttrRequest("mallory", 1, cap, "junk", [0, 0])), wire.ErrorCode.BadRequest)
    one = own.control(wire.GetAttrRequest("mallory", 1, cap, "junk", [0]))
    assert isinstance(one, wire.AttrReply) and one.values_json == [big]
    # Over the 1 MiB value cap: refused before it is parsed, quoting a prefix only.
    huge = json.dumps("y" * (2 << 20))
    refused(own.control(wire.SetAttrRequest("mallory", 1, cap, "junk", huge, [0])), wire.ErrorCode.BadRequest, "limit")
    # The same on the victim's session, without its capability.
    for req in (wire.SetAttrRequest(ctx.victim, SESSION, os.urandom(16), "junk", big, [0]),
                wire.GetAttrRequest(ctx.victim, SESSION, os.urandom(16), "junk", [0] * 5000)):
        refused(h.control(req), wire.ErrorCode.UnknownSession, "is not named by this capability")
    ctx.notes["wall_s"] = round(time.monotonic() - t0, 3)
    assert isinstance(own.control(wire.CloseRequest("mallory", 1, cap)), wire.Closed)
    h.drop_learner("mallory")
    d = delta(counters(h.info()), before)
    assert d["refused"] == 5, d
    ctx.notes["counted"] = "refused_requests +5"


def evaluate_huge(ctx: Ctx) -> None:
    h = ctx.hostile
    before = counters(h.info())
    t0 = time.monotonic()
    reply = h.control(wire.EvaluateRequest("mallory", 1, EVAL_PRESET, "episode_steps = 4294967295", "default", 0,
                                        list(range(64)), "random"))
    refused(reply, wire.ErrorCode.InvalidConfig)
    refused(h.control(wire.EvaluateRequest("mallory", 2, EVAL_PRESET, "", "default", 0, list(range(65)), "random")),
            wire.ErrorCode.BadRequest)
    ctx.notes["wall_s"] = round(time.monotonic() - t0, 3)
    ctx.notes["worker_said"] = reply.message[:160]
    assert delta(counters(h.info()), before)["refused"] == 2
    ctx.notes["counted"] = "refused_requests +2"


def evaluate_cancel_start(ctx: Ctx) -> None:
    """The largest evaluation a request may ask (64 games x 40,000 steps) from a learner with
    a token, left running while the victim steps."""
    h = ctx.hostile
    h.declare_learner("mallory-eval")
    time.sleep(0.2)  # the worker sees the token before the request
    request = wire.EvaluateRequest("mallory-eval", 1, EVAL_PRESET, "episode_steps = 40000", "default", 0,
                                list(range(64)), "random")
    ctx.state["before"] = counters(h.info())
    ctx.state["log0"] = len(ctx.lab.log())
    ctx.state["handler"] = h.ask(request, timeout_s=30.0)
    # Let it run a while: the worker's CPU use shows it working (on its nice-10 thread).
    c0, t0 = _cpu_s(ctx.lab), time.monotonic()
    time.sleep(EVAL_RUN_S)
    ctx.notes["worker_cpu_while_evaluating"] = round((_cpu_s(ctx.lab) - c0) / (time.monotonic() - t0), 2)


def evaluate_cancel_finish(ctx: Ctx) -> None:
    h = ctx.hostile
    t0 = time.monotonic()
    h.drop_learner("mallory-eval")
    reply = first_reply(ctx.state.pop("handler"))
    ctx.notes["reply_after_token_gone_s"] = round(time.monotonic() - t0, 3)
    assert isinstance(reply, wire.ErrorReply), reply
    ctx.notes["worker_said"] = f"{reply.code.name}: {reply.message[:160]}"
    wait_until(lambda: "its evaluations cancelled" in ctx.lab.log()[ctx.state["log0"]:], "the worker logs the cancel")
    # After the cancel the worker's CPU use is the victim's stepping only.
    c0, t1 = _cpu_s(ctx.lab), time.monotonic()
    time.sleep(0.5)
    ctx.notes["worker_cpu_after_cancel"] = round((_cpu_s(ctx.lab) - c0) / (time.monotonic() - t1), 2)
    assert delta(counters(h.info()), ctx.state["before"])["refused"] == 1
    ctx.notes["counted"] = "refused_requests +1 (the cancelled evaluation's error reply)"


def control_flood_start(ctx: Ctx) -> None:
    """Four of the largest evaluations hold every in-flight permit (2 + 2 x 1 thread), then 200
    control queries arrive: the worker answers them `Busy` at once. The victim resets right
    after (this runs before its reset), is answered `Busy` and retries until the evaluations
    are cancelled by their learner's token going, 0.6 s later."""
    h = ctx.hostile
    ctx.state["before"] = counters(h.info())
    h.declare_learner("mallory-flood")
    time.sleep(0.2)  # the worker sees the token before the requests
    slow = wire.EvaluateRequest("mallory-flood", 1, EVAL_PRESET, "episode_steps = 40000", "default", 0,
                             list(range(64)), "random")
    ctx.state["slow"] = [h.ask(slow, timeout_s=30.0) for _ in range(4)]
    time.sleep(0.3)
    junk = wire.GetAttrRequest(ctx.victim, SESSION, bytes(16), "preset", [0])
    replies = [first_reply(x) for x in [h.ask(junk) for _ in range(200)]]
    busy = sum(isinstance(r, wire.ErrorReply) and r.code == wire.ErrorCode.Busy for r in replies)
    other = sum(isinstance(r, wire.ErrorReply) and r.code == wire.ErrorCode.UnknownSession for r in replies)
    assert busy + other == 200 and busy > 0, (busy, other)
    ctx.notes["busy"], ctx.notes["unknown_session"] = busy, other
    timer = threading.Timer(FLOOD_HOLD_S, h.drop_learner, ("mallory-flood",))
    timer.start()
    ctx.state["timer"], ctx.state["t_reset"] = timer, time.monotonic()


def control_flood_finish(ctx: Ctx) -> None:
    ctx.state.pop("timer").join(5.0)
    slow = [first_reply(x) for x in ctx.state.pop("slow")]
    assert all(isinstance(r, wire.ErrorReply) and "cancelled" in r.message for r in slow), slow
    d = delta(counters(ctx.hostile.info()), ctx.state["before"])
    victim_busy = d["refused"] - 200 - len(slow)
    # Busy answers to the victim's own reset, which it retried until a permit was free.
    assert victim_busy >= 1, d
    ctx.notes["counted"] = (
        f"refused_requests +{d['refused']} (200 flood, {len(slow)} cancelled evaluations, {victim_busy} `Busy` "
        "to the victim's reset, which it retried)"
    )




def forged_replies(ctx: Ctx) -> None:
    """What only the learner receives: a step reply and step errors on keys of a worker that
    does not hold the session (or disagreeing with their key), and a control queryable
    answering on the worker's own key with a ~100-byte ``Opened`` claiming ``obs_dim = 2**31``."""
    h, ns, wid = ctx.hostile, ctx.hostile.ns, ctx.hostile.wid
    env = ctx.env
    ctx.state["before"] = (env.dropped_messages, env.transport.foreign_messages, env._fleet.foreign_step_errors)
    (s,) = env._fleet.sessions
    k, spec = s.k, s.spec
    nan_obs = np.full(k * spec.obs_dim, np.nan, np.float32)
    reply = wire.StepReply(SESSION, s.seq + 1, k, 0, np.zeros(k, np.float32), bytes(k), bytes(k), [], [], [], b"",
                           nan_obs, bytes(k * spec.map_len))
    h.put(keyexpr.step_results(ns, "w9", ctx.victim, SESSION), wire.encode(reply))
    err = wire.StepError(SESSION, s.seq + 1, wire.ErrorCode.BadRequest, "forged")
    h.put(keyexpr.step_errors(ns, "w9", ctx.victim, SESSION), wire.encode(err))
    h.put(keyexpr.step_errors(ns, wid, ctx.victim, SESSION + 1), wire.encode(err))
    forged_spaces = wire.Spaces(FORGED_OPENED_OBS_DIM, [wire.ObsPart("x", FORGED_OPENED_OBS_DIM)], None, 2, -1.0, 1.0)
    forged_spec = wire.EnvSpec(PRESET, "default", forged_spaces, 40, 0.1, [], "")
    opened = wire.encode(wire.OpenReply(SESSION, bytes(16), wire.Handshake().share, forged_spec))
    ctx.notes["forged_opened_bytes"] = len(opened)
    # Were it read (it answers first, before the learner knows the worker), it is refused at
    # decode, before anything of that size is allocated.
    with pytest.raises(Malformed, match="obs_dim"):
        wire.decode(opened, wire.MessageKind.ControlReply)

    def answer(query: zenoh.Query) -> None:
        ctx.state["answered"] = ctx.state.get("answered", 0) + 1
        # What it hears is sealed: the request, then the seal.
        heard = query.payload.to_bytes()[: -wire.SEAL_LEN] if query.payload is not None else b""
        request = wire.decode(heard, wire.MessageKind.ControlRequest) if heard else None
        ctx.state.setdefault("heard", []).append(request)
        query.reply(keyexpr.worker_control(ns, wid), opened)

    ctx.state["queryable"] = h.session.declare_queryable(keyexpr.worker_control(ns, wid), answer)


def forged_replies_finish(ctx: Ctx) -> None:
    ctx.state.pop("queryable").undeclare()
    env = ctx.env
    dropped, foreign, step_errors = (
        a - b for a, b in zip((env.dropped_messages, env.transport.foreign_messages, env._fleet.foreign_step_errors),
                              ctx.state["before"], strict=True)
    )
    answered = ctx.state.get("answered", 0)
    # The step reply names the seq the learner sent next, but came on w9's key: dropped.
    assert dropped == 1, dropped
    # The step errors of session 2's key naming session 1 and of w9's key (neither sealed with a
    # session key of ours; the second may still be in flight), and each forged control reply
    # that arrived before the worker's (one that arrives after it is never looked at).
    assert answered >= 1 and 1 <= foreign <= 2 + answered, (foreign, answered)
    # w9's step error never reaches the sessions: w9 holds none of them.
    assert step_errors == 0, step_errors
    # A queryable on the worker's key hears the victim's control requests, capability included
    # (only access control keeps it from declaring one); without the session's key that
    # capability forges nothing (sniff_then_forge).
    (s,) = env._fleet.sessions
    heard = [r for r in ctx.state["heard"] if isinstance(r, wire.ResetRequest)]
    assert heard and heard[0].capability == s.capability
    ctx.notes["heard"] = "the forged queryable heard the victim's sealed ResetRequest, capability included"
    ctx.notes["counted"] = (
        f"victim's dropped_messages +{dropped} (the step reply), foreign_messages +{foreign} (1 step error whose "
        f"key disagrees with it, {foreign - 1} of {answered} forged control replies to its reset, read and ignored; one "
        "that arrives after the worker's is never read), w9's step error ignored (no session of ours on w9)"
    )


def quota(ctx: Ctx) -> None:
    h = ctx.hostile
    h.declare_learner("mallory-q")
    before = counters(h.info())
    reply = h.control(wire.OpenRequest("mallory-q", 1, PRESET, "", "default", 1, list(range(QUOTA + 1)), [],
                                       wire.Handshake().share))
    refused(reply, wire.ErrorCode.CapacityExhausted, "--max-slots-per-learner")
    ctx.notes["worker_said"] = reply.message[:200]
    h.drop_learner("mallory-q")
    assert delta(counters(h.info()), before)["refused"] == 1
    ctx.notes["counted"] = "refused_requests +1"


def _cpu_s(lab: LoggedWorker) -> float:
    """CPU seconds the worker process used so far (user + system)."""
    stat = Path(f"/proc/{lab.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(stat[11]) + int(stat[12])) / os.sysconf("SC_CLK_TCK")


def sniff(ctx: Ctx) -> None:
    """A subscriber on the namespace (invisible to the others) records every message: the
    victim's step requests and replies, capability and seq in clear."""
    h = ctx.hostile
    seen: list[tuple[str, bytes]] = []
    sub = h.session.declare_subscriber(
        keyexpr.namespace_all(h.ns), lambda s: seen.append((str(s.key_expr), s.payload.to_bytes()))
    )
    ctx.state["sub"], ctx.state["seen"] = sub, seen


def sniffed(ctx: Ctx, kind: wire.MessageKind) -> list[tuple[str, bytes]]:
    """The recorded messages of ``kind`` (header byte 6), as (key, payload)."""
    ctx.state["sub"].undeclare()
    return [(k, p) for k, p in ctx.state["seen"] if p[6:7] == bytes([kind.value])]


def sniff_then_forge(ctx: Ctx) -> None:
    """With the capability and seq read off the last step request it saw: a close, a reset
    and a step with the next seq, each as it read it (no seal), sealed with a key of its own,
    and the step with its bytes flipped; then the step request itself, replayed as it is."""
    h, ns, wid = ctx.hostile, ctx.hostile.ns, ctx.hostile.wid
    steps = sniffed(ctx, wire.MessageKind.StepRequest)
    key, payload = steps[-1]
    request = wire.decode(payload[: -wire.SEAL_LEN], wire.MessageKind.StepRequest)
    (s,) = ctx.env._fleet.sessions
    assert request.capability == s.capability, "the capability travels in clear: read off the wire"
    before = counters(h.info())
    mine = wire.Handshake().learner_key(wire.Handshake().share)  # a key, not the session's
    for forged in (wire.CloseRequest(ctx.victim, SESSION, request.capability),
                   wire.ResetRequest(ctx.victim, SESSION, request.capability, 12345, "{}")):
        for attempt in (wire.encode(forged), mine.seal(wire.encode(forged), 1)):
            refused(h.control(attempt), wire.ErrorCode.UnknownSession, "not sealed with the session's key")
    next_step = wire.encode(wire.replace(request, seq=request.seq + 1))
    flipped = bytearray(payload)
    flipped[wire.HEADER_LEN + 8] ^= 1  # the seq: one more, as the owner's next
    for forged in (next_step, mine.seal(next_step, request.seq + 1), bytes(flipped)):
        h.put(key, forged)
    h.put(key, payload)  # the replay
    wait_until(lambda: counters(h.info())["dropped"] >= before["dropped"] + 8, "the worker drops the forged steps")
    d = delta(counters(h.info()), before)
    assert d == {"forged": 7, "dropped": 8, "refused": 4}, d
    ctx.notes["read"] = f"{len(steps)} step requests, the capability in clear in each"
    ctx.notes["worker_said"] = "UnknownSession: ... the request is not sealed with the session's key"
    ctx.notes["counted"] = ("forged_messages +7 (4 control requests, 3 steps), dropped_messages +8 (those and the "
                            "replayed step, a seq already stepped), refused_requests +4")


def replayed_replies(ctx: Ctx) -> None:
    """The victim's own step replies, read off the wire, published again on the worker's
    results key, the last one with its seq set to the victim's next (its seal then fails)."""
    h, env = ctx.hostile, ctx.env
    replies = sniffed(ctx, wire.MessageKind.StepReply)
    assert replies, "the sniffer read no step reply"
    before = env.dropped_messages
    key, last = replies[-1]
    bumped = bytearray(last)
    (s,) = env._fleet.sessions
    bumped[15:23] = (s.seq + 1).to_bytes(8, "little")
    for _, payload in replies[-3:]:
        h.put(key, payload)
    h.put(key, bytes(bumped))
    ctx.state["before"] = before
    ctx.state["sent"] = min(3, len(replies)) + 1


def replayed_replies_check(run: Run, clean: Run, ctx: Ctx) -> None:
    dropped = run.dropped_messages - clean.dropped_messages
    assert dropped == ctx.state["sent"], (dropped, ctx.state["sent"])
    ctx.notes["counted"] = f"victim's dropped_messages +{dropped} (the replayed and the altered replies)"


def forged_own_keys(ctx: Ctx) -> None:
    """On the worker's own keys: a goodbye (``Goodbye(w0)`` on ``worker/w0/goodbye``) and a
    step reply with the victim's next seq, unsealed and sealed with a key of its own, on the
    session's results key."""
    h, ns, wid, env = ctx.hostile, ctx.hostile.ns, ctx.hostile.wid, ctx.env
    (s,) = env._fleet.sessions
    ctx.state["before"] = (env.dropped_messages, env.transport.foreign_messages)
    h.put(keyexpr.worker_goodbye(ns, wid), wire.encode(wire.Goodbye(wid, "forged on its own key")))
    k, spec = s.k, s.spec
    reply = wire.encode(wire.StepReply(SESSION, s.seq + 1, k, 0, np.ones(k, np.float32), bytes(k), bytes(k), [], [],
                                       [], b"", np.zeros(k * spec.obs_dim, np.float32), bytes(k * spec.map_len)))
    mine = wire.Handshake().learner_key(wire.Handshake().share)
    results = keyexpr.step_results(ns, wid, ctx.victim, SESSION)
    h.put(results, reply)
    h.put(results, mine.seal(reply, s.seq + 1))
    ctx.state["t0"] = time.monotonic()


def forged_own_keys_finish(ctx: Ctx) -> None:
    env = ctx.env
    wait_until(lambda: env.transport.foreign_messages > ctx.state["before"][1], "the victim ignores the goodbye",
               timeout_s=10.0)
    dropped = env.dropped_messages - ctx.state["before"][0]
    assert dropped == 2, dropped
    assert not env._fleet.lost_workers
    ctx.notes["counted"] = ("victim's foreign_messages +1 (the goodbye of a worker whose liveliness token stayed, "
                            "looked up 2 s after it), dropped_messages +2 (the step replies)")


ATTACKS = [
    Attack("close_forged", close_forged),
    Attack("reset_forged", reset_forged),
    Attack("seq_trap", seq_trap),
    Attack("goodbyes", goodbyes),
    Attack("attrs", attrs),
    Attack("evaluate_huge", evaluate_huge),
    Attack("evaluate_cancel", evaluate_cancel_start, evaluate_cancel_finish),
    Attack("control_flood", control_flood_start, control_flood_finish, at=RESET_AT),
    Attack("forged_replies", forged_replies, forged_replies_finish),
    Attack("quota", quota),
    Attack("sniff_then_forge", sniff, sniff_then_forge),
    Attack("replayed_replies", sniff, replayed_replies, check=replayed_replies_check),
    Attack("forged_own_keys", forged_own_keys, forged_own_keys_finish),
]

DESCRIPTIONS = {
    "close_forged": "`CloseRequest(<victim>, 1, cap)` with a zero, an all-0xff and a random capability",
    "reset_forged": "`ResetRequest(<victim>, 1, <random cap>, reseed=12345)`",
    "seq_trap": "3 `StepRequest`s with `seq = 2**64-1` and wrong capabilities on the victim's actions key",
    "goodbyes": "`Goodbye(w0)` on `worker/w1/goodbye`, `Goodbye(w1)` on `worker/w0/goodbye`",
    "attrs": "own session: `SetAttr` of a 200 kB string, `GetAttr` with slot 0 x 5000 and x 2, a 2 MiB `SetAttr`; "
             "victim's session: the same `SetAttr` and `GetAttr` x 5000 with a random capability",
    "evaluate_huge": "`EvaluateRequest` with `episode_steps = 4294967295` and 64 games; one with 65 games",
    "evaluate_cancel": "`EvaluateRequest` of 64 games x 40,000 steps (the most allowed) from a learner with a "
                       f"token, left running {EVAL_RUN_S:g} s and 50 victim steps, then the token withdrawn",
    "control_flood": "4 of the largest evaluate requests hold the in-flight permits (2 + 2 x 1 thread) for "
                     f"{FLOOD_HOLD_S} s, then 200 control queries at once; the victim resets meanwhile",
    "forged_replies": "a NaN step reply and a step error on `worker/w9/...` (a worker not holding the session), a "
                      "step error on w0's key of session 2 naming session 1, and a second queryable on "
                      f"`worker/w0/control` answering a forged `Opened` (obs_dim = 2**31) to the victim's reset",
    "quota": f"`OpenRequest` of {QUOTA + 1} envs with `--max-slots-per-learner {QUOTA}`",
    "sniff_then_forge": "a subscriber on `lookout/<ns>/**` for 50 victim steps; with the capability and seq of the "
                        "last step request it read: `Close` and `Reset` unsealed and sealed with its own key, the next "
                        "step unsealed, sealed with its own key and with a flipped bit, and the step request replayed",
    "replayed_replies": "a subscriber on `lookout/<ns>/**` for 50 victim steps, then the last 3 step replies it "
                        "read published again on the worker's results key, and the last with the victim's next seq",
    "forged_own_keys": "`Goodbye(w0)` on `worker/w0/goodbye` (the worker's own key), and a step reply of the "
                       "victim's next seq on the worker's own results key, unsealed and sealed with a key of its own",
}


@pytest.mark.parametrize("attack", ATTACKS, ids=[a.name for a in ATTACKS])
def test_hostile_peer_changes_nothing(lab, clean_run, attack) -> None:
    before = worker_counters(lab)
    t0 = time.monotonic()
    run, ctx = run_victim(lab, attack)
    wall_s = time.monotonic() - t0
    assert ctx is not None
    rss, hwm = lab.check_healthy()
    assert run.digests == clean_run.digests, (
        f"the victim's run differs from the clean run from step {_first_diff(run.digests, clean_run.digests)}"
    )
    assert run.returns == clean_run.returns and run.lost_workers == 0
    assert run.params == clean_run.params, (
        f"the victim learned other parameters: {sorted(k for k in run.params if run.params[k] != clean_run.params.get(k))}"
    )
    if attack.name == "seq_trap":
        seq_trap_check(run, clean_run)
    if attack.check is not None:
        attack.check(run, clean_run, ctx)
    total = delta(worker_counters(lab), before)
    window = slice(attack.at, FINISH_AT if attack.finish else attack.at + 5)
    slow = max(run.step_s[window])
    mean, clean_mean = float(np.mean(run.step_s[window])), float(np.mean(clean_run.step_s[window]))
    notes = "; ".join(f"{k} = {v}" for k, v in ctx.notes.items() if k not in ("counted", "worker_said"))
    TABLE.record(
        f"{attack.name}: {DESCRIPTIONS[attack.name]}",
        "nothing: the same actions, observations, rewards and dones, and the same trained policy parameters, "
        f"bit for bit, as the training without the attack ({STEPS} steps and {len(run.digests) - STEPS} resets "
        f"in PPO's learn(), {len(run.returns)} episodes, {len(run.params)} tensors)"
        + (f"; the worker answered `{ctx.notes['worker_said']}`" if "worker_said" in ctx.notes else ""),
        None,
        0,
        f"counted: {ctx.notes.get('counted')}; worker totals over the run {total}; worker VmRSS {rss:.0f} MB, "
        f"VmHWM {hwm:.0f} MB (bound {RSS_BOUND_MB}); victim's slowest / mean step in the attack window {slow * 1e3:.1f} / {mean * 1e3:.2f} ms (clean run {clean_mean * 1e3:.2f} ms); "
        f"victim's mid-run reset {run.reset_s * 1e3:.0f} ms (clean {clean_run.reset_s * 1e3:.0f} ms); learn() {run.learn_s:.1f} s "
        f"(clean {clean_run.learn_s:.1f} s), run {wall_s:.1f} s" + (f"; {notes}" if notes else ""),
    )


def worker_counters(lab: LoggedWorker) -> dict[str, int]:
    h = Hostile(lab)
    try:
        return counters(h.info())
    finally:
        h.close()


def _first_diff(a: list[str], b: list[str]) -> int:
    return next((i for i, (x, y) in enumerate(itertools.zip_longest(a, b)) if x != y), -1)
