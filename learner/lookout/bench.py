"""``lookout bench``: how fast the learner sees the envs, against what users would use otherwise.

One command, one process, so every number comes from the same host state:

1. **Transport cells** — for each env count, random actions (pre-generated, cycled, so action
   generation is not timed) through
   - ``ZenohVecEnv`` on ``pattern_base`` (local workers started here unless ``connect`` is given),
   - SB3 ``SubprocVecEnv`` and ``DummyVecEnv`` over :class:`NullEnv`, a pure-Python env with the
     same spaces that does no work (the pure transport comparison),
   - the raw Rust simulation (``lookout-worker bench``: stepping only, no transport, no Python).

   Each cell warms up, then times every ``step()`` call with ``time.perf_counter_ns`` for
   ``seconds``: env-steps/s as Python sees it (vector steps x envs / wall time of the loop) and the
   p50/p99 of the call.
2. **PPO time split** — ``ppo_iterations`` iterations of PPO with the ``thesis`` preset on
   ``ZenohVecEnv``: rollout seconds, update seconds (``lookout.train.TimingCallback``), the
   rollout fraction, and how much of the rollout is spent inside ``venv.step``.
3. **Report** — ``<out>/bench.json`` (every cell, ratios, targets, machine facts, versions) and
   ``<out>/bench.md`` (a markdown table).

The host may be shared and noisy: the JSON records the load average around each cell; compare
cells of one run with each other rather than across runs.

``SubprocVecEnv`` uses the ``fork`` start method: its children then share the parent's imported
modules (SB3 imports torch, ~0.5 GB per child with ``forkserver``/``spawn`` at 64 envs), and the
start method does not change the per-step transport (pickled messages over one pipe per env).
"""

from __future__ import annotations

import json
import logging
import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper

log = logging.getLogger(__name__)

ZENOH = "ZenohVecEnv"
SUBPROC = "SubprocVecEnv"
DUMMY = "DummyVecEnv"
RUST_SIM = "raw Rust sim"
#: Distinct random action vectors cycled through in a transport cell.
ACTION_CYCLE = 256


@dataclass
class BenchArgs:
    """Arguments of ``lookout bench``."""

    envs: list[int] = field(default_factory=lambda: [8, 64])
    """Env counts to measure each backend at."""
    seconds: float = 5.0
    """Measured time per transport cell, s."""
    warmup_s: float = 1.0
    """Untimed stepping before each transport cell, s."""
    out: Path = Path("docs/bench")
    """Folder that receives ``bench.json`` and ``bench.md``."""
    ppo_iterations: int = 1
    """PPO iterations of the ``thesis`` preset to time (0: skip the PPO split)."""
    env: str = "pattern_base"
    """Simulation preset of the ``ZenohVecEnv`` cells and the PPO split."""
    seed: int = 0
    """Seed of the envs, the random actions and PPO."""
    namespace: str = "default"
    """Zenoh namespace of the workers."""
    connect: list[str] = field(default_factory=list)
    """Zenoh endpoints of running workers; empty: start one local worker here."""
    zenoh_config: str | None = None
    """A Zenoh JSON5 config file for the learner (with ``connect``)."""
    device: str = "cpu"
    """Torch device of the PPO split."""
    rust_sim: bool = True
    """Also run ``lookout-worker bench`` (the simulation alone) at each env count."""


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


def load1() -> float:
    """The 1-minute load average."""
    return os.getloadavg()[0]


def measure(backend: str, venv: VecEnv, seconds: float, warmup_s: float, seed: int) -> dict:
    """Steps ``venv`` with cycled random actions for ``warmup_s`` untimed, then ``seconds``
    timed; returns the cell: env-steps/s and p50/p99 of ``step()`` in microseconds."""
    rng = np.random.default_rng(seed)
    space = venv.action_space
    actions = rng.uniform(space.low, space.high, (ACTION_CYCLE, venv.num_envs, *space.shape)).astype(space.dtype)
    load_before = load1()
    venv.reset()
    step, perf = venv.step, time.perf_counter_ns
    warm_end = perf() + int(warmup_s * 1e9)
    i = 0
    while perf() < warm_end or i < 10:
        step(actions[i % ACTION_CYCLE])
        i += 1
    worker_us: list[int] | None = [] if backend == ZENOH else None
    durations: list[int] = []
    start = perf()
    end = start + int(seconds * 1e9)
    t1 = start
    while t1 < end:
        t0 = perf()
        step(actions[i % ACTION_CYCLE])
        t1 = perf()
        durations.append(t1 - t0)
        if worker_us is not None:
            worker_us.append(venv.last_step_time_us)
        i += 1
    wall_s = (t1 - start) / 1e9
    p50, p99 = np.percentile(np.asarray(durations, np.float64) / 1000.0, [50, 99])
    cell = {
        "backend": backend,
        "envs": venv.num_envs,
        "vector_steps": len(durations),
        "seconds": wall_s,
        "env_steps_per_s": len(durations) * venv.num_envs / wall_s,
        "step_p50_us": float(p50),
        "step_p99_us": float(p99),
        "load1_before": load_before,
        "load1_after": load1(),
    }
    if worker_us is not None:
        cell["worker_step_p50_us"] = float(np.median(worker_us))
    return cell


