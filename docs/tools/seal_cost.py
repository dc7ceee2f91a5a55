"""What the session keys cost the learner per call (issue 22): a step reply viewed unsealed
(``decode_step_reply``, what protocol 4 did) and read sealed into the batch arrays
(``StepReplyReader.read_into``: the tag checked, the reply checked and copied), the reply's tag
alone, a step request encoded and sealed, and one ``Open``'s key exchange on the learner's side
(``Handshake()``, then ``opened()`` of the sealed reply, which derives the key). Rounds of
calls alternate the unsealed and the sealed path; prints the median per-call time of each and
the median of the per-round ratios with their range.

    .venv/bin/python docs/tools/seal_cost.py --envs 8,64 --obs-dim 23 --rounds 15 --calls 20000
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from lookout import wire


def per_call_us(fn: Callable[[], object], calls: int) -> float:
    t0 = time.perf_counter()
    for _ in range(calls):
        fn()
    return (time.perf_counter() - t0) / calls * 1e6


def step_reply(envs: int, obs_dim: int) -> bytes:
    """An encoded step reply of ``envs`` envs of ``obs_dim`` floats, no episode ended."""
    return wire.encode(wire.StepReply(
        1, 7, envs, 100, np.zeros(envs, np.float32), bytes(envs), bytes(envs), [], [], [], b"",
        np.arange(envs * obs_dim, dtype=np.float32), b"",
    ))


def keys() -> tuple[wire.SessionKey, wire.SessionKey]:
    learner, worker = wire.Handshake(), wire.Handshake()
    return learner.learner_key(worker.share), worker.worker_key(learner.share)


def compare(name: str, old: Callable[[], object], new: Callable[[], object], rounds: int, calls: int) -> None:
    olds, news = [], []
    for _ in range(rounds):
        olds.append(per_call_us(old, calls))
        news.append(per_call_us(new, calls))
    ratios = [n / o for o, n in zip(olds, news, strict=True)]
    print(f"| {name} | {statistics.median(olds):.2f} | {statistics.median(news):.2f} | "
          f"{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--envs", default="8,64")
    p.add_argument("--obs-dim", type=int, default=23)
    p.add_argument("--action-dim", type=int, default=2)
    p.add_argument("--rounds", type=int, default=15)
    p.add_argument("--calls", type=int, default=20000)
    args = p.parse_args()
    learner, worker = keys()
    spaces = wire.Spaces(args.obs_dim, [wire.ObsPart("x", args.obs_dim)], None, args.action_dim, -1.0, 1.0)
    spec = wire.EnvSpec("p", "default", spaces, 40, 0.1, [], "")
    print("| call | protocol 4 (unsealed), us | protocol 5 (sealed), us | 5 / 4 per round (median, range) |")
    print("|---|---:|---:|---:|")
    for envs in (int(e) for e in args.envs.split(",")):
        plain = step_reply(envs, args.obs_dim)
        sealed = worker.seal(plain, 7)
        reader = wire.StepReplyReader(learner, 1, envs, spec)
        batch = (np.empty((envs, args.obs_dim), np.float32), None, np.empty(envs, np.float32), np.empty((2, envs), np.uint8))
        compare(f"{envs} envs: step reply ({len(plain)} B) viewed / read into the batch", lambda: wire.decode_step_reply(plain),
                lambda: reader.read_into(sealed, 7, 0, *batch), args.rounds, args.calls)
        tag_us = statistics.median(per_call_us(lambda: worker.seal(plain, 7), args.calls) for _ in range(args.rounds))
        print(f"| {envs} envs: the reply's tag alone (a seal) | - | {tag_us:.2f} | - |")
        actions = np.zeros(envs * args.action_dim, np.float32)
        request = wire.StepRequest(1, 7, bytes(16), actions)
        encoder = wire.StepRequestEncoder(1, bytes(16), actions.size, learner)
        compare(f"{envs} envs: step request encoded", lambda: wire.encode(request),
                lambda: encoder.encode(7, actions), args.rounds, args.calls)
    def exchange() -> None:
        handshake, peer = wire.Handshake(), wire.Handshake()
        key = peer.worker_key(handshake.share)
        handshake.opened(key.seal(wire.encode(wire.OpenReply(1, bytes(16), peer.share, spec)), 0))

    calls = max(1, args.calls // 20)
    print(f"\none Open's key exchange, both sides (2 handshakes, 2 X25519, 2 HKDF, a seal and its check): "
          f"{statistics.median(per_call_us(exchange, calls) for _ in range(args.rounds)):.1f} us")


if __name__ == "__main__":
    main()
