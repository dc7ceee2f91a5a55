"""One measurement of ``lookout bench``: a vector env stepped with random actions and timed.

- :func:`measure` times any SB3 ``VecEnv`` (the cell of every Python-side column).
- :func:`zenoh_sweep` measures ``ZenohVecEnv`` over a given set of workers at several env counts
  per worker (waiting first until all of them answer, so placement spreads the envs evenly).
- ``python -m lookout.commands.bench.cell --connect ... --workers N --envs-per-worker 1,8`` runs
  :func:`zenoh_sweep` and prints its cells as JSON on stdout: how ``lookout bench`` measures a
  learner that runs in another network namespace (``ip netns exec <ns> python -m ...``).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import time
from collections import Counter
from collections.abc import Callable

import numpy as np

ZENOH = "ZenohVecEnv"
ZENOH_NETNS = "ZenohVecEnv netns"
SUBPROC = "SubprocVecEnv"
DUMMY = "DummyVecEnv"
RUST_SIM = "raw Rust sim"
PING_PONG = "raw Zenoh ping-pong"
#: Distinct random action vectors cycled through in a cell.
ACTION_CYCLE = 256
#: How long to wait for every worker of a sweep to answer, s.
WORKERS_WAIT_S = 20.0


def load1() -> float:
    """The 1-minute load average."""
    return os.getloadavg()[0]


def time_calls(call: Callable[[int], object], seconds: float, warmup_s: float) -> tuple[list[int], float]:
    """Calls ``call(i)`` for i = 0, 1, ...: ``warmup_s`` untimed (and at least 10 calls), then
    ``seconds`` timed; returns each timed call's duration in nanoseconds and the timed loop's
    wall time in seconds."""
    perf = time.perf_counter_ns
    warm_end = perf() + int(warmup_s * 1e9)
    i = 0
    while perf() < warm_end or i < 10:
        call(i)
        i += 1
    durations: list[int] = []
    start = perf()
    end = start + int(seconds * 1e9)
    t1 = start
    while t1 < end:
        t0 = perf()
        call(i)
        t1 = perf()
        durations.append(t1 - t0)
        i += 1
    return durations, (t1 - start) / 1e9


def timing(durations: list[int], wall_s: float, envs: int) -> dict:
    """What a cell reports of its timed calls of ``envs`` env steps each: their count, the
    loop's wall time, env-steps/s and the p50/p99 of a call in microseconds."""
    p50, p99 = np.percentile(np.asarray(durations, np.float64) / 1000.0, [50, 99])
    return {
        "vector_steps": len(durations),
        "seconds": wall_s,
        "env_steps_per_s": len(durations) * envs / wall_s,
        "step_p50_us": float(p50),
        "step_p99_us": float(p99),
    }


def measure(backend: str, venv, seconds: float, warmup_s: float, seed: int) -> dict:
    """Steps ``venv`` with cycled random actions (pre-generated, so action generation is not
    timed) for ``warmup_s`` untimed, then ``seconds`` timed; returns the cell: env-steps/s as
    Python sees it (vector steps x envs / wall time of the loop) and the p50/p99 of ``step()``
    in microseconds (for a ``ZenohVecEnv`` also the p50 of the slowest worker's own step time)."""
    rng = np.random.default_rng(seed)
    space = venv.action_space
    actions = rng.uniform(space.low, space.high, (ACTION_CYCLE, venv.num_envs, *space.shape)).astype(space.dtype)
    load_before = load1()
    venv.reset()
    worker_us: list[int] | None = [] if hasattr(venv, "last_step_time_us") else None

    def step(i: int) -> None:
        venv.step(actions[i % ACTION_CYCLE])
        if worker_us is not None:
            worker_us.append(venv.last_step_time_us)

    durations, wall_s = time_calls(step, seconds, warmup_s)
    return {
        "backend": backend,
        "workers": None,
        "envs_per_worker": venv.num_envs,
        "envs": venv.num_envs,
        **timing(durations, wall_s, venv.num_envs),
        # the timed calls' worker times: the last len(durations) of all calls'
        "worker_step_p50_us": None if worker_us is None else float(np.median(worker_us[-len(durations):])),
        "load1_before": load_before,
        "load1_after": load1(),
    }