def rust_sim_cell(binary: Path, env: str, envs: int, seconds: float) -> dict:
    """``lookout-worker bench``: the simulation stepping alone, for scale."""
    out = subprocess.run(
        [str(binary), "bench", "--env", env, "--envs", str(envs), "--seconds", str(seconds), "--json", "--log-level", "warn"],
        capture_output=True, text=True, check=True, timeout=seconds + 60,
    )
    raw = json.loads(out.stdout)
    return {
        "backend": RUST_SIM,
        "envs": envs,
        "vector_steps": raw["vector_steps"],
        "seconds": raw["seconds"],
        "env_steps_per_s": raw["env_steps_per_s"],
        "step_p50_us": None,
        "step_p99_us": None,
        "threads": raw["threads"],
    }


def ppo_split(args: BenchArgs, zenoh_kwargs: dict) -> dict:
    """Times ``args.ppo_iterations`` iterations of the ``thesis`` preset on ``ZenohVecEnv``."""
    from stable_baselines3 import PPO

    from lookout.ppo_presets import preset
    from lookout.train import TimingCallback
    from lookout.vec_env import ZenohVecEnv

    ppo = preset("thesis")
    venv = StepTimer(ZenohVecEnv(ppo.num_envs, args.env, seed=args.seed, **zenoh_kwargs))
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
    from lookout.train import versions

    model = "unknown"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        model = next((line.split(":", 1)[1].strip() for line in cpuinfo.read_text().splitlines() if line.startswith("model name")), model)
    mem_kb = next((int(line.split()[1]) for line in Path("/proc/meminfo").read_text().splitlines() if line.startswith("MemTotal")), 0) if Path("/proc/meminfo").is_file() else 0
    facts = {
        "cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)),
        "cpu_model": model,
        "memory_gib": round(mem_kb / 2**20, 1),
        "os": f"{platform.system()} {platform.release()}",
        "load_avg_start": list(os.getloadavg()),
        "versions": versions(),
    }
    if binary is not None:
        facts["versions"]["lookout_worker"] = subprocess.run([str(binary), "--version"], capture_output=True, text=True).stdout.strip()
    return facts


def ratios(cells: list[dict], envs: list[int]) -> list[dict]:
    """ZenohVecEnv env-steps/s over each Python baseline's, per env count."""
    rate = {(c["backend"], c["envs"]): c["env_steps_per_s"] for c in cells}
    return [
        {"ratio": f"{ZENOH} / {base}", "envs": n, "env_steps_per_s_ratio": rate[(ZENOH, n)] / rate[(base, n)]}
        for n in envs
        for base in (SUBPROC, DUMMY)
    ]


def targets(cells: list[dict], ppo: dict | None) -> list[dict]:
    """Issue 4's targets, with the measured values (reported, not asserted)."""
    cell = {(c["backend"], c["envs"]): c for c in cells}
    out = []

    def add(target: str, measured: float, met: bool, shown: str) -> None:
        out.append({"target": target, "measured": measured, "met": met, "shown": shown})

    if (ZENOH, 64) in cell:
        v = cell[(ZENOH, 64)]["env_steps_per_s"]
        add("64 envs: >= 300,000 env-steps/s", v, v >= 300_000, f"{v:,.0f}")
    if (ZENOH, 8) in cell:
        v = cell[(ZENOH, 8)]["step_p50_us"]
        add("8 envs: p50 step() <= 250 us", v, v <= 250, f"{v:.1f} us")
    if (ZENOH, 64) in cell and (SUBPROC, 64) in cell:
        v = cell[(ZENOH, 64)]["env_steps_per_s"] / cell[(SUBPROC, 64)]["env_steps_per_s"]
        add("64 envs: >= 10x SubprocVecEnv env-steps/s", v, v >= 10, f"{v:.1f}x")
    if (ZENOH, 8) in cell and (SUBPROC, 8) in cell:
        v = cell[(ZENOH, 8)]["env_steps_per_s"] / cell[(SUBPROC, 8)]["env_steps_per_s"]
        add("8 envs: faster than SubprocVecEnv", v, v > 1, f"{v:.1f}x")
    if ppo is not None:
        v = ppo["rollout_fraction"]
        add("thesis PPO: rollout <= 10% of wall time", v, v <= 0.10, f"{100 * v:.1f}%")
    return out


