"""The floor of a learner's step: a raw Python-to-Python Zenoh round trip of a step's bytes.

The learner side does what ``ZenohVecEnv`` does on the wire and nothing else: ``put`` a
payload the size of an ``n``-env step request, then a blocking ``recv()`` (default FIFO
handler) of a payload the size of its step reply. The other side is a second Python process
(``python -m lookout.commands.bench.pingpong --listen ENDPOINT ...``) whose subscriber callback
publishes the reply bytes at once. No codec, no seal, no environment: what is left of a
``ZenohVecEnv`` step once everything lookout adds is taken away.

The sizes are those of protocol 5's sealed messages for ``pattern_base``'s spaces (18
observation floats, 4 actions, no episode ended), computed by the codec.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

import numpy as np

from lookout import wire
from lookout.commands.bench.cell import PING_PONG, load1, time_calls, timing

#: Spaces of ``pattern_base`` (the bench's :class:`lookout.commands.bench.command.NullEnv` has the same).
OBS_DIM, ACTION_DIM = 18, 4
REQUEST_KEY, REPLY_KEY = "lookout-bench/pingpong/request", "lookout-bench/pingpong/reply"
#: How long to wait for the answering process to be ready, s.
READY_TIMEOUT_S = 20.0


def message_bytes(envs: int) -> tuple[int, int]:
    """(sealed step request, sealed step reply) bytes of ``envs`` envs of ``pattern_base``."""
    request = wire.encode(wire.StepRequest(1, 1, bytes(wire.CAPABILITY_LEN), np.zeros(envs * ACTION_DIM, np.float32)))
    reply = wire.encode(wire.StepReply(
        1, 1, envs, 0, np.zeros(envs, np.float32), bytes(envs), bytes(envs), [], [], [], b"",
        np.zeros(envs * OBS_DIM, np.float32), b"",
    ))
    return len(request) + wire.SEAL_LEN, len(reply) + wire.SEAL_LEN


def _config(listen: str | None = None, connect: str | None = None):
    from lookout.client.transport import make_config

    return make_config(None, [connect] if connect else None, listen=[listen] if listen else [], multicast=False)


def serve(listen: str) -> None:
    """The answering side: for each request, a reply of the size the request's first 8 bytes
    name (little-endian), published from the subscriber callback. Prints ``ready`` and runs
    until stdin closes."""
    import zenoh

    session = zenoh.open(_config(listen=listen))
    publisher = session.declare_publisher(REPLY_KEY)
    replies: dict[int, bytes] = {}

    def answer(sample: zenoh.Sample) -> None:
        size = int.from_bytes(sample.payload.to_bytes()[:8], "little")
        publisher.put(replies.setdefault(size, bytes(size)))

    subscriber = session.declare_subscriber(REQUEST_KEY, answer)
    print("ready", flush=True)
    sys.stdin.read()
    subscriber.undeclare()
    session.close()


def measure_ping_pong(envs: int, seconds: float, warmup_s: float, endpoint: str) -> dict:
    """One cell: round trips of an ``envs``-env step's bytes to the answering process at
    ``endpoint`` for ``seconds`` (after ``warmup_s``), as :func:`lookout.commands.bench.cell.measure`
    reports a vector env's steps."""
    import zenoh

    request_bytes, reply_bytes = message_bytes(envs)
    request = reply_bytes.to_bytes(8, "little") + bytes(request_bytes - 8)
    session = zenoh.open(_config(connect=endpoint))
    try:
        publisher = session.declare_publisher(REQUEST_KEY)
        subscriber = session.declare_subscriber(REPLY_KEY)
        load_before = load1()
        put, recv = publisher.put, subscriber.recv
        _wait_for_route(put, subscriber, request)

        def round_trip(_: int) -> None:
            put(request)
            recv().payload.to_bytes()

        durations, wall_s = time_calls(round_trip, seconds, warmup_s)
    finally:
        session.close()
    return {
        "backend": PING_PONG,
        "workers": None,
        "envs_per_worker": envs,
        "envs": envs,
        **timing(durations, wall_s, envs),
        "request_bytes": request_bytes,
        "reply_bytes": reply_bytes,
        "load1_before": load_before,
        "load1_after": load1(),
    }


def _wait_for_route(put, subscriber, request: bytes) -> None:
    """Puts ``request`` until a reply comes back (the peers' routes are set up)."""
    deadline = time.monotonic() + READY_TIMEOUT_S
    while time.monotonic() < deadline:
        put(request)
        time.sleep(0.05)
        if subscriber.try_recv() is not None:
            while subscriber.try_recv() is not None:
                pass
            return
    raise RuntimeError(f"the ping-pong process did not answer within {READY_TIMEOUT_S:g} s")


class PingPongServer:
    """The answering process, listening on ``endpoint``; a context manager."""

    def __init__(self, endpoint: str) -> None:
        self.endpoint = endpoint
        self._proc = subprocess.Popen(
            [sys.executable, "-m", "lookout.commands.bench.pingpong", "--listen", endpoint],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )

    def __enter__(self) -> PingPongServer:
        assert self._proc.stdout is not None
        line = self._proc.stdout.readline().strip()
        if line != "ready":
            self.__exit__()
            raise RuntimeError(f"the ping-pong process did not start (it printed {line!r})")
        return self

    def __exit__(self, *exc) -> None:
        assert self._proc.stdin is not None
        self._proc.stdin.close()
        try:
            self._proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


def main(argv: list[str] | None = None) -> int:
    """``python -m lookout.commands.bench.pingpong --listen ENDPOINT``: the answering side."""
    p = argparse.ArgumentParser(prog="python -m lookout.commands.bench.pingpong", description=__doc__.splitlines()[0])
    p.add_argument("--listen", required=True, help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7600")
    serve(p.parse_args(argv).listen)
    return 0


if __name__ == "__main__":
    sys.exit(main())