def wait_for_workers(namespace: str, connect: list[str], count: int | None, zenoh_config, multicast: bool | None) -> int:
    """Waits until ``count`` workers answer the info query (``None``: at least one, then
    counts who answers); returns how many answered."""
    from lookout.client.transport import Transport, make_config
    from lookout import wire

    probe = Transport(namespace, f"bench-probe-{os.getpid()}", make_config(zenoh_config, connect, multicast=multicast))
    try:
        deadline = time.monotonic() + WORKERS_WAIT_S
        while True:
            found = sum(isinstance(i, wire.WorkerInfo) for i in probe.worker_infos(1.0))
            if found >= (count or 1):
                return found
            if time.monotonic() > deadline:
                raise RuntimeError(f"{found} of {count or 1} workers answered in namespace {namespace!r} within {WORKERS_WAIT_S} s")
            time.sleep(0.1)
    finally:
        probe.close()


def zenoh_sweep(
    backend: str,
    *,
    namespace: str,
    connect: list[str],
    workers: int | None,
    envs_per_worker: list[int],
    env: str,
    seconds: float,
    warmup_s: float,
    seed: int,
    zenoh_config=None,
    multicast: bool | None = False,
    learner_id: str | None = None,
) -> list[dict]:
    """One cell per entry of ``envs_per_worker``: a ``ZenohVecEnv`` of ``n x workers`` envs on
    the workers at ``connect`` (``workers=None``: on however many answer). Each cell records
    the worker count, how many envs each worker hosted (``placement``) and how many times a
    worker was lost while it ran (``worker_losses``, past ``step_timeout_s`` or its lease). ``learner_id``:
    the id of every cell's env (one after the other; default a new one each)."""
    from lookout.client.vec_env import ZenohVecEnv

    found = wait_for_workers(namespace, connect, workers, zenoh_config, multicast)
    cells = []
    for n in envs_per_worker:
        venv = ZenohVecEnv(
            n * found, env, seed=seed, namespace=namespace, connect=connect, zenoh_config=zenoh_config,
            multicast=multicast, rebalance=False, learner_id=learner_id,
        )
        try:
            cell = measure(backend, venv, seconds, warmup_s, seed)
            hosted = Counter(w for w, idx in venv.placement() for _ in idx)
            lost = venv.learner_info().lost_workers
        finally:
            venv.close()
        cell.update(workers=found, envs_per_worker=n, placement=sorted(hosted.values(), reverse=True), worker_losses=lost)
        cells.append(cell)
    return cells


def main(argv: list[str] | None = None) -> int:
    """``python -m lookout.commands.bench.cell``: :func:`zenoh_sweep` with JSON on stdout."""
    p = argparse.ArgumentParser(prog="python -m lookout.commands.bench.cell", description=__doc__.splitlines()[0])
    p.add_argument("--backend", default=ZENOH, help="label of the cells")
    p.add_argument("--namespace", required=True)
    p.add_argument("--connect", action="append", required=True, metavar="ENDPOINT")
    p.add_argument("--workers", type=int, required=True, help="workers to wait for")
    p.add_argument("--envs-per-worker", required=True, help="comma-separated, e.g. 1,8,64")
    p.add_argument("--env", default="pattern_base")
    p.add_argument("--seconds", type=float, required=True)
    p.add_argument("--warmup-s", type=float, required=True)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s", stream=sys.stderr)
    cells = zenoh_sweep(
        a.backend, namespace=a.namespace, connect=a.connect, workers=a.workers,
        envs_per_worker=[int(n) for n in a.envs_per_worker.split(",")], env=a.env,
        seconds=a.seconds, warmup_s=a.warmup_s, seed=a.seed,
    )
    json.dump(cells, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
