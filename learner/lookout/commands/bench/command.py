"""``lookout bench``: how fast the learner sees the envs, against what users would use otherwise.

One command, one process, so every number comes from the same host state:

1. **Sweep** — for each env count per worker in ``envs`` (default 1, 8, 64, 256), random
   actions (pre-generated, cycled) through
   - ``ZenohVecEnv`` on ``pattern_base`` over 1, 2, ... local workers on loopback (``workers``;
     ``n x workers`` envs, ``n`` per worker), or over the workers at ``connect``,
   - ``ZenohVecEnv netns``: the same, with the learner and each worker in its own Linux network
     namespace, linked by veth pairs through a bridge (:mod:`lookout.commands.bench.netns`: the real IP stack
     instead of loopback); the learner runs as ``ip netns exec <ns> python -m
     lookout.commands.bench.cell`` and prints its cells as JSON. Skipped, with the reason, where
     namespaces cannot be created (not root, no ``ip``),
   - SB3 ``SubprocVecEnv`` and ``DummyVecEnv`` over :class:`NullEnv`, a pure-Python env with the
     same spaces that does no work (the pure transport comparison; ``n`` envs, no workers),
   - the raw Rust simulation (``lookout-worker bench``: stepping only, no transport, no Python),
   - the raw Zenoh ping-pong (:mod:`lookout.commands.bench.pingpong`): a step's bytes to a
     second Python process and back, no codec, no env: the floor of a ``ZenohVecEnv`` step.

   Each cell warms up, then times every ``step()`` call (:func:`lookout.commands.bench.cell.measure`):
   env-steps/s as Python sees it and the p50/p99 of the call.
2. **PPO time split** — ``ppo_iterations`` iterations of PPO with the ``thesis`` preset on
   ``ZenohVecEnv`` (one local worker): rollout seconds, update seconds
   (``lookout.commands.timing.TimingCallback``), the rollout fraction, and how much of the rollout is
   spent inside ``venv.step``.
3. **Report** (:mod:`lookout.commands.bench.results`) — ``<out>/bench.json`` (every cell, skip reasons,
   ratios, issue 4's and issue 23's targets, machine facts, versions), ``<out>/bench.md`` (markdown tables)
   and ``<out>/bench.png`` (env-steps/s and p50 latency against envs per worker).

4. **WAN** (``--wan``, instead of 1-3; :mod:`lookout.commands.bench.wan`) — the namespace cells
   with a delay, jitter and loss on every worker host's link, one grid of delays
   (``--wan-delays-ms``), worker counts and env counts (``--wan-envs``), against the step model
   of :mod:`lookout.commands.bench.wan_model`: ``<out>/wan.json`` and ``<out>/wan.md``.

The host may be shared and noisy: every cell records the load average before and after it;
compare cells of one run with each other rather than across runs.

``SubprocVecEnv`` uses the ``fork`` start method: its children then share the parent's imported
modules (SB3 imports torch, ~0.5 GB per child with ``forkserver``/``spawn`` at 64 envs), and the
start method does not change the per-step transport (pickled messages over one pipe per env).
The ``SubprocVecEnv`` cells run last: at 256 envs its children push the 1-minute load average
(recorded before each cell) far up for minutes, which would make the later cells look measured
on a busier host than they were.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import subprocess
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

from lookout.commands.bench import wan as wan_grid
from lookout.commands.bench.cell import DUMMY, RUST_SIM, SUBPROC, ZENOH, ZENOH_NETNS, load1, measure, zenoh_sweep
from lookout.commands.bench.lab import log_cell, netns_sweep
from lookout.commands.bench.pingpong import PingPongServer, measure_ping_pong
from lookout.commands.bench.results import markdown, plot, ratios, targets
from lookout.commands.options import Command, LearnerOptions, comma_counts, option

log = logging.getLogger(__name__)

PPO_SPLIT = "PPO split"


@dataclass
class BenchArgs(LearnerOptions):
    """Arguments of ``lookout bench``; with ``connect``, the ``ZenohVecEnv`` cells run on the
    workers there instead of on local ones (and ``zenoh_config`` is the learner's config)."""

    envs: list[int] = option(factory=lambda: [1, 8, 64, 256], type=comma_counts)
    """Env counts per worker to measure each method at, comma-separated, e.g. 1,8,64,256."""
    workers: list[int] = option(factory=lambda: [1, 2], type=comma_counts)
    """Local worker counts of the ZenohVecEnv columns, comma-separated, e.g. 1,2 (the namespace
    cells have 2 worker hosts)."""
    seconds: float = option(5.0)
    """Measured time per cell, s."""
    warmup_s: float = option(1.0)
    """Untimed stepping before each cell, s."""
    out: Path = option(Path("docs/bench"))
    """Folder for bench.json, bench.md and bench.png."""
    ppo_iterations: int = option(1)
    """PPO iterations of the ``thesis`` preset to time (0: skip the PPO split)."""
    env: str = option("pattern_base")
    """Simulation preset of the ZenohVecEnv cells and the PPO split."""
    seed: int = option(0)
    """Seed of the envs, the random actions and PPO."""
    device: str = option("cpu", choices=["auto", "cpu", "cuda"])
    """Torch device of the PPO split."""
    rust_sim: bool = option(True)
    """Run the raw simulation cells: ``lookout-worker bench``, the simulation alone, at each env
    count."""
    netns: bool = option(True)
    """Measure ``ZenohVecEnv`` across network namespaces too (needs root and ``ip``)."""
    wan: bool = option(False)
    """Run only the WAN grid (:mod:`lookout.commands.bench.wan`): namespace cells whose worker
    links have a delay, jitter and loss, written to wan.json and wan.md in ``out``."""
    wan_delays_ms: list[float] = option(factory=lambda: [0.0, 1.0, 10.0, 50.0], type=wan_grid.delays_ms)
    """One-way delays of each worker host's link in the WAN grid, ms, comma-separated (RTT is
    twice each; 0 is the clean reference)."""
    wan_envs: list[int] = option(factory=lambda: [8, 64, 256], type=comma_counts)
    """Env counts per worker of the WAN grid, comma-separated."""
    wan_jitter_pct: float = option(10.0)
    """Jitter of the WAN links, percent of the delay (uniform, +-)."""
    wan_loss_pct: float = option(1.0)
    """Packets the WAN links drop in each direction, percent."""


class NullEnv(gym.Env):
    """An env with ``pattern_base``'s spaces that does no work: a constant observation, reward
    0, truncation after 4000 steps. Stepping it costs only the vector env's own machinery."""

    metadata: dict[str, Any] = {"render_modes": []}
    observation_space = spaces.Box(0.0, 1.0, (18,), np.float32)
    action_space = spaces.Box(-1.0, 1.0, (4,), np.float32)
    episode_steps = 4000

    def __init__(self) -> None:
        self._obs = np.full(18, 0.5, np.float32)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._t = 0
        return self._obs, {}

    def step(self, action):
        self._t += 1
        return self._obs, 0.0, False, self._t >= self.episode_steps, {}


class StepTimer(VecEnvWrapper):
    """Accumulates the wall time spent in ``step_async`` + ``step_wait`` of the wrapped env."""

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.step_s = 0.0
        self.steps = 0

    def reset(self):
        return self.venv.reset()

    def step_async(self, actions: np.ndarray) -> None:
        self._t0 = time.perf_counter()
        self.venv.step_async(actions)

    def step_wait(self):
        result = self.venv.step_wait()
        self.step_s += time.perf_counter() - self._t0
        self.steps += 1
        return result


def rust_sim_cell(binary: Path, env: str, envs: int, seconds: float) -> dict:
    """``lookout-worker bench``: the simulation stepping alone, for scale."""
    load_before = load1()
    out = subprocess.run(
        [str(binary), "bench", "--env", env, "--envs", str(envs), "--seconds", str(seconds), "--json", "--log-level", "warn"],
        capture_output=True, text=True, check=True, timeout=seconds + 60,
    )
    raw = json.loads(out.stdout)
    return {
        "backend": RUST_SIM,
        "workers": None,
        "envs_per_worker": envs,
        "envs": envs,
        "vector_steps": raw["vector_steps"],
        "seconds": raw["seconds"],
        "env_steps_per_s": raw["env_steps_per_s"],
        "step_p50_us": None,
        "step_p99_us": None,
        "threads": raw["threads"],
        "load1_before": load_before,
        "load1_after": load1(),
    }


def ppo_split(args: BenchArgs, zenoh_kwargs: dict) -> dict:
    """Times ``args.ppo_iterations`` iterations of the ``thesis`` preset on ``ZenohVecEnv``."""
    from stable_baselines3 import PPO

    from lookout.client.vec_env import ZenohVecEnv
    from lookout.commands.ppo_presets import preset
    from lookout.commands.timing import TimingCallback

    ppo = preset("thesis")
    venv = StepTimer(ZenohVecEnv(ppo.num_envs, args.env, seed=args.seed, learner_id=args.learner_id, **zenoh_kwargs))
    try:
        model = PPO("MlpPolicy", venv, seed=args.seed, device=args.device, verbose=0, **ppo.ppo_kwargs())
        timing = TimingCallback()
        started = time.perf_counter()
        model.learn(args.ppo_iterations * ppo.num_envs * ppo.n_steps, callback=timing)
        wall_s = time.perf_counter() - started
    finally:
        venv.close()
    summary = timing.summary()
    return {
        "preset": ppo.record(),
        "iterations": args.ppo_iterations,
        "env_steps": model.num_timesteps,
        "wall_s": wall_s,
        "rollout_s": summary["rollout_s"],
        "update_s": summary["update_s"],
        "rollout_fraction": summary["rollout_fraction"],
        "env_step_s": venv.step_s,
        "env_step_fraction_of_rollout": venv.step_s / summary["rollout_s"],
        "rollout_env_steps_per_s": model.num_timesteps / summary["rollout_s"],
    }


def machine_facts(binary: Path | None) -> dict:
    """Cores, CPU model, memory, OS, load and the versions of everything measured."""
    from lookout.commands.provenance import cpu_model, versions

    mem_kb = next((int(line.split()[1]) for line in Path("/proc/meminfo").read_text().splitlines() if line.startswith("MemTotal")), 0) if Path("/proc/meminfo").is_file() else 0
    facts = {
        "cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)),
        "cpu_model": cpu_model(),
        "memory_gib": round(mem_kb / 2**20, 1),
        "os": f"{platform.system()} {platform.release()}",
        "load_avg_start": list(os.getloadavg()),
        "versions": versions(),
    }
    if binary is not None:
        facts["versions"]["lookout_worker"] = subprocess.run([str(binary), "--version"], capture_output=True, text=True).stdout.strip()
    return facts


def baseline_cells(args: BenchArgs) -> list[dict]:
    """``DummyVecEnv``, then ``SubprocVecEnv``, over :class:`NullEnv` at each env count."""
    makers = [
        (DUMMY, lambda n: DummyVecEnv([NullEnv] * n)),
        (SUBPROC, lambda n: SubprocVecEnv([NullEnv] * n, start_method="fork")),
    ]
    cells = []
    for backend, make in makers:
        for n in args.envs:
            venv = make(n)
            try:
                cells.append(measure(backend, venv, args.seconds, args.warmup_s, args.seed))
            finally:
                venv.close()
            log_cell(cells[-1])
    return cells


def ping_pong_cells(args: BenchArgs) -> list[dict]:
    """The raw Zenoh ping-pong at each env count (one answering process on loopback)."""
    from lookout.client.local_workers import free_tcp_port

    cells = []
    with PingPongServer(f"tcp/127.0.0.1:{free_tcp_port()}") as server:
        for n in args.envs:
            cells.append(measure_ping_pong(n, args.seconds, args.warmup_s, server.endpoint))
            log_cell(cells[-1])
    return cells


def loopback_cells(args: BenchArgs, binary: Path | None) -> tuple[list[dict], str]:
    """``ZenohVecEnv`` over the ``connect`` workers, or over 1, 2, ... fresh local workers
    (``args.workers``) with a slot for every env; returns the cells and where they ran."""
    sweep = {"env": args.env, "seconds": args.seconds, "warmup_s": args.warmup_s, "seed": args.seed, "learner_id": args.learner_id}
    if args.connect:
        cells = zenoh_sweep(
            ZENOH, namespace=args.namespace, connect=args.connect, workers=None, envs_per_worker=args.envs,
            zenoh_config=args.zenoh_config, multicast=None, **sweep,
        )
        for c in cells:
            log_cell(c)
        return cells, ", ".join(args.connect)
    from lookout.client.local_workers import LocalWorkers

    cells = []
    for w in args.workers:
        with LocalWorkers(count=w, namespace=args.namespace, capacity=max(args.envs), binary=binary) as workers:
            for c in zenoh_sweep(ZENOH, namespace=args.namespace, connect=workers.endpoints, workers=w, envs_per_worker=args.envs, **sweep):
                cells.append(c)
                log_cell(c)
    return cells, f"local workers on loopback, {max(args.envs)} slots each"


def netns_cells(args: BenchArgs, binary: Path | None) -> tuple[list[dict], list[dict]]:
    """``ZenohVecEnv netns``: for each worker count, workers in the worker hosts of a
    :class:`lookout.commands.bench.netns.Topology` (listening on their own addresses, peer mode) and the
    learner in the learner host; returns the cells and the skip reasons."""
    from lookout.commands.bench import netns

    if not args.netns:
        reason = "--no-netns"
    elif binary is None:
        reason = "no local lookout-worker binary to start in the namespaces"
    else:
        reason = netns.netns_skip_reason()
    if reason is not None:
        return [], [{"backend": ZENOH_NETNS, "reason": reason}]
    netns.clean_stale()
    cells: list[dict] = []
    skipped = [
        {"backend": f"{ZENOH_NETNS} x{w}", "reason": f"the namespace topology has {len(netns.WORKER_HOSTS)} worker hosts"}
        for w in args.workers if w > len(netns.WORKER_HOSTS)
    ]
    with tempfile.TemporaryDirectory(prefix="lookout-bench-netns-") as logs:
        topo = netns.Topology(Path(logs))
        try:
            try:
                topo.create()
            except RuntimeError as err:
                return [], [{"backend": ZENOH_NETNS, "reason": f"namespaces could not be created: {err}"}]
            for w in (w for w in args.workers if w <= len(netns.WORKER_HOSTS)):
                cells += netns_sweep(args, binary, topo, netns.WORKER_HOSTS[:w], args.envs)
        finally:
            topo.close()
    return cells, skipped


def run_bench(args: BenchArgs) -> dict:
    """Runs every column and the PPO split, writes ``bench.json``, ``bench.md`` and
    ``bench.png`` to ``args.out``; returns the result (what ``bench.json`` holds)."""
    from lookout.client.local_workers import LocalWorkers, WorkerBinaryNotFound, find_worker_binary

    try:  # with remote workers, a missing local binary only costs the raw sim and netns cells
        binary: Path | None = find_worker_binary(build=not args.connect)
    except WorkerBinaryNotFound as err:
        if not args.connect:
            raise
        log.warning(">> [bench] %s; skipping the raw sim and namespace cells", err)
        binary = None
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    facts = machine_facts(binary)
    cells, where = loopback_cells(args, binary)
    cells += ping_pong_cells(args)
    more, skipped = netns_cells(args, binary)
    cells += more
    if not args.rust_sim:
        skipped.append({"backend": RUST_SIM, "reason": "--no-rust-sim"})
    elif binary is None:
        skipped.append({"backend": RUST_SIM, "reason": "no local lookout-worker binary"})
    else:
        for n in args.envs:
            cells.append(rust_sim_cell(binary, args.env, n, args.seconds))
            log_cell(cells[-1])
    cells += baseline_cells(args)
    ppo = None
    if args.ppo_iterations <= 0:
        skipped.append({"backend": PPO_SPLIT, "reason": "--ppo-iterations 0"})
    elif args.connect:
        log.info(">> [bench] PPO thesis preset, %d iteration(s) ...", args.ppo_iterations)
        ppo = ppo_split(args, {"namespace": args.namespace, "connect": args.connect, "zenoh_config": args.zenoh_config})
    else:
        log.info(">> [bench] PPO thesis preset, %d iteration(s) on one local worker ...", args.ppo_iterations)
        with LocalWorkers(count=1, namespace=args.namespace, binary=binary) as workers:
            ppo = ppo_split(args, {"namespace": args.namespace, "connect": workers.endpoints, "multicast": False})
    facts["load_avg_end"] = list(os.getloadavg())
    result = {
        "started": started,
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(args).items()},
        "workers": where,
        "machine": facts,
        "cells": cells,
        "skipped": skipped,
        "ratios": ratios(cells),
        "ppo": ppo,
        "targets": targets(cells, ppo),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench.json").write_text(json.dumps(result, indent=2))
    (args.out / "bench.md").write_text(markdown(result))
    plot(result, args.out / "bench.png")
    return result


def run(args: BenchArgs) -> int:
    """``lookout bench``: runs the benchmark (with ``--wan``, the WAN grid alone) and prints its markdown tables."""
    if args.wan:
        from lookout.client.local_workers import find_worker_binary

        print(wan_grid.markdown(wan_grid.run_wan(args, find_worker_binary(build=True))), end="")
        return 0
    print(markdown(run_bench(args)), end="")
    return 0


COMMAND = Command("bench", "benchmark ZenohVecEnv against SB3 vector envs and the raw sim; PPO time split", BenchArgs, run)
