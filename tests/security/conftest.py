"""Fixtures of the security tests: a test PKI made with ``openssl``, the example Zenoh configs
of ``docs/zenoh/`` filled in for loopback, and real ``lookout-worker`` processes started with
``--config`` whose logs the tests read.

Test files:
- ``test_tls.py``: ``worker-tls.json5`` / ``learner-tls.json5``; plain TCP, a learner without
  the CA, mutual TLS, and a learner of another namespace.
- ``test_usrpwd.py``: logins against ``users.txt`` (right, wrong password, unknown user, none)
  and what the learner and the worker's log say about a refusal.
- ``test_acl.py``: ``worker-acl.json5`` keeps a user of one namespace from stepping, closing
  or even seeing another namespace's sessions, while that namespace's learner steps on.
- ``test_acl_identity.py``: the router config of ``lookout acl`` (access control per worker
  and learner id, with this PKI) keeps valid worker and learner logins from publishing as
  another worker or on another learner's session, through ``lookout-router``.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from lookout.client.vec_env import ZenohVecEnv
from lookout_test_support import free_udp_port, skip_reason, stop_process, worker_binary

REPO_ROOT = Path(__file__).resolve().parents[2]
DOCS_ZENOH = REPO_ROOT / "docs" / "zenoh"
#: Where the example configs keep certificates and the login dictionary.
ETC_PLACEHOLDER = "/etc/lookout/"
#: The endpoints the example configs listen on and connect to.
LISTEN_PLACEHOLDER = "quic/0.0.0.0:7447"
CONNECT_PLACEHOLDER = "quic/192.0.2.10:7447"
#: How long a worker may take to log "worker ready", seconds.
READY_TIMEOUT_S = 20.0
#: How long a learner that is expected to find nothing looks for workers, seconds.
NO_WORKER_TIMEOUT_S = 1.0
#: Zenoh's own logs the workers here write: refused logins (debug) and access-control
#: decisions (trace), on top of lookout's info lines.
LOG_FILTER = (
    "info,zenoh_transport::unicast::establishment=debug,"
    "zenoh::net::routing::interceptor::access_control=trace"
)




def _openssl(*args: str, cwd: Path) -> None:
    out = subprocess.run(["openssl", *args], cwd=cwd, capture_output=True, text=True, timeout=30)
    if out.returncode != 0:
        pytest.fail(f"openssl {' '.join(args)} failed:\n{out.stderr}")


def _sign(name: str, subject: str, extensions: str, cwd: Path) -> None:
    """``<name>.key`` and ``<name>.pem``, signed by ``ca.pem``."""
    (cwd / f"{name}.ext").write_text(extensions)
    _openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
             "-keyout", f"{name}.key", "-out", f"{name}.csr", "-subj", subject, cwd=cwd)
    _openssl("x509", "-req", "-in", f"{name}.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
             "-CAcreateserial", "-days", "2", "-out", f"{name}.pem", "-extfile", f"{name}.ext", cwd=cwd)


@pytest.fixture(scope="session")
def etc(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A stand-in for ``/etc/lookout/``: ``tls/`` with a CA, the worker's certificate
    (subjectAltName IP:127.0.0.1, DNS:localhost) and a learner's client certificate (for
    mutual TLS), and ``users.txt`` copied from ``docs/zenoh/``."""
    if shutil.which("openssl") is None:
        pytest.skip("no openssl on PATH: the security tests make their certificates with it")
    root = tmp_path_factory.mktemp("etc-lookout")
    tls = root / "tls"
    tls.mkdir()
    _openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
             "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=lookout test CA", cwd=tls)
    _sign("worker", "/CN=localhost",
          "subjectAltName=IP:127.0.0.1,DNS:localhost\nextendedKeyUsage=serverAuth\n", tls)
    _sign("learner", "/CN=learner-bob", "extendedKeyUsage=clientAuth\n", tls)
    shutil.copy(DOCS_ZENOH / "users.txt", root / "users.txt")
    return root


def render(template: str, dest: Path, etc_dir: Path, port: int, replace: dict[str, str] | None = None) -> Path:
    """``docs/zenoh/<template>`` with its endpoint at ``quic/127.0.0.1:<port>``, then
    ``replace`` applied, then ``/etc/lookout/`` pointing at ``etc_dir``, written to ``dest``.
    The endpoint and every ``replace`` key must occur, so the documented file and the tested
    one cannot drift apart."""
    text = (DOCS_ZENOH / template).read_text()
    endpoint = LISTEN_PLACEHOLDER if LISTEN_PLACEHOLDER in text else CONNECT_PLACEHOLDER
    for old, new in [(endpoint, f"quic/127.0.0.1:{port}"), *(replace or {}).items()]:
        assert old in text, f"docs/zenoh/{template} no longer contains {old!r}"
        text = text.replace(old, new)
    dest.write_text(text.replace(ETC_PLACEHOLDER, f"{etc_dir}/"))
    return dest


