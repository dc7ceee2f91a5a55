"""The namespace fixtures themselves: the skip reasons, leftovers of a killed run are removed,
and a cut link really cuts (so the multi-host tests test what they claim)."""

from __future__ import annotations

import subprocess
import sys
import time

from lookout.commands.bench import netns

from .conftest import HOST_ADDRS, PREFIX, ROUTER_ADDR, clean_stale, ip, our_namespaces, pid_alive


def test_the_skip_reason_names_what_is_missing(monkeypatch) -> None:
    monkeypatch.setattr(netns.os, "geteuid", lambda: 1000)
    assert "need root" in netns.netns_skip_reason()
    monkeypatch.setattr(netns.shutil, "which", lambda name: None)
    assert "no `ip` command" in netns.netns_skip_reason()


def dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    assert not pid_alive(proc.pid)
    return proc.pid


def test_leftovers_of_a_killed_run_are_removed(netns_ready) -> None:
    name = f"{PREFIX}-{dead_pid()}-dead-rt"
    ip("netns", "add", name)
    orphan = subprocess.Popen(["ip", "netns", "exec", name, "sleep", "60"])
    try:
        deadline = time.monotonic() + 5
        while not ip("netns", "pids", name).stdout.split():  # until the orphan is inside
            assert time.monotonic() < deadline, "the orphan never entered its namespace"
            time.sleep(0.02)
        assert name in clean_stale()
        assert name not in our_namespaces()
        assert orphan.wait(timeout=5) != 0  # killed
    finally:
        if orphan.poll() is None:
            orphan.kill()
        ip("netns", "del", name, check=False)


def reachable(topology, host: str, addr: str) -> bool:
    """Whether ``host`` gets a TCP answer (accept or refusal) from ``addr`` within 1 s."""
    probe = (
        "import socket,sys\n"
        "s=socket.socket(); s.settimeout(1.0)\n"
        f"try: s.connect(('{addr}', 9))\n"
        "except ConnectionRefusedError: sys.exit(0)\n"
        "except OSError: sys.exit(1)\n"
    )
    done = subprocess.run(["ip", "netns", "exec", topology.ns[host], sys.executable, "-c", probe], timeout=10)
    return done.returncode == 0


def test_hosts_reach_each_other_through_the_router_host_until_a_cut(topology) -> None:
    assert reachable(topology, "ln", ROUTER_ADDR) and reachable(topology, "ln", HOST_ADDRS["w1"])
    topology.link("w1", up=False)
    assert not reachable(topology, "ln", HOST_ADDRS["w1"])
    assert reachable(topology, "ln", HOST_ADDRS["w2"])
    topology.link("w1", up=True)
    assert reachable(topology, "ln", HOST_ADDRS["w1"])
