"""A ``ZenohVecEnv`` step against its floors, paired: blocks of ``ZenohVecEnv`` steps on one
local worker, of the raw Zenoh ping-pong of the same step's bytes
(:mod:`lookout.commands.bench.pingpong`) and of ``DummyVecEnv`` over the bench's null env
alternate round by round in one process, so the host's drift cancels out of each round's
ratios. Prints, per env count, the median p50 of each and the geometric mean of the per-round
ratios (p50 over the ping-pong's p50; env-steps/s over ``DummyVecEnv``'s) with a paired 95 %
interval (issue 23's targets: at most 1.2x the ping-pong at 8 envs, at least 0.5x
``DummyVecEnv`` at 64).

    .venv/bin/python docs/tools/floor_pairs.py --envs 8,64 --rounds 15 --seconds 1
"""

from __future__ import annotations

import argparse
import statistics

from stable_baselines3.common.vec_env import DummyVecEnv

from lookout.client.local_workers import LocalWorkers, free_tcp_port
from lookout.client.vec_env import ZenohVecEnv
from lookout.commands.bench.cell import measure
from lookout.commands.bench.command import NullEnv
from lookout.commands.bench.pingpong import PingPongServer, measure_ping_pong
from alternation_table import paired_interval  # docs/tools, the script's own folder


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", default="8,64")
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--seconds", type=float, default=1.0)
    args = p.parse_args()
    envs = [int(n) for n in args.envs.split(",")]
    print("| envs | rounds | ZenohVecEnv p50 us | ping-pong p50 us | DummyVecEnv p50 us | p50 / ping-pong's [95 %] "
          "| env-steps/s / DummyVecEnv's [95 %] |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    with LocalWorkers(count=1, namespace="floor-pairs", capacity=max(envs)) as workers, \
            PingPongServer(f"tcp/127.0.0.1:{free_tcp_port()}") as floor:
        for n in envs:
            venv = ZenohVecEnv(n, "pattern_base", seed=0, namespace="floor-pairs", connect=workers.endpoints,
                               multicast=False, rebalance=False)
            dummy = DummyVecEnv([NullEnv] * n)
            rounds = []
            try:
                for _ in range(args.rounds):
                    rounds.append((measure("ZenohVecEnv", venv, args.seconds, 0.1, 0),
                                   measure_ping_pong(n, args.seconds, 0.1, floor.endpoint),
                                   measure("DummyVecEnv", dummy, args.seconds, 0.1, 0)))
            finally:
                venv.close()
                dummy.close()
            p50 = [[cell["step_p50_us"] for cell in cells] for cells in zip(*rounds)]
            to_floor = paired_interval([z["step_p50_us"] / f["step_p50_us"] for z, f, _ in rounds])
            to_dummy = paired_interval([z["env_steps_per_s"] / d["env_steps_per_s"] for z, _, d in rounds])
            print(f"| {n} | {args.rounds} | " + " | ".join(f"{statistics.median(v):.1f}" for v in p50) + " | "
                  + " | ".join(f"{gm:.2f} [{lo:.2f}, {hi:.2f}]" for gm, lo, hi in (to_floor, to_dummy)) + " |")


if __name__ == "__main__":
    main()
