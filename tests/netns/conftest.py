"""Multi-host fixtures: four Linux network namespaces on one machine, wired like a lab.

```
   learner 10.77.0.10        worker1 10.77.0.21        worker2 10.77.0.22
        eth0                      eth0                      eth0
          |  veth                   |  veth                   |  veth
        v-ln ------------------- v-w1 -------------------- v-w2
                      br0 10.77.0.1 (router host: zenohd or lookout-worker --mode router)
```
Every process runs in its host's namespace (``ip netns exec``); workers and the learner are
Zenoh clients of the router on ``tcp/10.77.0.1:7447``. Cutting a host's link is
``ip -n <host ns> link set eth0 down``.

Names: ``lkt-<pytest pid>-<4 hex>-<host>``, so parallel runs never clash, and a run that was
killed is recognised by its dead pid and cleaned up (its processes killed, its namespaces
deleted) by the next run. Everything a test starts is killed and every namespace deleted at
teardown, whatever happened; every wait is bounded.

Tests skip (with the reason) only where namespaces cannot be created: not root, or no ``ip``.
The ``zenohd`` binary is ``$ZENOHD`` or ``.tools/bin/zenohd`` (``make zenohd`` builds it once);
the worker is ``$LOOKOUT_WORKER`` or ``target/release/lookout-worker``.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
DRIVER = Path(__file__).resolve().parent / "driver.py"
PREFIX = "lkt"
SUBNET = "10.77.0"
ROUTER_ADDR = f"{SUBNET}.1"
ROUTER_PORT = 7447
HOST_ADDRS = {"ln": f"{SUBNET}.10", "w1": f"{SUBNET}.21", "w2": f"{SUBNET}.22"}
#: Lease every process announces, ms: a cut link is noticed after about 0.75-1 x this.
LEASE_MS = 1000
#: Longest time one ``ip`` command may take, seconds.
IP_TIMEOUT_S = 10.0

#: Measurements of the tests in this run, printed at the end of the session.
MEASUREMENTS: list[dict[str, Any]] = []


# --------------------------------------------------------------------------- availability
def netns_skip_reason() -> str | None:
    """Why namespaces cannot be made here, or None."""
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2) on this machine"
    if os.geteuid() != 0:
        return "network namespace tests need root (`ip netns add`); CI runs them as root"
    probe = f"{PREFIX}-{os.getpid()}-probe"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True, timeout=IP_TIMEOUT_S)
    if made.returncode != 0:
        return f"`ip netns add` failed here: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True, timeout=IP_TIMEOUT_S)
    return None


def zenohd_binary() -> Path:
    path = Path(os.environ.get("ZENOHD", REPO_ROOT / ".tools" / "bin" / "zenohd"))
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(f"no zenohd at {path}: run `make zenohd` (builds zenohd 1.10.2 into .tools/ once) or set $ZENOHD")
    return path


def worker_binary() -> Path:
    path = Path(os.environ.get("LOOKOUT_WORKER", REPO_ROOT / "target" / "release" / "lookout-worker"))
    if not (path.is_file() and os.access(path, os.X_OK)):
        pytest.fail(f"no lookout-worker at {path}: run `make build` or set $LOOKOUT_WORKER")
    return path


# --------------------------------------------------------------------------- ip helpers
def ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=IP_TIMEOUT_S)
    if check and done.returncode != 0:
        raise RuntimeError(f"`ip {' '.join(args)}` failed: {done.stderr.strip()}")
    return done


def our_namespaces() -> list[str]:
    out = ip("netns", "list").stdout
    return [line.split()[0] for line in out.splitlines() if line.startswith(f"{PREFIX}-")]


def kill_namespace(name: str) -> None:
    """Kills every process in namespace ``name`` (all started by a lookout test) and deletes it."""
    pids = ip("netns", "pids", name, check=False).stdout.split()
    for pid in pids:
        try:
            os.kill(int(pid), signal.SIGKILL)
        except (ProcessLookupError, ValueError):
            pass
    ip("netns", "del", name, check=False)


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale() -> list[str]:
    """Deletes the namespaces of earlier runs whose pytest process is gone."""
    removed = []
    for name in our_namespaces():
        found = re.match(rf"{PREFIX}-(\d+)-", name)
        if found and not pid_alive(int(found.group(1))):
            kill_namespace(name)
            removed.append(name)
    return removed


# --------------------------------------------------------------------------- the topology
class Topology:
    """The four hosts of the module docs, and the processes started in them."""

    def __init__(self, logs: Path) -> None:
        self.tag = f"{PREFIX}-{os.getpid()}-{secrets.token_hex(2)}"
        self.ns = {host: f"{self.tag}-{host}" for host in ("rt", "ln", "w1", "w2")}
        self.logs = logs
        self.procs: list[tuple[str, subprocess.Popen, Path]] = []
        self.router_endpoint = f"tcp/{ROUTER_ADDR}:{ROUTER_PORT}"

    def create(self) -> None:
        for name in self.ns.values():
            ip("netns", "add", name)
            ip("-n", name, "link", "set", "lo", "up")
        rt = self.ns["rt"]
        ip("-n", rt, "link", "add", "br0", "type", "bridge")
        ip("-n", rt, "addr", "add", f"{ROUTER_ADDR}/24", "dev", "br0")
        ip("-n", rt, "link", "set", "br0", "up")
        for host, addr in HOST_ADDRS.items():
            ns, port = self.ns[host], f"v-{host}"
            ip("-n", ns, "link", "add", "eth0", "type", "veth", "peer", "name", port, "netns", rt)
            ip("-n", ns, "addr", "add", f"{addr}/24", "dev", "eth0")
            ip("-n", ns, "link", "set", "eth0", "up")
            ip("-n", rt, "link", "set", port, "master", "br0")
            ip("-n", rt, "link", "set", port, "up")

    def link(self, host: str, up: bool) -> float:
        """Brings ``host``'s link up or down; returns the wall time just after, seconds."""
        ip("-n", self.ns[host], "link", "set", "eth0", "up" if up else "down")
        return time.time()

    def start(self, host: str, name: str, args: list[str]) -> subprocess.Popen:
        """Runs ``args`` in ``host``'s namespace, output to ``<logs>/<name>.log``."""
        log_path = self.logs / f"{name}.log"
        out = open(log_path, "w")  # noqa: SIM115 - closed when the process is reaped
        proc = subprocess.Popen(
            ["ip", "netns", "exec", self.ns[host], *args], stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
        )
        out.close()
        self.procs.append((name, proc, log_path))
        return proc

    def wait_listening(self, host: str, addr: str, port: int, proc: subprocess.Popen, timeout_s: float = 15.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise AssertionError(f"the router exited with {proc.returncode}:\n{self.tails()}")
            done = subprocess.run(
                ["ip", "netns", "exec", self.ns[host], "ss", "-Hltn", f"src {addr}:{port}"],
                capture_output=True, text=True, timeout=IP_TIMEOUT_S,
            )
            if done.stdout.strip():
                return
            time.sleep(0.1)
        raise AssertionError(f"nothing listened on {addr}:{port} in {host} within {timeout_s} s:\n{self.tails()}")

    def tails(self, lines: int = 25) -> str:
        """The last lines of every process log, for failure messages."""
        parts = []
        for name, _, path in self.procs:
            text = path.read_text(errors="replace").splitlines()[-lines:] if path.exists() else []
            parts.append(f"--- {name} ---\n" + "\n".join(text))
        return "\n".join(parts)

    def close(self) -> None:
        """Kills every process started here, then deletes the namespaces."""
        for _, proc, _ in self.procs:
            if proc.poll() is None:
                proc.kill()
        for _, proc, _ in self.procs:
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
        for name in self.ns.values():
            kill_namespace(name)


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


ROUTERS = ("zenohd", "lookout")


def start_router(topo: Topology, kind: str) -> None:
    """``zenohd`` or a ``lookout-worker --mode router`` on the router host, lease LEASE_MS.

    The lookout router serves its own env slots in a namespace no learner uses, so it only
    routes."""
    listen = topo.router_endpoint
    if kind == "zenohd":
        args = [str(zenohd_binary()), "-l", listen, "--no-multicast-scouting", f"--cfg=transport/link/tx/lease:{LEASE_MS}"]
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
