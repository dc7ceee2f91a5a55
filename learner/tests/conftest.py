"""Shared fixtures of the learner tests.

Test files, by group:
- ``test_codec.py``: the wire codec against ``proto/golden/`` and on bad input.
- ``test_keyexpr.py``, ``test_placement.py``, ``test_rebalance.py``, ``test_infos.py``,
  ``test_overrides.py``: the pure pieces of ``ZenohVecEnv`` (no network).
- ``test_vec_env_fake.py``: ``ZenohVecEnv`` over real Zenoh against in-process Python fake
  workers (``fake_worker.py``): placement, auto-reset, seeding, worker loss, timeouts, errors,
  rebalancing onto joining and returning workers.
- ``test_status.py``: ``lookout status`` and ``lookout workers list`` against real and fake
  workers and live ``ZenohVecEnv`` learners (rows, other protocol versions, JSON, ``--watch``).
- ``test_sb3_wrappers.py``, ``test_gym_env.py``, ``test_rl_zoo.py``: SB3's wrappers, the
  gymnasium ids registered on import, and rl-zoo3 (train, enjoy, optimize) on real workers;
  ``test_algos.py``: ``lookout train --algo`` for every algorithm, and the rl-zoo3 files.
- ``test_vec_env_contract.py``: the SB3 VecEnv contract, parametrised over a DummyVecEnv of
  the toy env, ZenohVecEnv over fake workers, and ZenohVecEnv over real ``lookout-worker``
  processes (the ``worker`` fixture; skipped when the binary or its daemon mode is missing).
"""

from __future__ import annotations

import itertools
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS_DIR))  # toy_env, fake_worker

from lookout_test_support import (  # noqa: E402  (after the sys.path entry above)
    GOLDEN_DIR,
    REPO_ROOT,
    WORKER_ENV_VAR,
    free_port,
    has_daemon_mode,
    loopback_config,
    skip_reason,
    stop_process,
    unique_namespace,
    worker_binary,
)

__all__ = ["GOLDEN_DIR", "REPO_ROOT", "WORKER_ENV_VAR", "free_port", "has_daemon_mode", "loopback_config", "skip_reason", "unique_namespace", "worker_binary"]


# --------------------------------------------------------------------------- fake workers
@pytest.fixture
def fake_workers() -> Iterator[Callable[..., object]]:
    """Factory of in-process fake workers on loopback in one fresh namespace.

    ``make(**kwargs)`` returns a started ``FakeWorker``; ``make.namespace`` and
    ``make.endpoints`` say where they are. All are closed at teardown.
    """
    from fake_worker import FakeWorker

    namespace = unique_namespace("fake")
    started: list[FakeWorker] = []
    counter = itertools.count()

    def make(**kwargs) -> FakeWorker:
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        worker = FakeWorker(namespace, kwargs.pop("worker_id", f"w{next(counter)}"), endpoint, **kwargs)
        started.append(worker)
        make.endpoints.append(endpoint)
        return worker

    make.namespace = namespace
    make.endpoints = []
    yield make
    for worker in started:
        worker.close()


# --------------------------------------------------------------------------- real workers
class WorkerProcess:
    """A ``lookout-worker`` daemon child process listening on ``endpoint``."""

    def __init__(
        self, binary: Path, namespace: str, endpoint: str, worker_id: str, capacity: int, threads: int | None,
        connect: list[str] | None = None, lease_ms: int = 1000,
    ) -> None:
        self.namespace, self.endpoint, self.worker_id = namespace, endpoint, worker_id
        self.capacity = capacity
        args = [
            str(binary), "--namespace", namespace, "--id", worker_id, "--capacity", str(capacity),
            "--listen", endpoint, "--no-multicast-scouting", "--lease-ms", str(lease_ms),
        ]
        if threads is not None:
            args += ["--threads", str(threads)]
        for peer in connect or []:
            args += ["--connect", peer]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)

    def kill(self, signal_number: int = 9) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal_number)
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after 10 s; a stopped (SIGSTOP) worker is continued first so
        that it hears the SIGTERM."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGCONT)
        stop_process(self.proc)


@pytest.fixture
def worker() -> Iterator[Callable[..., WorkerProcess]]:
    """Factory of real ``lookout-worker`` daemons on ``tcp/127.0.0.1:<free port>``, multicast
    scouting off (``--no-multicast-scouting``), in one unique namespace; stopped at teardown.

    ``start(capacity=16)`` returns a :class:`WorkerProcess` once its info queryable answers;
    ``start.namespace`` and ``start.endpoints`` are what a learner passes. ``connect=[...]``
    makes the worker connect to those endpoints too (a learner that listens, for a worker that
    joins mid-run). ``lease_ms`` is the Zenoh lease the worker announces (how long a hung
    worker goes unnoticed by its peers); ``worker_id`` and ``endpoint`` start a worker under
    an id and on an endpoint used before (a restarted worker; the endpoint is not listed
    twice).
    """
    reason = skip_reason()
    if reason:
        pytest.skip(reason)
    binary = worker_binary()
    assert binary is not None
    namespace = unique_namespace("real")
    procs: list[WorkerProcess] = []
    counter = itertools.count()

    def start(
        capacity: int = 16, threads: int | None = None, connect: list[str] | None = None, lease_ms: int = 1000,
        worker_id: str | None = None, endpoint: str | None = None,
    ) -> WorkerProcess:
        endpoint = endpoint or f"tcp/127.0.0.1:{free_port()}"
        worker_id = worker_id or f"w{next(counter)}"
        proc = WorkerProcess(binary, namespace, endpoint, worker_id, capacity, threads, connect, lease_ms)
        procs.append(proc)
        if endpoint not in start.endpoints:
            start.endpoints.append(endpoint)
        _wait_listening(endpoint, proc)
        return proc

    start.namespace = namespace
    start.endpoints = []
    yield start
    for proc in procs:
        proc.stop()


def _wait_listening(endpoint: str, proc: WorkerProcess, timeout_s: float = 20.0) -> None:
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.proc.poll() is not None:
            out = proc.proc.stdout.read() if proc.proc.stdout else ""
            pytest.fail(f"lookout-worker exited with {proc.proc.returncode}:\n{out}")
        try:
            with socket.create_connection((host, int(port)), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    pytest.fail(f"lookout-worker did not listen on {endpoint} within {timeout_s} s")
