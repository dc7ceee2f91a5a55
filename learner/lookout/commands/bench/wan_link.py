"""A WAN link for a worker host of :class:`lookout.commands.bench.netns.Topology`: delay,
jitter and loss on the host's link, in both directions.

Where: on each *worker* host's link only, ``delay_ms`` each way, so the learner <-> worker
round trip gains ``2 x delay_ms`` (``rtt_ms``) and the learner host's link stays clean (several
worker hosts then have one RTT each, as remote hosts behind one learner would). Loss is
``loss_pct`` per packet in each direction.

Two ways to impose it, the first that works here is used (:func:`link_backend`):

- ``netem``: ``tc qdisc replace dev eth0 root netem delay D J loss L`` on the host's ``eth0``
  (worker -> learner) and the same on its bridge port in the router host (learner -> worker).
  Needs the kernel's ``sch_netem``.
- ``delayline``: ``iptables-legacy -j NFQUEUE`` on the host's ``eth0`` (in and out) and
  :mod:`lookout.commands.bench.delayline`, a userspace delay line, in the host's namespace.
  For kernels without ``sch_netem`` (this project's VMs: ``CONFIG_NET_SCH_NETEM`` is not set
  and modules cannot be loaded); costs a Python process per worker host and tens of
  microseconds per packet.
"""

from __future__ import annotations

import gzip
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from lookout.commands.bench import netns

#: Port of the echo server :func:`rtt_p50_ms` starts on the host it probes.
ECHO_PORT = 9099
ECHO = (
    "import socket, sys\n"
    "s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)\n"
    "s.bind((sys.argv[1], int(sys.argv[2]))); s.listen()\n"
    "while True:\n"
    "    c, _ = s.accept(); c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)\n"
    "    while (d := c.recv(64)): c.sendall(d)\n"
    "    c.close()\n"
)
PROBE = (
    "import socket, statistics, sys, time\n"
    "c = socket.create_connection((sys.argv[1], int(sys.argv[2])), timeout=5)\n"
    "c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)\n"
    "r = []\n"
    "for _ in range(int(sys.argv[3])):\n"
    "    t = time.perf_counter(); c.sendall(b'x'); c.recv(64); r.append(time.perf_counter() - t)\n"
    "print(statistics.median(r) * 1000)\n"
)
NETEM = "netem"
DELAYLINE = "delayline"
#: How long the delay line may take to bind its queue, s.
DELAYLINE_START_S = 10.0


@dataclass(frozen=True)
class LinkImpairment:
    """What a worker host's link does to each packet, each way."""

    delay_ms: float
    """One-way delay, ms (the round trip gains twice this)."""
    jitter_ms: float = 0.0
    """Uniform jitter around the delay, +- ms."""
    loss_pct: float = 0.0
    """Packets dropped in each direction, percent."""

    def __post_init__(self) -> None:
        if self.delay_ms < 0 or not 0 <= self.jitter_ms <= self.delay_ms or not 0 <= self.loss_pct < 100:
            raise ValueError(f"a link needs delay_ms >= 0, 0 <= jitter_ms <= delay_ms and 0 <= loss_pct < 100, got {self}")

    @property
    def clean(self) -> bool:
        """Whether the link does nothing (no delay, no loss): then nothing is imposed."""
        return self.delay_ms == 0 and self.loss_pct == 0

    @property
    def rtt_ms(self) -> float:
        """The round trip it adds, ms."""
        return 2.0 * self.delay_ms

    def netem_args(self) -> list[str]:
        """``tc qdisc ... netem`` arguments: ``delay 10ms 1ms loss 1%``."""
        return ["delay", f"{self.delay_ms:g}ms", f"{self.jitter_ms:g}ms", "loss", f"{self.loss_pct:g}%"]

    def delayline_args(self) -> list[str]:
        return ["--delay-ms", f"{self.delay_ms:g}", "--jitter-ms", f"{self.jitter_ms:g}", "--loss-pct", f"{self.loss_pct:g}"]


# --------------------------------------------------------------------------- availability
def kernel_netem_setting() -> str | None:
    """``CONFIG_NET_SCH_NETEM``'s line in the running kernel's config, when it publishes one."""
    config = Path("/proc/config.gz")
    if not config.is_file():
        return None
    with gzip.open(config, "rt") as lines:
        return next((line.strip() for line in lines if "CONFIG_NET_SCH_NETEM" in line), None)


def netem_skip_reason() -> str | None:
    """Why ``tc netem`` cannot be used here, or None (tried on a veth pair in a probe namespace)."""
    if shutil.which("tc") is None:
        return "no `tc` command (iproute2)"
    probe = f"{netns.PREFIX}-{os.getpid()}-netem"
    netns.ip("netns", "add", probe)
    try:
        netns.ip("-n", probe, "link", "add", "probe0", "type", "veth", "peer", "name", "probe1")
        done = subprocess.run(["tc", "-n", probe, "qdisc", "add", "dev", "probe0", "root", "netem", "delay", "1ms"],
                              capture_output=True, text=True, timeout=netns.IP_TIMEOUT_S)
    finally:
        netns.ip("netns", "del", probe, check=False)
    if done.returncode == 0:
        return None
    setting = kernel_netem_setting()
    return f"`tc qdisc add ... netem` failed: {done.stderr.strip()}" + (f" (kernel config: {setting})" if setting else "")


