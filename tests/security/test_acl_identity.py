"""Access control per identity (``lookout acl``, ``docs/security.md``): through a router whose
config ``lookout acl`` wrote (QUIC with TLS 1.3, a login per worker and learner, rules from
``lookout.wire.keyexpr.worker_uses`` / ``learner_uses``), a credential may publish, answer and
declare only under its own id.

One ``lookout-router`` and one ``lookout-worker`` (``w0``, in client mode with its own login),
both on loopback, started and stopped here. The victim is a seeded ``ZenohVecEnv`` stepping
loop with learner id ``victim`` and its login. Two other valid credentials attack it: the
learner ``mallory`` and the worker ``w1`` (a login of the config with no worker running).
Each forges a step reply, a step error and a goodbye under ``w0``'s keys, steps the victim's
session without its capability, declares tokens and queryables as ``w0`` and as new workers,
and subscribes to the victim's keys and to the whole namespace. An observer holding the
victim's login subscribes to what the victim receives.

Asserted: the victim's run is the run without the attack, bit for bit; nothing forged
reaches the observer (which does get ``w0``'s real step replies), the attackers' subscribers
and queryables get nothing, the worker counts no forged step (the same step sent with the
victim's own login is counted), and the router logs each refusal. What the ACL cannot stop,
because it sees keys and not payloads, is asserted too: mallory's control request naming
the victim's session reaches ``w0``, which refuses it for want of the capability.

The commands take the same login: ``lookout train --learner-id victim --config <victim's
config>`` trains a few hundred PPO steps through the router, and ``lookout eval`` evaluates
that run and a baseline the same way.
"""

from __future__ import annotations

import hashlib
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
import zenoh

from lookout import AccessRefused, ZenohVecEnv
from lookout.commands import cli
from lookout import wire
from lookout.wire import keyexpr
from lookout_test_support import free_udp_port, skip_reason, stop_process, unique_namespace, worker_binary

pytestmark = pytest.mark.worker

WORKER, OTHER_WORKER = "w0", "w1"
VICTIM, MALLORY = "victim", "mallory"
#: The logins ``lookout acl`` gives them (its default ``worker-<id>`` / ``learner-<id>``).
LOGINS = {"victim": "learner-victim", "mallory": "learner-mallory", "w0": "worker-w0", "w1": "worker-w1"}
#: The victim's one session: fleets number their sessions from 1.
SESSION = 1
NUM_ENVS, EPISODE_STEPS, STEPS, SEED = 2, 20, 60, 5
PRESET = "pattern_base"
#: The victim step before which the attack starts, the control-plane reset that follows it,
#: and the step before which the attack's outcome is checked.
ATTACK_AT, RESET_AT, CHECK_AT = 15, 30, 45
READY_TIMEOUT_S = 20.0
QUERY_TIMEOUT_S = 3.0
DROPPED_QUERY_TIMEOUT_S = 1.0
#: How long the attackers' messages get to arrive anywhere before the checks, seconds.
SETTLE_S = 0.5
#: The router logs its access-control decisions (trace), the worker lookout's info lines.
ROUTER_LOG = "info,zenoh::net::routing::interceptor::access_control=trace"


# --------------------------------------------------------------------------- processes
class Daemon:
    """A child process whose output goes to a file the test reads."""

    def __init__(self, args: list[str], log_path: Path) -> None:
        self.log_path = log_path
        self._log = log_path.open("w")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=dict(os.environ, NO_COLOR="1"))

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_for_log(self, needle: str, timeout_s: float = READY_TIMEOUT_S) -> None:
        deadline = time.monotonic() + timeout_s
        while needle not in self.log():
            assert self.proc.poll() is None, f"{self.proc.args[0]} exited with {self.proc.returncode}:\n{self.log()[-4000:]}"
            assert time.monotonic() < deadline, f"no {needle!r} in the log within {timeout_s} s:\n{self.log()[-4000:]}"
            time.sleep(0.05)

    def stop(self) -> None:
        stop_process(self.proc)
        self._log.close()


