"""``decode_step_reply`` of two builds of the codec extension in one process, alternated round by
round (15 rounds of 20,000 calls; median per-call time and the median and range of the per-round
ratios): a step reply of ``absolute_history`` (23 floats per observation) with 8 and 64 envs,
without and with one ended episode. Run with the extension of a protocol-3 checkout built beside
this one's:

    git worktree add /tmp/oldwire e8f69b5
    (cd /tmp/oldwire/proto/python && CARGO_TARGET_DIR=/tmp/oldwire-target cargo build --release)
    .venv/bin/python docs/tools/decode_step_reply_versions.py /tmp/oldwire-target/release/lib_wire.so
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import statistics
import sys
import time
import types
from pathlib import Path

import numpy as np

OBS_DIM = 23
NEW_EXTENSION = Path(__file__).resolve().parents[2] / "learner" / "lookout" / "_wire.abi3.so"


def load(package: str, path: str) -> types.ModuleType:
    """The extension at ``path`` as ``<package>._wire`` (its init function is ``PyInit__wire``)."""
    sys.modules[package] = types.ModuleType(package)
    loader = importlib.machinery.ExtensionFileLoader(f"{package}._wire", path)
    module = importlib.util.module_from_spec(importlib.util.spec_from_file_location(f"{package}._wire", path, loader=loader))
    loader.exec_module(module)
    return module


def step_reply(wire: types.ModuleType, envs: int, ended: bool) -> bytes:
    """One session's step reply in ``wire``'s own protocol (3: the metrics inside each episode
    end; 4: beside them, ``episode_metrics``)."""
    protocol_4 = not hasattr(wire, "EpisodeMetrics")
    values = [0.5, 0.4, 0.2, 0.3, 0.3, 1.0, 0.1, 0.1]
    end = wire.EpisodeEnd(0, 4000, 1.5, False) if protocol_4 else wire.EpisodeEnd(0, 4000, 1.5, wire.EpisodeMetrics(*values), False)
    ends = [end] if ended else []
    metrics = [values] if protocol_4 and ended else []
    arrays = [np.linspace(0, 1, envs, dtype=np.float32), bytes(envs), bytes([int(ended)] + [0] * (envs - 1)), ends]
    arrays += [sum(metrics, [])] if protocol_4 else []
    arrays += [np.ones(OBS_DIM * len(ends), np.float32), b"", np.linspace(0, 1, envs * OBS_DIM, dtype=np.float32), b""]
    return wire.encode(wire.StepReply(1, 7, envs, 250, *arrays))


def per_call_us(call, reps: int) -> float:
    start = time.perf_counter()
    for _ in range(reps):
        call()
    return (time.perf_counter() - start) / reps * 1e6


def main() -> int:
    old, new = load("old", sys.argv[1]), load("new", str(NEW_EXTENSION))
    print("| envs | episode ended | old, us | new, us | new / old per round (range) |")
    print("|---|---|---|---|---|")
    for envs, ended in ((8, False), (8, True), (64, False), (64, True)):
        old_payload, new_payload = step_reply(old, envs, ended), step_reply(new, envs, ended)
        olds, news, ratios = [], [], []
        for _ in range(15):
            o = per_call_us(lambda: old.decode_step_reply(old_payload), 20_000)
            n = per_call_us(lambda: new.decode_step_reply(new_payload), 20_000)
            olds.append(o)
            news.append(n)
            ratios.append(n / o)
        print(f"| {envs} | {'one' if ended else 'none'} | {statistics.median(olds):.2f} | {statistics.median(news):.2f} | "
              f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
