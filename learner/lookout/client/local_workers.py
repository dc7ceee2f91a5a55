"""Local ``lookout-worker`` processes: find (or build) the binary, start N daemons on loopback,
stop them on exit.

One machine needs no set-up: ``lookout train`` starts local workers by itself when none answer
in the namespace, and ``lookout workers start --count N`` runs daemons for a host in the
foreground. Each local worker listens on its own ``tcp/127.0.0.1:<port>`` endpoint with
multicast scouting off, and the learner connects to exactly those endpoints, so nothing leaves
the machine and two runs on one host never see each other's workers.
"""

from __future__ import annotations

import atexit
import logging
import os
import shutil
import signal
import socket
import subprocess
import sysconfig
import time
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)

WORKER_BINARY = "lookout-worker"
#: Environment variable naming the worker binary explicitly.
WORKER_ENV_VAR = "LOOKOUT_WORKER"


class WorkerBinaryNotFound(RuntimeError):
    """No ``lookout-worker`` binary could be found or built."""


def repo_root() -> Path | None:
    """The lookout checkout this package lives in (has ``Cargo.toml`` and ``sim-server/``)."""
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "Cargo.toml").is_file() and (parent / "sim-server").is_dir():
            return parent
    return None


def find_worker_binary(build: bool = True) -> Path:
    """The worker binary: ``$LOOKOUT_WORKER``, the checkout's release build, the one the
    ``lookout-worker`` wheel installed beside this Python (its environment's ``bin/``, found
    also when that is not on ``PATH``), one on ``PATH``, or (with ``build``) a fresh
    ``cargo build --release`` of the checkout."""
    explicit = os.environ.get(WORKER_ENV_VAR)
    if explicit:
        path = Path(explicit)
        if not path.is_file():
            raise WorkerBinaryNotFound(f"${WORKER_ENV_VAR} names {path}, which does not exist")
        return path
    root = repo_root()
    candidates = [root / "target" / "release" / WORKER_BINARY] if root else []
    candidates.append(Path(sysconfig.get_path("scripts")) / WORKER_BINARY)
    on_path = shutil.which(WORKER_BINARY)
    candidates += [Path(on_path)] if on_path else []
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    if build and root is not None and shutil.which("cargo"):
        log.info(">> [workers] building %s (cargo build --release) ...", WORKER_BINARY)
        subprocess.run(
            ["cargo", "build", "--release", "--bin", WORKER_BINARY],
            cwd=root,
            check=True,
        )
        return root / "target" / "release" / WORKER_BINARY
    raise WorkerBinaryNotFound(
        f"no {WORKER_BINARY} found: pip install the lookout-worker wheel (make wheels; pip install 'lookout[worker]'), "
        f"build it with `cargo build --release` in the lookout checkout, put it on PATH, or set ${WORKER_ENV_VAR}"
    )


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class LocalWorkers:
    """N local worker daemons; a context manager that stops them on exit (and at interpreter
    exit, should the caller forget).

    ``isolated`` (the default) gives each daemon its own ``tcp/127.0.0.1:<port>`` endpoint with
    multicast scouting off: only a learner that connects to ``endpoints`` sees them. Otherwise
    they use the worker's default Zenoh set-up (loopback multicast scouting) plus
    ``extra_args``, so every learner on the host finds them.
    """

    count: int = 1
    namespace: str = "default"
    capacity: int | None = None
    threads: int | None = None
    binary: Path | None = None
    log_level: str = "warn"
    isolated: bool = True
    extra_args: list[str] = field(default_factory=list)
    processes: list[subprocess.Popen] = field(default_factory=list)
    endpoints: list[str] = field(default_factory=list)

    def start(self) -> "LocalWorkers":
        """Starts the daemons; returns self (``endpoints`` lists where they listen)."""
        binary = self.binary or find_worker_binary()
        for i in range(self.count):
            args = [str(binary), "--namespace", self.namespace, "--id", f"local-{os.getpid()}-{i}", "--log-level", self.log_level]
            if self.isolated:
                endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
                args += ["--listen", endpoint, "--no-multicast-scouting"]
                self.endpoints.append(endpoint)
            args += self.extra_args
            if self.capacity is not None:
                args += ["--capacity", str(self.capacity)]
            if self.threads is not None:
                args += ["--threads", str(self.threads)]
            self.processes.append(subprocess.Popen(args, stdin=subprocess.DEVNULL))
        atexit.register(self.stop)
        where = ", ".join(self.endpoints) or "loopback multicast scouting"
        log.info(">> [workers] started %d local worker(s) in namespace %r (%s)", self.count, self.namespace, where)
        return self

    def alive(self) -> list[bool]:
        """Whether each daemon still runs."""
        return [p.poll() is None for p in self.processes]

    def stop(self, timeout_s: float = 5.0) -> None:
        """SIGTERM every daemon (graceful: goodbye, token withdrawn), SIGKILL what lingers."""
        for p in self.processes:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for p in self.processes:
            try:
                p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.processes.clear()

    def __enter__(self) -> "LocalWorkers":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def open_vec_env(num_envs: int, *, local_workers: int = 1, zenoh_config=None, connect=None, **vec_env_kwargs):
    """A ``ZenohVecEnv`` on the workers that answer in the namespace; when none does (and
    ``local_workers`` > 0), on that many local workers started here. Returns
    ``(venv, workers)``: ``workers`` is the :class:`LocalWorkers` to stop after ``venv.close()``,
    or None."""
    from lookout.client.vec_env import ZenohVecEnv
    from lookout.wire.errors import NoWorkersFound

    try:
        return ZenohVecEnv(num_envs, zenoh_config=zenoh_config, connect=connect, **vec_env_kwargs), None
    except NoWorkersFound as err:
        if local_workers <= 0:
            raise
        log.warning(">> [workers] %s; starting %d local worker(s)", err, local_workers)
    namespace = vec_env_kwargs.get("namespace", "default")
    workers = LocalWorkers(count=local_workers, namespace=namespace).start()
    try:
        venv = ZenohVecEnv(num_envs, connect=workers.endpoints, multicast=False, **vec_env_kwargs)
    except BaseException:
        workers.stop()
        raise
    return venv, workers


def workers_or_local(namespace: str, connect: list[str], zenoh_config: str | None, count: int, wait_s: float = 3.0):
    """Makes sure workers answer in ``namespace``: when none does within ``wait_s`` (and no
    ``connect`` endpoints are given, and ``count`` > 0), starts ``count`` local ones for a whole
    command (a grid, several evaluations). Returns ``(LocalWorkers or None, endpoints to
    connect to)``; the caller stops the workers. It only looks (no learner token), so the
    command's own learner, opened next under a ``--learner-id`` perhaps, is the only one of
    that id any worker sees."""
    from lookout.client.transport import Transport, make_config
    from lookout.client.vec_env import default_learner_id

    if connect or count <= 0:
        return None, connect
    transport = Transport(namespace, default_learner_id(), make_config(zenoh_config, None), announce=False)
    try:
        deadline = time.monotonic() + wait_s
        found = bool(transport.worker_tokens(0.5))
        while not found and time.monotonic() < deadline:
            time.sleep(0.1)
            found = bool(transport.worker_tokens(0.5))
    finally:
        transport.close()
    if found:
        return None, connect
    log.warning(">> [workers] no lookout workers answer in namespace %r; starting %d local worker(s)", namespace, count)
    workers = LocalWorkers(count=count, namespace=namespace).start()
    return workers, workers.endpoints

