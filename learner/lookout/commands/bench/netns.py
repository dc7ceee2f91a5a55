"""Linux network namespaces as hosts on one machine: a learner host, two worker hosts and a
router host wired like a lab, for the multi-host tests (``tests/netns``) and the "across
namespaces" column of ``lookout bench``.

```
   learner 10.77.0.10        worker1 10.77.0.21        worker2 10.77.0.22
        eth0                      eth0                      eth0
          |  veth                   |  veth                   |  veth
        v-ln ------------------- v-w1 -------------------- v-w2
                      br0 10.77.0.1 (router host)
```
Every process runs in its host's namespace (``ip netns exec``), so traffic between hosts goes
through the kernel's real IP stack (veth pairs and a bridge), not loopback. Cutting a host's
link is ``ip -n <host ns> link set eth0 down``.

Names: ``lkt-<pid>-<4 hex>-<host>``, so parallel runs never clash, and a run that was killed
is recognised by its dead pid and cleaned up (its processes killed, its namespaces deleted) by
the next one (:func:`clean_stale`). Every wait is bounded. Namespaces need root and ``ip``
(iproute2); :func:`netns_skip_reason` says which is missing.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import signal
import subprocess
import time
from pathlib import Path

PREFIX = "lkt"
SUBNET = "10.77.0"
ROUTER_ADDR = f"{SUBNET}.1"
ROUTER_PORT = 7447
HOST_ADDRS = {"ln": f"{SUBNET}.10", "w1": f"{SUBNET}.21", "w2": f"{SUBNET}.22"}
#: The worker hosts of the topology, in order.
WORKER_HOSTS = ("w1", "w2")
#: Longest time one ``ip`` command may take, seconds.
IP_TIMEOUT_S = 10.0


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
    """Kills every process in namespace ``name`` (all started by lookout) and deletes it."""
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
    """Deletes the namespaces of earlier runs whose process is gone."""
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
        self.ns = {host: f"{self.tag}-{host}" for host in ("rt", "ln", *WORKER_HOSTS)}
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
        """Waits until something in ``host`` listens on ``addr:port``; fails (with every log's
        tail) when ``proc`` exits first or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                raise AssertionError(f"the process to listen on {addr}:{port} exited with {proc.returncode}:\n{self.tails()}")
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
