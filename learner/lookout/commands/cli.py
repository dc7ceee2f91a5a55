"""The ``lookout`` command line.

- ``lookout train``: PPO on the workers (starts local ones when none answer).
- ``lookout export RUN --out policy.onnx``: the policy (clipped mean, unclipped mean, std when Gaussian) and value head as ONNX.
- ``lookout eval --model RUN | --baseline NAME``: the thesis metrics on seeded games.
- ``lookout experiment GRID.toml``: configurations x seeds, trained and evaluated, resumable.
- ``lookout bench``: env-steps/s and step latency against SB3's vector envs, PPO time split.
- ``lookout report RUNS/EVALS... --out DIR``: markdown report folder with the thesis' figures.
- ``lookout results [PAGE] [--check]``: the tables of a results page made from the records its markers name.
- ``lookout workers start --count N``: worker daemons for this host, in the foreground.
- ``lookout workers list``: who answers in a namespace.
- ``lookout status [--watch]``: every worker and learner of a namespace, live.
- ``lookout acl --worker ID --learner ID``: a router config with access control per identity.
- ``lookout version``: package and protocol versions.

Each command lives in its own module as a :class:`lookout.commands.options.Command`: its
arguments dataclass (whose fields are its flags) and its run function.
"""

from __future__ import annotations

import argparse
import logging
import sys

from lookout.commands import acl, evaluate, experiment, export, status, torch_pin, train, workers
from lookout.commands.bench import command as bench
from lookout.commands.options import Command, add_command, arguments
from lookout.commands.report import command as report
from lookout.commands.results import command as results
from lookout.version import __version__
from lookout.wire import PROTOCOL_VERSION

#: The subcommands after ``version`` and ``workers``, in the order ``lookout --help`` lists them.
COMMANDS: list[Command] = [
    train.COMMAND,
    export.COMMAND,
    bench.COMMAND,
    evaluate.COMMAND,
    experiment.COMMAND,
    report.COMMAND,
    results.COMMAND,
    status.COMMAND,
    acl.COMMAND,
]


def parser() -> argparse.ArgumentParser:
    """The parser of every subcommand."""
    parser = argparse.ArgumentParser(prog="lookout", description="lookout learner tools")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("version", help="print the package and protocol versions")
    workers_sub = sub.add_parser("workers", help=workers.HELP).add_subparsers(dest="action", required=True)
    for command in workers.COMMANDS:
        add_command(workers_sub, command)
    for command in COMMANDS:
        add_command(sub, command)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``lookout`` console script."""
    args = parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.command == "version":
        print(f"lookout {__version__} (protocol v{PROTOCOL_VERSION})")
        return 0
    command: Command = args.lookout_command
    options = arguments(command.args, args)
    try:
        torch_pin.apply_pins(getattr(options, "torch_threads", None), getattr(options, "torch_capability", None))
    except torch_pin.TorchPinError as err:
        print(f">> [lookout] error: {err}", file=sys.stderr)
        return 2
    return command.run(options)


if __name__ == "__main__":
    sys.exit(main())
