"""``lookout status [--namespace NS] [--watch [SECONDS]] [--json]``: the live picture of a
namespace for an operator, its workers and learners (:mod:`lookout.commands.namespace_view`).

Output is a rich table on a terminal and plain fixed-width text otherwise; ``--json`` prints
the snapshot as one JSON object (one per line with ``--watch``). ``--watch`` refreshes every
SECONDS (default 2) until Ctrl-C.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

from lookout.commands.namespace_view import DEFAULT_TIMEOUT_S, Output, first_look, look, open_transport, tables
from lookout.commands.options import Command, ZenohOptions, option

#: How often ``--watch`` refreshes when given no SECONDS.
DEFAULT_WATCH_S = 2.0


# --------------------------------------------------------------------------- the command
@dataclass
class StatusArgs(ZenohOptions):
    """Arguments of ``lookout status``."""

    watch: float | None = option(None, nargs="?", const=DEFAULT_WATCH_S, metavar="SECONDS")
    """Refresh every SECONDS (default 2) until Ctrl-C."""
    json: bool = option(False)
    """Print the snapshot as JSON (one line per refresh)."""
    timeout_s: float = option(DEFAULT_TIMEOUT_S)
    """How long each info query waits for answers, s."""
    wait_s: float = option(3.0)
    """How long the first look may take to find everything, s."""


def run(args: StatusArgs) -> int:
    """Prints one snapshot (exit 1 when nothing answers), or refreshes until Ctrl-C."""
    transport = open_transport(args)
    out = Output(as_json_lines=args.json)
    try:
        snapshot = first_look(transport, args.timeout_s, args.wait_s)
        if args.watch is None:
            if snapshot.is_empty():
                print(f">> [status] nothing answers in namespace {args.namespace!r}", file=sys.stderr)
            out.show(snapshot, tables(snapshot))
            return 1 if snapshot.is_empty() else 0
        while True:
            out.show(snapshot, tables(snapshot), live=True)
            time.sleep(args.watch)
            snapshot = look(transport, args.timeout_s)
    except KeyboardInterrupt:
        return 0
    finally:
        out.close()
        transport.close()


COMMAND = Command("status", "workers and learners of a namespace, live", StatusArgs, run)
