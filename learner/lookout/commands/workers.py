"""``lookout workers start|list``: worker daemons for this host, and who answers in a namespace.

- ``lookout workers start --count N``: N ``lookout-worker`` daemons in the foreground (see
  :mod:`lookout.client.local_workers`) until Ctrl-C or SIGTERM, or until one of them exits.
- ``lookout workers list``: the workers table of ``lookout status`` (:mod:`lookout.commands.namespace_view`)
  once; exit code 1 when no worker answers.
"""

from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass

from lookout.commands.options import Command, ZenohOptions, option
from lookout.commands.namespace_view import DEFAULT_TIMEOUT_S, Output, first_look, open_transport, workers_table

#: Help of ``lookout workers``.
HELP = "lookout-worker daemons"


@dataclass
class WorkersListArgs(ZenohOptions):
    """Arguments of ``lookout workers list``."""

    wait_s: float = option(3.0)
    """How long to look for workers, s."""


@dataclass
class WorkersStartArgs(ZenohOptions):
    """Arguments of ``lookout workers start``: the daemons' own Zenoh flags are the options of
    :class:`ZenohOptions` and ``listen``."""

    count: int = option(1)
    """Number of daemons."""
    capacity: int | None = option(None)
    """Env slots per daemon."""
    threads: int | None = option(None)
    """Stepping threads per daemon."""
    listen: list[str] = option(factory=list, metavar="ENDPOINT")
    """Zenoh endpoint to listen on (repeatable; with --count 1)."""


def list_workers(args: WorkersListArgs) -> int:
    """Prints every worker that answers in the namespace; 1 when none does."""
    transport = open_transport(args)
    try:
        snapshot = first_look(transport, DEFAULT_TIMEOUT_S, args.wait_s, learners=False)
    finally:
        transport.close()
    if not snapshot.workers:
        print(f">> [lookout] no workers answer in namespace {args.namespace!r}", file=sys.stderr)
        return 1
    Output(as_json_lines=False).show(snapshot, [workers_table(snapshot.workers)])
    return 0


def start_workers(args: WorkersStartArgs) -> int:
    """Runs ``args.count`` worker daemons until Ctrl-C or SIGTERM."""
    from lookout.client.local_workers import LocalWorkers

    extra = [flag for endpoint in args.listen for flag in ("--listen", endpoint)]
    extra += [flag for endpoint in args.connect for flag in ("--connect", endpoint)]
    extra += ["--config", args.zenoh_config] if args.zenoh_config else []
    extra += ["--capacity", str(args.capacity)] if args.capacity else []
    extra += ["--threads", str(args.threads)] if args.threads else []
    workers = LocalWorkers(count=args.count, namespace=args.namespace, isolated=False, extra_args=extra, log_level="info")
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    with workers:
        try:
            while all(workers.alive()):
                time.sleep(0.5)
            print(">> [workers] a worker exited; stopping the others", file=sys.stderr)
            return 1
        except KeyboardInterrupt:
            return 0


COMMANDS = [
    Command("list", "list the workers answering in a namespace", WorkersListArgs, list_workers),
    Command("start", "run worker daemons for this host until Ctrl-C", WorkersStartArgs, start_workers),
]