def markdown(result: dict) -> str:
    """The report as markdown: the transport table with ratio rows, the PPO split, targets."""
    facts = result["machine"]
    lines = [
        f"# lookout bench ({result['started']})",
        "",
        f"{facts['cpu_model']}, {facts['usable_cores']} cores, {facts['memory_gib']} GiB; "
        f"load {facts['load_avg_start'][0]:.2f} at start; {result['args']['seconds']:g} s per cell "
        f"after {result['args']['warmup_s']:g} s warm-up; workers: {result['workers']}.",
        "",
        "| backend | envs | env-steps/s | p50 us | p99 us |",
        "|---|---:|---:|---:|---:|",
    ]

    def us(v: float | None) -> str:
        return "-" if v is None else f"{v:.1f}"

    for c in result["cells"]:
        lines.append(f"| {c['backend']} | {c['envs']} | {c['env_steps_per_s']:,.0f} | {us(c['step_p50_us'])} | {us(c['step_p99_us'])} |")
    for r in result["ratios"]:
        lines.append(f"| ratio {r['ratio']} | {r['envs']} | {r['env_steps_per_s_ratio']:.2f}x | - | - |")
    ppo = result["ppo"]
    if ppo is not None:
        lines += [
            "",
            f"PPO `thesis` on {ZENOH} ({ppo['iterations']} iteration(s), {ppo['env_steps']:,} env steps, {ppo['wall_s']:.1f} s):",
            "",
            "| rollout s | update s | rollout fraction | env step s (of rollout) | rollout env-steps/s |",
            "|---:|---:|---:|---:|---:|",
            f"| {ppo['rollout_s']:.2f} | {ppo['update_s']:.2f} | {100 * ppo['rollout_fraction']:.1f}% "
            f"| {ppo['env_step_s']:.2f} ({100 * ppo['env_step_fraction_of_rollout']:.0f}%) | {ppo['rollout_env_steps_per_s']:,.0f} |",
        ]
    if result["targets"]:
        lines += ["", "| target (issue 4) | measured | met |", "|---|---:|---|"]
        for t in result["targets"]:
            lines.append(f"| {t['target']} | {t['shown']} | {'yes' if t['met'] else 'no'} |")
    return "\n".join(lines) + "\n"


def run_bench(args: BenchArgs) -> dict:
    """Runs every cell and the PPO split, writes ``bench.json`` and ``bench.md`` to
    ``args.out``; returns the result (what ``bench.json`` holds)."""
    from lookout.local_workers import LocalWorkers, WorkerBinaryNotFound, find_worker_binary
    from lookout.vec_env import ZenohVecEnv

    try:  # with remote workers, a missing local binary only costs the raw sim cells
        binary: Path | None = find_worker_binary(build=not args.connect)
    except WorkerBinaryNotFound as err:
        if not args.connect:
            raise
        log.warning(">> [bench] %s; skipping the raw sim cells", err)
        binary = None
    started = time.strftime("%Y-%m-%d %H:%M:%S")
    workers = None
    if args.connect:
        zenoh_kwargs = {"namespace": args.namespace, "connect": args.connect, "zenoh_config": args.zenoh_config}
        where = ", ".join(args.connect)
    else:
        capacity = max([*args.envs, 8])
        workers = LocalWorkers(count=1, namespace=args.namespace, capacity=capacity, binary=binary).start()
        zenoh_kwargs = {"namespace": args.namespace, "connect": workers.endpoints, "multicast": False}
        where = f"1 local worker ({workers.endpoints[0]}, capacity {capacity})"
    try:
        facts = machine_facts(binary)
        cells: list[dict] = []
        for n in args.envs:
            makers = [
                (SUBPROC, lambda n=n: SubprocVecEnv([NullEnv] * n, start_method="fork")),
                (DUMMY, lambda n=n: DummyVecEnv([NullEnv] * n)),
                (ZENOH, lambda n=n: ZenohVecEnv(n, args.env, seed=args.seed, **zenoh_kwargs)),
            ]
            for backend, make in makers:
                venv = make()
                try:
                    cells.append(measure(backend, venv, args.seconds, args.warmup_s, args.seed))
                finally:
                    venv.close()
                c = cells[-1]
                log.info(">> [bench] %-13s %4d envs: %10.0f env-steps/s, p50 %.1f us, p99 %.1f us", backend, n, c["env_steps_per_s"], c["step_p50_us"], c["step_p99_us"])
            if args.rust_sim and binary is not None:
                cells.append(rust_sim_cell(binary, args.env, n, args.seconds))
                log.info(">> [bench] %-13s %4d envs: %10.0f env-steps/s", RUST_SIM, n, cells[-1]["env_steps_per_s"])
        ppo = None
        if args.ppo_iterations > 0:
            log.info(">> [bench] PPO thesis preset, %d iteration(s) ...", args.ppo_iterations)
            ppo = ppo_split(args, zenoh_kwargs)
    finally:
        if workers is not None:
            workers.stop()
    result = {
        "started": started,
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(args).items()},
        "workers": where,
        "machine": facts,
        "cells": cells,
        "ratios": ratios(cells, args.envs),
        "ppo": ppo,
        "targets": targets(cells, ppo),
    }
    result["machine"]["load_avg_end"] = list(os.getloadavg())
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "bench.json").write_text(json.dumps(result, indent=2))
    (args.out / "bench.md").write_text(markdown(result))
    return result