def delayline_skip_reason() -> str | None:
    """Why the NFQUEUE delay line cannot be used here, or None."""
    if shutil.which("iptables-legacy") is None:
        return "no `iptables-legacy` (Debian package iptables) for the NFQUEUE delay line"
    return None


def link_backend() -> tuple[str | None, str | None]:
    """(``netem`` or ``delayline`` or None, why neither works): what :func:`impair` will use.
    Needs namespaces (:func:`lookout.commands.bench.netns.netns_skip_reason`) first."""
    netem = netem_skip_reason()
    if netem is None:
        return NETEM, None
    delayline = delayline_skip_reason()
    if delayline is None:
        return DELAYLINE, None
    return None, f"{netem}; and {delayline}"


# --------------------------------------------------------------------------- what a link does
def rtt_p50_ms(topo: netns.Topology, host: str, round_trips: int = 30) -> float:
    """The median of ``round_trips`` one-byte TCP round trips from the learner host to an echo
    server on ``host``, ms (the echo is stopped after)."""
    addr = netns.HOST_ADDRS[host]
    echo = topo.start(host, f"echo-{host}-{len(topo.procs)}", [sys.executable, "-c", ECHO, addr, str(ECHO_PORT)])
    try:
        topo.wait_listening(host, addr, ECHO_PORT, echo)
        done = subprocess.run(["ip", "netns", "exec", topo.ns["ln"], sys.executable, "-c", PROBE, addr, str(ECHO_PORT), str(round_trips)],
                              capture_output=True, text=True, timeout=30 + round_trips)
    finally:
        echo.kill()
        echo.wait(timeout=5)
    if done.returncode != 0:
        raise RuntimeError(f"the RTT probe to {host} failed: {done.stderr.strip()}")
    return float(done.stdout)


# --------------------------------------------------------------------------- impose, lift
def iptables(ns: str, *args: str) -> None:
    done = subprocess.run(["ip", "netns", "exec", ns, "iptables-legacy", *args], capture_output=True, text=True, timeout=netns.IP_TIMEOUT_S)
    if done.returncode != 0:
        raise RuntimeError(f"`iptables-legacy {' '.join(args)}` in {ns} failed: {done.stderr.strip()}")


NFQUEUE_RULES = (("OUTPUT", "-o"), ("INPUT", "-i"))


def impair(topo: netns.Topology, host: str, link: LinkImpairment, backend: str) -> subprocess.Popen | None:
    """Imposes ``link`` on ``host``'s link with ``backend``; returns the delay line's process
    (None with netem). :func:`lift` undoes it."""
    ns = topo.ns[host]
    if backend == NETEM:
        for where, dev in ((ns, "eth0"), (topo.ns["rt"], f"v-{host}")):
            subprocess.run(["tc", "-n", where, "qdisc", "replace", "dev", dev, "root", "netem", *link.netem_args()],
                           check=True, capture_output=True, timeout=netns.IP_TIMEOUT_S)
        return None
    proc = topo.start(host, f"delayline-{host}-{link.delay_ms:g}ms", [sys.executable, "-m", "lookout.commands.bench.delayline", *link.delayline_args()])
    wait_bound(topo, proc)
    for chain, flag in NFQUEUE_RULES:
        iptables(ns, "-A", chain, flag, "eth0", "-j", "NFQUEUE", "--queue-num", "0", "--queue-bypass")
    return proc


def wait_bound(topo: netns.Topology, proc: subprocess.Popen) -> None:
    """Waits until the delay line says it has bound its queue."""
    log = topo.procs[-1][2]
    deadline = time.monotonic() + DELAYLINE_START_S
    while "bound" not in log.read_text(errors="replace"):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"the delay line did not bind its queue within {DELAYLINE_START_S} s:\n{topo.tails()}")
        time.sleep(0.05)


def lift(topo: netns.Topology, host: str, backend: str, proc: subprocess.Popen | None) -> None:
    """Takes :func:`impair`'s delay, jitter and loss off ``host``'s link."""
    ns = topo.ns[host]
    if backend == NETEM:
        for where, dev in ((ns, "eth0"), (topo.ns["rt"], f"v-{host}")):
            subprocess.run(["tc", "-n", where, "qdisc", "del", "dev", dev, "root"], capture_output=True, timeout=netns.IP_TIMEOUT_S)
        return
    for chain, flag in NFQUEUE_RULES:
        iptables(ns, "-D", chain, flag, "eth0", "-j", "NFQUEUE", "--queue-num", "0", "--queue-bypass")
    if proc is not None:
        proc.terminate()
        proc.wait(timeout=5)
