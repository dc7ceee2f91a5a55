"""The namespace hosts of ``lookout bench`` at work: a worker in each worker host of a
:class:`lookout.commands.bench.netns.Topology` and the learner's cell in the learner host
(the "ZenohVecEnv netns" cells and the WAN grid, :mod:`lookout.commands.bench.wan`).
"""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from pathlib import Path

from lookout.commands.bench.cell import ZENOH_NETNS
from lookout.commands.bench.netns import HOST_ADDRS, Topology

log = logging.getLogger("lookout.commands.bench.command")

#: Port the workers listen on in their namespaces (each host has its own address).
NETNS_WORKER_PORT = 7460


def log_cell(c: dict) -> None:
    """One ``>> [bench]`` line: a cell's backend, env count, env-steps/s and latency."""
    workers = "" if c["workers"] is None else f" x{c['workers']}"
    latency = "" if c["step_p50_us"] is None else f", p50 {c['step_p50_us']:.1f} us, p99 {c['step_p99_us']:.1f} us"
    log.info(">> [bench] %-20s %4d envs/worker: %10.0f env-steps/s%s", c["backend"] + workers, c["envs_per_worker"], c["env_steps_per_s"], latency)


def netns_sweep(
    args, binary: Path, topo: Topology, hosts: tuple[str, ...], envs: list[int], backend: str = ZENOH_NETNS,
    seconds: float | None = None,
) -> list[dict]:
    """One worker in each of ``hosts`` of ``topo``, the learner's :mod:`lookout.commands.bench.cell`
    in ``ln``, one cell (labelled ``backend``) per env count per worker in ``envs``; ``args`` is ``lookout bench``'s
    ``BenchArgs`` (namespace, env, seconds, warmup, seed); ``seconds`` overrides its measured time
    per cell."""
    seconds = args.seconds if seconds is None else seconds
    port = NETNS_WORKER_PORT + len(hosts)
    endpoints = [f"tcp/{HOST_ADDRS[h]}:{port}" for h in hosts]
    procs = []
    for h, endpoint in zip(hosts, endpoints):
        worker_args = [
            str(binary), "--listen", endpoint, "--no-multicast-scouting", "--namespace", args.namespace,
            "--id", f"bench-{h}", "--capacity", str(max(envs)), "--log-level", "warn",
        ]
        procs.append(topo.start(h, f"worker-{h}-of-{len(hosts)}", worker_args))
    for h, proc in zip(hosts, procs):
        topo.wait_listening(h, HOST_ADDRS[h], port, proc)
    learner = [
        sys.executable, "-m", "lookout.commands.bench.cell", "--backend", backend, "--namespace", args.namespace,
        *[flag for e in endpoints for flag in ("--connect", e)], "--workers", str(len(hosts)),
        "--envs-per-worker", ",".join(map(str, envs)), "--env", args.env, "--seconds", str(seconds),
        "--warmup-s", str(args.warmup_s), "--seed", str(args.seed),
    ]
    timeout_s = 60 + len(envs) * (seconds + args.warmup_s + 30)
    done = subprocess.run(["ip", "netns", "exec", topo.ns["ln"], *learner], capture_output=True, text=True, timeout=timeout_s)
    if done.returncode != 0:
        raise RuntimeError(f"the learner in namespace {topo.ns['ln']} failed:\n{done.stderr[-3000:]}\n{topo.tails()}")
    for proc in procs:
        proc.terminate()
        proc.wait(timeout=10)
    cells = json.loads(done.stdout)
    for c in cells:
        log_cell(c)
    return cells