@dataclass
class Lab:
    namespace: str
    configs: Path
    router: Daemon
    worker: Daemon

    def config(self, who: str) -> Path:
        """The client config ``lookout acl`` wrote for ``who`` (a worker or learner id)."""
        kind = "worker" if who.startswith("w") else "learner"
        return self.configs / f"{kind}-{who}.json5"

    def session(self, who: str) -> zenoh.Session:
        return zenoh.open(zenoh.Config.from_file(str(self.config(who))))


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory, etc: Path) -> Iterator[Lab]:
    """The router with ``lookout acl``'s config (QUIC, TLS with the test PKI of ``conftest.etc``) and
    worker ``w0`` logged in to it."""
    reason = skip_reason()
    if reason:
        pytest.skip(reason)
    worker_bin = worker_binary()
    assert worker_bin is not None
    router_bin = worker_bin.parent / "lookout-router"
    if not router_bin.is_file():
        pytest.skip(f"no {router_bin}: run `cargo build --release`")
    run_dir = tmp_path_factory.mktemp("acl-identity")
    ns, port = unique_namespace("acl"), free_udp_port()
    tls = etc / "tls"
    argv = [
        "acl", "--namespace", ns, "--worker", WORKER, "--worker", OTHER_WORKER, "--learner", VICTIM, "--learner", MALLORY,
        "--out", str(run_dir / "acl"), "--listen", f"quic/127.0.0.1:{port}",
        "--tls-key", str(tls / "worker.key"), "--tls-cert", str(tls / "worker.pem"), "--tls-ca", str(tls / "ca.pem"),
    ]
    assert cli.main(argv) == 0
    configs = run_dir / "acl"
    router = Daemon([str(router_bin), "--config", str(configs / "router-acl.json5"), "--log-level", ROUTER_LOG], run_dir / "router.log")
    worker = None
    try:
        router.wait_for_log("router ready")
        worker = Daemon(
            [
                str(worker_bin), "--namespace", ns, "--id", WORKER, "--capacity", "16", "--threads", "1",
                "--config", str(configs / f"worker-{WORKER}.json5"), "--lease-ms", "1000",
            ],
            run_dir / "worker.log",
        )
        worker.wait_for_log("worker ready")
        yield Lab(ns, configs, router, worker)
    finally:
        if worker is not None:
            worker.stop()
        router.stop()
    assert "panicked" not in worker.log()


# --------------------------------------------------------------------------- the victim
def _digest(*parts: object) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(np.ascontiguousarray(part).tobytes())
    return h.hexdigest()


def victim_env(lab: Lab) -> ZenohVecEnv:
    return ZenohVecEnv(
        NUM_ENVS, PRESET, namespace=lab.namespace, zenoh_config=lab.config(VICTIM), learner_id=VICTIM, seed=SEED,
        env_overrides={"episode_steps": EPISODE_STEPS}, discover_timeout_s=10.0, step_timeout_s=5.0,
    )


def run_victim(lab: Lab, at: dict[int, Callable[[ZenohVecEnv], None]] | None = None) -> list[str]:
    """One digest per observation the victim got (uniform random actions from a fixed seed, a
    ``reset()`` at ``RESET_AT``); ``at[t](env)`` runs before step ``t``."""
    at = at or {}
    env = victim_env(lab)
    try:
        assert [s.session_id for s in env._fleet.sessions] == [SESSION]
        rng = np.random.default_rng(SEED)
        digests = [_digest(env.reset())]
        for t in range(STEPS):
            if t in at:
                at[t](env)
            if t == RESET_AT:
                digests.append(_digest(env.reset()))
            actions = rng.uniform(-1.0, 1.0, (NUM_ENVS, env.action_space.shape[0])).astype(np.float32)
            obs, rewards, dones, infos = env.step(actions)
            terminal = [infos[i]["terminal_observation"] for i in np.flatnonzero(dones)]
            assert not any(info.get("lookout.worker_lost") for info in infos), f"the victim lost w0 at step {t}"
            digests.append(_digest(obs, rewards, dones, *terminal))
        assert env.dropped_messages == 0 and env.transport.foreign_messages == 0
        assert env._fleet.foreign_step_errors == 0 and not env._fleet.lost_workers
    finally:
        env.close()
    return digests


