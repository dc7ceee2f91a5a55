"""The learner's per-step codec cost, the Rust codec extension against the Python codec it
replaced, in one process with the two alternated round by round: decoding one session's step
reply (``decode_step_reply``) and encoding its step request (``StepRequestEncoder.encode``), at
the sizes of a ``ZenohVecEnv`` step of ``absolute_history`` (23 floats per observation, 2 per
action) with 8 and 64 envs and one episode ending.

    git worktree add /tmp/lookout-5fb3006 5fb3006   # the last commit with learner/lookout/wire/codec.py
    # (its protocol version is older; the step messages' bodies are the same)
    .venv/bin/python docs/tools/codec_overhead.py --old-learner /tmp/lookout-5fb3006/learner
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import time
import types
from pathlib import Path

import numpy as np

from lookout import wire

OBS_DIM, ACTION_DIM = 23, 2


def old_codec(learner: Path) -> types.ModuleType:
    """``lookout.wire.codec`` of an old checkout, loaded under another name beside ours."""
    package = types.ModuleType("oldwire")
    package.__path__ = [str(learner / "lookout" / "wire")]
    sys.modules["oldwire"] = package
    for name in ("errors", "messages", "codec"):
        source = (learner / "lookout" / "wire" / f"{name}.py").read_text().replace("lookout.wire", "oldwire")
        module = types.ModuleType(f"oldwire.{name}")
        module.__file__ = str(learner / "lookout" / "wire" / f"{name}.py")
        sys.modules[module.__name__] = module
        exec(compile(source, module.__file__, "exec"), module.__dict__)
    return sys.modules["oldwire.codec"]


def step_reply(envs: int) -> bytes:
    metrics = wire.EpisodeMetrics(0.5, 0.1, 0.4, 0.1, 0.3, 1.0, 0.2, 0.3)
    return wire.encode(
        wire.StepReply(
            1, 7, envs, 250, np.linspace(0, 1, envs, dtype=np.float32), bytes(envs), bytes([1] + [0] * (envs - 1)),
            [wire.EpisodeEnd(0, 4000, 1.5, metrics, False)], np.ones(OBS_DIM, np.float32), b"",
            np.linspace(0, 1, envs * OBS_DIM, dtype=np.float32), b"",
        )
    )


def per_call_us(call, reps: int) -> float:
    start = time.perf_counter()
    for _ in range(reps):
        call()
    return (time.perf_counter() - start) / reps * 1e6


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old-learner", type=Path, required=True, help="learner/ of a checkout with the Python codec")
    parser.add_argument("--rounds", type=int, default=15)
    parser.add_argument("--reps", type=int, default=20_000)
    args = parser.parse_args()
    old = old_codec(args.old_learner)
    capability = bytes(range(16))
    print("| envs | call | Python codec, us | Rust extension, us | Rust / Python |")
    print("|---|---|---|---|---|")
    for envs in (8, 64):
        payload = step_reply(envs)
        # the same message in the old protocol version's header (the bodies are the same)
        old_payload = payload[:4] + old.PROTOCOL_VERSION.to_bytes(2, "little") + payload[6:]
        actions = np.linspace(-1, 1, envs * ACTION_DIM, dtype=np.float32).reshape(envs, ACTION_DIM)
        old_encoder = old.StepRequestEncoder(1, capability, actions.size)
        new_encoder = wire.StepRequestEncoder(1, capability, actions.size)
        assert bytes(old_encoder.encode(3, actions))[6:] == new_encoder.encode(3, actions)[6:]
        calls = {
            "decode_step_reply": (lambda: old.decode_step_reply(old_payload), lambda: wire.decode_step_reply(payload)),
            "StepRequestEncoder.encode": (lambda: old_encoder.encode(3, actions), lambda: new_encoder.encode(3, actions)),
        }
        for name, (old_call, new_call) in calls.items():
            ratios, olds, news = [], [], []
            for _ in range(args.rounds):
                o, n = per_call_us(old_call, args.reps), per_call_us(new_call, args.reps)
                olds.append(o)
                news.append(n)
                ratios.append(n / o)
            print(f"| {envs} | `{name}` | {statistics.median(olds):.2f} | {statistics.median(news):.2f} | "
                  f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
