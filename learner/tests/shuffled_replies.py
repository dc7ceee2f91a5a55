"""Runs ``lookout`` with each vector step's step replies handed to the learner in a shuffled
order instead of the order they arrived in: workers that answer in another order, for
``test_reproducible.py``.

    python shuffled_replies.py ORDER_LOG REPLIES_PER_STEP lookout-arguments...

:class:`lookout.client.transport.Transport`'s ``recv`` is replaced in this process only: it
gathers ``REPLIES_PER_STEP`` step replies (one per session of the run), then hands them over
in a permutation from a seeded generator. ``ORDER_LOG`` gets one line per step, the keys the
replies came on in arrival order, ``->``, then in the order handed over. Wake-ups (an empty
payload: ``ZenohVecEnv`` re-checks its deadline) pass straight through.
"""

from __future__ import annotations

import random
import sys
from typing import TextIO

from lookout.client import transport
from lookout.commands import cli

#: Seed of the permutations.
SHUFFLE_SEED = 0


def shuffle_replies(replies_per_step: int, log: TextIO) -> None:
    """Replaces ``Transport.recv`` by one that shuffles every ``replies_per_step`` replies."""
    receive = transport.Transport.recv
    rng = random.Random(SHUFFLE_SEED)
    arrived: list[tuple[str, bytes]] = []
    ready: list[tuple[str, bytes]] = []

    def recv(self) -> tuple[str, bytes]:
        while not ready:
            key, payload = receive(self)
            if not payload:
                return key, payload
            arrived.append((key, payload))
            if len(arrived) == replies_per_step:
                order = rng.sample(arrived, len(arrived))
                log.write(" ".join(k for k, _ in arrived) + " -> " + " ".join(k for k, _ in order) + "\n")
                ready.extend(order)
                arrived.clear()
        return ready.pop(0)

    transport.Transport.recv = recv


def main() -> int:
    log_path, replies_per_step, *argv = sys.argv[1:]
    with open(log_path, "w") as log:
        shuffle_replies(int(replies_per_step), log)
        return cli.main(argv)


if __name__ == "__main__":
    sys.exit(main())
