"""Multi-host fixtures: four Linux network namespaces on one machine, wired like a lab
(the topology, its names and its helpers live in :mod:`lookout.commands.bench.netns`, which ``lookout bench``
shares).

The router host (``10.77.0.1``) runs a plain Zenoh router (``lookout-router``, the Zenoh
1.10 library the workers use, built with them), ``lookout-worker --mode router``, or ``zenohd``
when one is installed (``$ZENOHD`` or ``.tools/bin/zenohd``, ``make zenohd`` builds it; CI does
not, to stay in its time budget); workers
and the learner are Zenoh clients of the router on ``tcp/10.77.0.1:7447``. Everything a test
starts is killed and every namespace deleted at teardown, whatever happened; a run that was
killed is cleaned up by the next one.

Tests skip (with the reason) only where namespaces cannot be created: not root, or no ``ip``.
The worker is ``$LOOKOUT_WORKER`` or ``target/release/lookout-worker``, the router
``target/release/lookout-router``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from lookout.commands.bench.netns import (  # noqa: F401 - re-exported to the tests of this folder
    HOST_ADDRS, PREFIX, ROUTER_ADDR, ROUTER_PORT, Topology, clean_stale, ip, netns_skip_reason, our_namespaces, pid_alive,
)

REPO_ROOT = Path(__file__).resolve().parents[2]
DRIVER = Path(__file__).resolve().parent / "driver.py"
#: Lease every process announces, ms: a cut link is noticed after about 0.75-1 x this.
LEASE_MS = 1000

#: Measurements of the tests in this run, printed at the end of the session.
MEASUREMENTS: list[dict[str, Any]] = []


# --------------------------------------------------------------------------- binaries
def zenohd_binary() -> Path | None:
    """``$ZENOHD`` or ``.tools/bin/zenohd`` when it is an executable, else ``None``."""
    path = Path(os.environ.get("ZENOHD", REPO_ROOT / ".tools" / "bin" / "zenohd"))
    return path if path.is_file() and os.access(path, os.X_OK) else None


def router_binary() -> Path:
    path = REPO_ROOT / "target" / "release" / "lookout-router"
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(f"no lookout-router at {path}: run `make build`")
    return path


def worker_binary() -> Path:
    path = Path(os.environ.get("LOOKOUT_WORKER", REPO_ROOT / "target" / "release" / "lookout-worker"))
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(f"no lookout-worker at {path}: run `make build` or set $LOOKOUT_WORKER")
    return path


# --------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="session")
def netns_ready() -> list[str]:
    """Skips where namespaces cannot be made; removes leftovers of killed runs."""
    reason = netns_skip_reason()
    if reason:
        pytest.skip(reason)
    return clean_stale()


@pytest.fixture
def topology(netns_ready, tmp_path: Path) -> Iterator[Topology]:
    topo = Topology(tmp_path)
    try:
        topo.create()
        yield topo
    finally:
        topo.close()
    assert not [n for n in our_namespaces() if n.startswith(topo.tag)], "namespaces left behind"


#: The routers every multi-host test runs through: a plain Zenoh router, a worker in router
#: mode, and ``zenohd`` where one is installed.
ROUTERS = ("zenoh-router", "lookout", *(("zenohd",) if zenohd_binary() else ()))


def start_router(topo: Topology, kind: str) -> None:
    """A router of ``kind`` (one of :data:`ROUTERS`) on the router host, lease LEASE_MS.

    The lookout worker as router serves its own env slots in a namespace no learner uses, so
    it only routes."""
    listen = topo.router_endpoint
    if kind == "zenohd":
        args = [str(zenohd_binary()), "-l", listen, "--no-multicast-scouting", f"--cfg=transport/link/tx/lease:{LEASE_MS}"]
    elif kind == "zenoh-router":
        args = [str(router_binary()), "--listen", listen, "--no-multicast-scouting", "--lease-ms", str(LEASE_MS)]
    else:
        args = [
            str(worker_binary()), "--mode", "router", "--listen", listen, "--no-multicast-scouting",
            "--namespace", "router-only", "--id", "router", "--threads", "1", "--capacity", "1",
            "--lease-ms", str(LEASE_MS),
        ]
    proc = topo.start("rt", f"router-{kind}", args)
    topo.wait_listening("rt", ROUTER_ADDR, ROUTER_PORT, proc)


def start_worker(topo: Topology, host: str, namespace: str, capacity: int) -> subprocess.Popen:
    """A ``lookout-worker`` client of the router on ``host``, id = host name, one thread."""
    args = [
        str(worker_binary()), "--mode", "client", "--connect", topo.router_endpoint, "--no-multicast-scouting",
        "--namespace", namespace, "--id", host, "--capacity", str(capacity), "--threads", "1",
        "--lease-ms", str(LEASE_MS),
    ]
    return topo.start(host, f"worker-{host}", args)


class Driver:
    """The learner driver (``driver.py``) in the learner namespace, and its files."""

    def __init__(self, topo: Topology, namespace: str, extra: list[str]) -> None:
        self.topo = topo
        self.events = topo.logs / "events.jsonl"
        self.stop_file = topo.logs / "stop"
        self.result_file = topo.logs / "result.json"
        args = [
            sys.executable, str(DRIVER), "--namespace", namespace, "--connect", topo.router_endpoint,
            "--events", str(self.events), "--stop", str(self.stop_file), "--result", str(self.result_file), *extra,
        ]
        self.proc = topo.start("ln", "learner", args)

    def read_events(self) -> list[dict[str, Any]]:
        if not self.events.exists():
            return []
        lines = self.events.read_text().splitlines()
        return [json.loads(line) for line in lines if line.endswith("}")]

    def wait_for(self, what: str, pred: Callable[[dict[str, Any]], bool], timeout_s: float) -> dict[str, Any]:
        """The first event satisfying ``pred``, waiting up to ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for event in self.read_events():
                if pred(event):
                    return event
            if self.proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(f"no event '{what}' within {timeout_s} s:\n{self.topo.tails()}")

    def finish(self, timeout_s: float = 30.0) -> dict[str, Any]:
        """Asks the driver to stop and returns its result."""
        self.stop_file.touch()
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"the learner driver did not stop within {timeout_s} s:\n{self.topo.tails()}") from None
        assert self.proc.returncode == 0, f"the learner driver failed:\n{self.topo.tails()}"
        return json.loads(self.result_file.read_text())


def pytest_terminal_summary(terminalreporter) -> None:
    if MEASUREMENTS:
        terminalreporter.section("network namespace measurements")
        for m in MEASUREMENTS:
            terminalreporter.write_line(json.dumps(m))