@pytest.fixture(scope="module")
def clean_run(lab: Lab) -> list[str]:
    return run_victim(lab)


# --------------------------------------------------------------------------- the attack
@dataclass
class Heard:
    """What the callbacks of one session got: ``(key, payload)`` of samples and queries."""

    samples: list[tuple[str, bytes]] = field(default_factory=list)
    queries: list[str] = field(default_factory=list)
    tokens: list[tuple[str, str]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def on_sample(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))

    def on_query(self, query: zenoh.Query) -> None:
        with self.lock:
            self.queries.append(str(query.key_expr))

    def on_token(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.tokens.append((str(sample.key_expr), str(sample.kind)))


def control(session: zenoh.Session, ns: str, request: wire.ControlRequest, timeout_s: float = QUERY_TIMEOUT_S) -> list[wire.ControlReply]:
    """The decoded replies of ``request`` to w0's control queryable."""
    payload = wire.encode(request)
    replies = session.get(keyexpr.worker_control(ns, WORKER), payload=payload, timeout=timeout_s)
    return [wire.decode(r.ok.payload.to_bytes(), wire.MessageKind.ControlReply) for r in replies if r.ok is not None]


def open_and_close(session: zenoh.Session, ns: str, learner_id: str, session_id: int) -> list[wire.ControlReply]:
    """Opens session ``session_id`` of one env on w0 in ``learner_id``'s name (with the key
    exchange), then closes it (sealed with the key); the two replies."""
    key = keyexpr.worker_control(ns, WORKER)
    handshake = wire.Handshake()
    request = wire.OpenRequest(learner_id, session_id, PRESET, "", "default", 1, [0], [], handshake.share)
    out: list[wire.ControlReply] = []
    for reply in session.get(key, payload=wire.encode(request), timeout=QUERY_TIMEOUT_S):
        if reply.ok is None:
            continue
        opened, session_key = handshake.opened(reply.ok.payload.to_bytes())
        out.append(opened)
        close = session_key.seal(wire.encode(wire.CloseRequest(learner_id, session_id, opened.capability)), 1)
        out += [session_key.open(r.ok.payload.to_bytes(), wire.MessageKind.ControlReply)[0]
                for r in session.get(key, payload=close, timeout=QUERY_TIMEOUT_S) if r.ok is not None]
    return out


def worker_info(session: zenoh.Session, ns: str) -> wire.WorkerInfo:
    for reply in session.get(keyexpr.worker_info(ns, WORKER), timeout=QUERY_TIMEOUT_S):
        if reply.ok is not None:
            return wire.decode(reply.ok.payload.to_bytes(), wire.MessageKind.WorkerInfo)
    raise AssertionError("w0's info queryable did not answer")


class Attack:
    """Everything mallory and w1 try at step ``ATTACK_AT``, checked at ``CHECK_AT``."""

    def __init__(self, lab: Lab) -> None:
        self.lab, self.ns = lab, lab.namespace
        self.observer = Heard()
        self.spies = {who: Heard() for who in (MALLORY, OTHER_WORKER)}
        self.forged: dict[str, list[tuple[str, bytes]]] = {}
        self.control_replies: dict[str, list[wire.ControlReply]] = {}
        self.squat: list[wire.ControlReply] = []
        self.sessions: list[zenoh.Session] = []
        self.entities: list = []

    def start(self, env: ZenohVecEnv) -> None:
        ns = self.ns
        observer = self.lab.session(VICTIM)
        self.sessions.append(observer)
        self.entities += [
            observer.declare_subscriber(keyexpr.learner_step_results(ns, VICTIM), self.observer.on_sample),
            observer.declare_subscriber(keyexpr.learner_step_errors(ns, VICTIM), self.observer.on_sample),
            observer.declare_subscriber(keyexpr.worker_goodbyes(ns), self.observer.on_sample),
            observer.liveliness().declare_subscriber(keyexpr.worker_tokens(ns), self.observer.on_token, history=True),
        ]
        self.before = worker_info(observer, ns)
        actions = np.zeros(env.num_envs * env.action_space.shape[0], np.float32)
        for who, heard in self.spies.items():
            self.forged[who] = self.forge(who, heard, actions)

    def forge(self, who: str, heard: Heard, actions: np.ndarray) -> list[tuple[str, bytes]]:
        """``who``'s attack from two sessions of its own login (a spy that listens and one that
        sends: a session delivers its own puts and queries to itself); returns the ``(key,
        payload)`` of what it published."""
        ns, spy, session = self.ns, self.lab.session(who), self.lab.session(who)
        self.sessions += [spy, session]
        live = session.liveliness()
        self.entities += [
            # Read the victim's capabilities off its step requests, and its step replies.
            spy.declare_subscriber(keyexpr.namespace_all(ns), heard.on_sample),
            spy.declare_subscriber(keyexpr.step_actions(ns, WORKER, VICTIM, keyexpr.ANY), heard.on_sample),
            spy.declare_subscriber(keyexpr.learner_step_results(ns, VICTIM), heard.on_sample),
            # Answer the victim's control and info queries as w0, or as any worker.
            spy.declare_queryable(keyexpr.worker_control(ns, WORKER), heard.on_query),
            spy.declare_queryable(keyexpr.worker_info(ns, WORKER), heard.on_query),
            spy.declare_queryable(keyexpr.worker_infos(ns), heard.on_query),
            # Be w0, a new worker, or a learner.
            live.declare_token(keyexpr.worker_token(ns, WORKER)),
            live.declare_token(keyexpr.worker_token(ns, f"evil-{who}")),
            live.declare_token(keyexpr.learner_token(ns, f"ghost-{who}")),
        ]
        time.sleep(SETTLE_S)  # the declarations reach the router before the puts
        forged = [
            (keyexpr.step_results(ns, WORKER, VICTIM, SESSION), f"forged step reply from {who}".encode()),
            (keyexpr.step_errors(ns, WORKER, VICTIM, SESSION), f"forged step error from {who}".encode()),
            (keyexpr.worker_goodbye(ns, WORKER), wire.encode(wire.Goodbye(WORKER, f"forged by {who}"))),
            (keyexpr.step_actions(ns, WORKER, VICTIM, SESSION), wire.encode(wire.StepRequest(SESSION, 2**64 - 1, bytes(16), actions))),
        ]
        for key, payload in forged:
            session.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
        # A control request naming the victim's session: a learner may ask any worker's
        # control queryable (it must, to open its own sessions); a worker may not. (A query
        # the router drops gets no final reply: the short timeout bounds w1's wait.)
        close = wire.CloseRequest(VICTIM, SESSION, bytes(16))
        self.control_replies[who] = control(session, ns, close, DROPPED_QUERY_TIMEOUT_S)
        if who == MALLORY:
            # ...nor can it tell whose name a learner opens a session in: mallory opens one as
            # the victim (it holds its capability, but can neither step it nor hear its replies).
            self.squat = open_and_close(session, ns, VICTIM, 99)
        return forged

    def check(self, env: ZenohVecEnv) -> None:
        ns = self.ns
        time.sleep(SETTLE_S)
        observer = self.sessions[0]
        with self.observer.lock:
            samples, tokens = list(self.observer.samples), list(self.observer.tokens)
        forged = {item for items in self.forged.values() for item in items}
        assert not forged & set(samples), "a forged message reached the victim's login"
        results = keyexpr.step_results(ns, WORKER, VICTIM, SESSION)
        assert samples and {key for key, _ in samples} == {results}, "the observer gets w0's step replies, nothing else"
        assert {key for key, _ in tokens} == {keyexpr.worker_token(ns, WORKER)}, tokens
        workers = {keyexpr.parse_worker_token(ns, str(r.ok.key_expr)) for r in observer.liveliness().get(
            keyexpr.worker_tokens(ns), timeout=QUERY_TIMEOUT_S) if r.ok is not None}
        learners = {keyexpr.parse_learner_token(ns, str(r.ok.key_expr)) for r in observer.liveliness().get(
            keyexpr.learner_tokens(ns), timeout=QUERY_TIMEOUT_S) if r.ok is not None}
        assert workers == {WORKER} and learners == {VICTIM}, (workers, learners)
        for who, heard in self.spies.items():
            assert heard.samples == [] and heard.queries == [], f"{who} read or answered: {heard.samples[:3]} {heard.queries[:3]}"
        # The ACL sees keys, not payloads: mallory's close reached w0 and was refused for want
        # of the capability; w1's was not let through at all.
        (refusal,) = self.control_replies[MALLORY]
        assert isinstance(refusal, wire.ErrorReply) and refusal.code == wire.ErrorCode.UnknownSession, refusal
        assert self.control_replies[OTHER_WORKER] == []
        assert [type(r) for r in self.squat] == [wire.OpenReply, wire.Closed], self.squat
        after = worker_info(observer, ns)
        assert (after.forged_messages, after.dropped_messages) == (self.before.forged_messages, self.before.dropped_messages)
        assert after.refused_requests == self.before.refused_requests + 1
        log = self.lab.router.log()
        for key, _ in {item for items in self.forged.values() for item in items}:
            assert f"is unauthorized to Put (ingress) on {key}" in log, f"the router logged no refusal of the put on {key}"
        assert "Username(learner-mallory)" in log and "Username(worker-w1)" in log
        # The same forged step with the victim's own login reaches w0: the ACL is what kept
        # mallory's and w1's out. w0 counts it as forged and drops it; the victim steps on.
        (key, payload) = self.forged[MALLORY][-1]
        observer.put(key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + QUERY_TIMEOUT_S
        while worker_info(observer, ns).forged_messages == self.before.forged_messages:
            assert time.monotonic() < deadline, "the step sent with the victim's login did not reach w0"
            time.sleep(0.05)

    def close(self) -> None:
        for entity in self.entities:
            entity.undeclare()
        for session in self.sessions:
            session.close()


# --------------------------------------------------------------------------- the tests
def test_the_victims_run_through_the_acl_is_the_run_without_an_attack(lab: Lab, clean_run: list[str]) -> None:
    attack = Attack(lab)
    try:
        attacked = run_victim(lab, {ATTACK_AT: attack.start, CHECK_AT: attack.check})
    finally:
        attack.close()
    assert attacked == clean_run


def test_the_learner_finds_w0_by_its_own_info_key_and_trains(lab: Lab, clean_run: list[str], capsys) -> None:
    """A worker's answer to the wildcard info query comes on the key queried, which names no
    worker, so the ACL drops it (the router logs it); the learner then asks w0 on its own key.
    ``lookout status`` with the learner's login lists both, and a short PPO run trains."""
    from stable_baselines3 import PPO

    env = victim_env(lab)
    try:
        (info,) = env.transport.worker_infos(QUERY_TIMEOUT_S)
        assert info.worker_id == WORKER and env.transport.foreign_messages == 0
        capsys.readouterr()
        assert cli.main(["status", "--namespace", lab.namespace, "--config", str(lab.config(VICTIM)), "--json"]) == 0
        status = json.loads(capsys.readouterr().out)
        assert [w["worker_id"] for w in status["workers"]] == [WORKER] and not status["workers"][0]["problem"], status
        assert [lr["learner_id"] for lr in status["learners"]] == [VICTIM], status
        model = PPO("MlpPolicy", env, n_steps=16, batch_size=32, n_epochs=1, seed=SEED, device="cpu")
        model.learn(total_timesteps=2 * NUM_ENVS * 16)
        assert model.num_timesteps == 2 * NUM_ENVS * 16
    finally:
        env.close()
    assert f"is unauthorized to Reply (ingress) on {keyexpr.worker_infos(lab.namespace)}" in lab.router.log()


def test_lookout_train_and_eval_with_the_learner_id_of_their_login(lab: Lab, tmp_path: Path, capsys) -> None:
    """``lookout train --learner-id victim --config <victim's client config>`` (as ``lookout
    acl`` prints it) trains through the router: 256 PPO steps on w0 under learner id
    ``victim``, none of them refused by the router (its log) or by w0 (nothing forged); then
    ``lookout eval`` of that run and of a baseline with the same id and login. Without
    ``--learner-id`` the command would pick ``<host>-<pid>-<random>``, whose steps the router
    drops (``docs/operations.md``)."""
    import torch

    hyperparams = tmp_path / "ppo.yml"
    hyperparams.write_text("default:\n  n_envs: 2\n  policy: MlpPolicy\n  n_steps: 64\n  batch_size: 64\n  n_epochs: 2\n")
    overrides = tmp_path / "env.toml"
    overrides.write_text(f"episode_steps = {EPISODE_STEPS}\n")
    login = ["--namespace", lab.namespace, "--config", str(lab.config(VICTIM)), "--learner-id", VICTIM, "--local-workers", "0"]
    observer = lab.session(VICTIM)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        before, marks = worker_info(observer, lab.namespace), (len(lab.worker.log()), len(lab.router.log()))
        assert cli.main([
            "train", "--env", PRESET, "--steps", "256", "--seed", str(SEED), "--hyperparams", str(hyperparams),
            "--env-overrides", str(overrides), "--device", "cpu", "--runs-dir", str(tmp_path / "runs"), "--run-name", "acl",
            "--no-progress", *login,
        ]) == 0
        trained = worker_info(observer, lab.namespace)
        capsys.readouterr()
        assert cli.main([
            "eval", "--model", str(tmp_path / "runs" / "acl"), "--baseline", "random", "--episodes", "2", "--json",
            "--out", str(tmp_path / "eval"), *login,
        ]) == 0
        results = json.loads(capsys.readouterr().out)
    finally:
        torch.set_num_threads(threads)
        observer.close()
    record = json.loads((tmp_path / "runs" / "acl" / "run.json").read_text())
    assert (record["status"], record["num_timesteps"], record["args"]["learner_id"]) == ("done", 256, VICTIM)
    assert trained.forged_messages == before.forged_messages
    worker_log, router_log = lab.worker.log()[marks[0]:], lab.router.log()[marks[1]:]
    assert f"session opened learner={VICTIM} session=1 envs=2" in worker_log
    assert f"session closed learner={VICTIM} session=1" in worker_log
    # The step keys of every session of the victim's on w0: lookout/<ns>/worker/w0/session/victim/
    actions = keyexpr.step_actions(lab.namespace, WORKER, VICTIM, SESSION).rsplit("/", 2)[0] + "/"
    denied = [line for line in router_log.splitlines() if f"is unauthorized to Put (ingress) on {actions}" in line]
    allowed = [line for line in router_log.splitlines() if f"is authorized to Put (ingress) on {actions}" in line]
    assert denied == [] and allowed, denied[:3]
    assert [(r["policy"]["kind"], r["episodes"]) for r in results] == [("model", 2), ("baseline", 2)]


def test_a_learner_without_the_id_of_its_login_is_told_why(lab: Lab) -> None:
    """A learner with the victim's login but another learner id (what a command picks without
    ``--learner-id``): the router drops its token and its steps, silently. Its ``Open`` and
    ``Reset`` pass (control queries to any worker are allowed), its first step is never
    answered, and it stops at that step's deadline with an error naming the access control and
    ``--learner-id``, instead of dropping and re-placing its envs again and again."""
    t0 = time.monotonic()
    env = ZenohVecEnv(
        NUM_ENVS, PRESET, namespace=lab.namespace, zenoh_config=lab.config(VICTIM), learner_id="not-its-login", seed=SEED,
        env_overrides={"episode_steps": EPISODE_STEPS}, discover_timeout_s=10.0, control_timeout_s=5.0, step_timeout_s=3.0,
    )
    try:
        env.reset()
        with pytest.raises(AccessRefused, match=r"an access control \(ACL, `lookout acl`\) drops .*`--learner-id <the id of your login>`"):
            env.step(np.zeros((NUM_ENVS, env.action_space.shape[0]), np.float32))
    finally:
        env.close()
    assert time.monotonic() - t0 < 15.0, "it fails within seconds"