class SecureWorker:
    """A ``lookout-worker`` daemon started with ``--config``; its stderr goes to ``log_path``."""

    def __init__(self, binary: Path, namespace: str, worker_id: str, config: Path, port: int, log_path: Path) -> None:
        self.namespace, self.worker_id, self.port, self.log_path = namespace, worker_id, port, log_path
        self.endpoint = f"quic/127.0.0.1:{port}"
        args = [
            str(binary), "--namespace", namespace, "--id", worker_id, "--capacity", "16", "--threads", "1",
            "--config", str(config), "--log-level", LOG_FILTER,
        ]
        self._log = log_path.open("w")
        env = dict(os.environ, NO_COLOR="1")
        self.proc = subprocess.Popen(args, stdout=self._log, stderr=subprocess.STDOUT, env=env)

    def log(self) -> str:
        return self.log_path.read_text()

    def log_mark(self) -> int:
        """The log's current length: :meth:`wait_for_log` looks only past it."""
        return len(self.log())

    def wait_for_log(self, needle: str, since: int = 0, timeout_s: float = 5.0) -> str:
        """The first log line after ``since`` containing ``needle``, waiting up to ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while True:
            for line in self.log()[since:].splitlines():
                if needle in line:
                    return line
            if self.proc.poll() is not None:
                pytest.fail(f"lookout-worker exited with {self.proc.returncode}:\n{self.log()}")
            if time.monotonic() >= deadline:
                pytest.fail(f"the worker logged no {needle!r} within {timeout_s} s; its log:\n{self.log()[since:]}")
            time.sleep(0.05)

    def stop(self) -> None:
        stop_process(self.proc)
        self._log.close()


@pytest.fixture(scope="session")
def start_worker(tmp_path_factory: pytest.TempPathFactory, etc: Path) -> Iterator[Callable[..., SecureWorker]]:
    """``start(template, namespace)`` starts a worker with ``docs/zenoh/<template>`` filled in
    on a free port and returns it once it logged ``worker ready``; all stop at teardown."""
    reason = skip_reason()
    if reason:
        pytest.skip(reason)
    binary = worker_binary()
    assert binary is not None
    run_dir = tmp_path_factory.mktemp("workers")
    started: list[SecureWorker] = []
    counter = itertools.count()

    def start(template: str, namespace: str, replace: dict[str, str] | None = None) -> SecureWorker:
        n = next(counter)
        port = free_udp_port()
        config = render(template, run_dir / f"w{n}-{template}", etc, port, replace)
        worker = SecureWorker(binary, namespace, f"w{n}", config, port, run_dir / f"w{n}.log")
        started.append(worker)
        worker.wait_for_log("worker ready", timeout_s=READY_TIMEOUT_S)
        return worker

    yield start
    for worker in started:
        worker.stop()


@pytest.fixture(scope="session")
def lab_worker(start_worker) -> SecureWorker:
    """One worker of namespace ``team-b`` with ``docs/zenoh/worker-acl.json5``: QUIC, the
    logins of ``users.txt``, access control (alice: ``lookout/team-a/**``, bob:
    ``lookout/team-b/**``)."""
    return start_worker("worker-acl.json5", "team-b")


@pytest.fixture
def learner_config(tmp_path: Path, etc: Path) -> Callable[..., Path]:
    """``make(template, worker, replace=None)``: ``docs/zenoh/<template>`` filled in to reach
    ``worker``, as a file path (what ``ZenohVecEnv(zenoh_config=...)`` and ``--config`` take)."""
    counter = itertools.count()

    def make(template: str, worker: SecureWorker, replace: dict[str, str] | None = None) -> Path:
        return render(template, tmp_path / f"l{next(counter)}-{template}", etc, worker.port, replace)

    return make


@pytest.fixture
def open_env() -> Iterator[Callable[..., ZenohVecEnv]]:
    """``make(config, namespace, finds_nothing=False, **kwargs)``: a 2-env ``ZenohVecEnv``
    over the Zenoh config file ``config``, looking for workers only briefly when the test
    expects to find none; closed at teardown."""
    envs: list[ZenohVecEnv] = []

    def make(config: Path, namespace: str, finds_nothing: bool = False, **kwargs) -> ZenohVecEnv:
        if finds_nothing:
            kwargs["discover_timeout_s"] = NO_WORKER_TIMEOUT_S
        env = ZenohVecEnv(2, namespace=namespace, zenoh_config=config, **kwargs)
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()


def _step_zeros(env: ZenohVecEnv, steps: int) -> np.ndarray:
    """Resets ``env``, steps it ``steps`` times with zero actions and returns the last rewards."""
    actions = np.zeros((env.num_envs, *env.action_space.shape), np.float32)
    env.reset()
    rewards = np.zeros(env.num_envs, np.float32)
    for _ in range(steps):
        _, rewards, _, _ = env.step(actions)
    return rewards


@pytest.fixture
def step_zeros() -> Callable[[ZenohVecEnv, int], np.ndarray]:
    """``step_zeros(env, steps)``: resets ``env``, steps it with zero actions, returns the last
    rewards."""
    return _step_zeros
