"""The ``lookout`` command line.

- ``lookout train``: PPO on the workers (starts local ones when none answer).
- ``lookout export RUN --out policy.onnx``: the deterministic policy and value head as ONNX.
- ``lookout eval --model RUN | --baseline NAME``: the thesis metrics on seeded games.
- ``lookout experiment GRID.toml``: configurations x seeds, trained and evaluated, resumable.
- ``lookout bench``: env-steps/s and step latency against SB3's vector envs, PPO time split.
- ``lookout report RUNS/EVALS... --out DIR``: markdown report folder with the thesis' figures.
- ``lookout workers start --count N``: worker daemons for this host, in the foreground.
- ``lookout workers list``: who answers in a namespace.
- ``lookout status [--watch]``: every worker and learner of a namespace, live.
- ``lookout version``: package and protocol versions.

Commands in :data:`COMMAND_MODULES` live in their own modules.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
import time
from pathlib import Path

from lookout.version import __version__
from lookout.wire import keyexpr
from lookout.wire.codec import PROTOCOL_VERSION


#: Subcommands that live in their own module: each has ``add_parser(subparsers)`` (cheap
#: imports only) and ``run(args) -> int`` (the exit code).
COMMAND_MODULES: dict[str, str] = {
    "eval": "lookout.commands.evaluate",
    "experiment": "lookout.commands.experiment",
    "report": "lookout.commands.report.command",
    "status": "lookout.commands.status",
}


def zenoh_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--namespace", default=keyexpr.DEFAULT_NAMESPACE, help="key namespace lookout/<ns>/")
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT", help="Zenoh endpoint to connect to, e.g. tcp/10.0.0.2:7447 (repeatable)")
    parser.add_argument("--config", default=None, help="Zenoh config file (JSON5)")


def workers_list(args: argparse.Namespace) -> int:
    """Prints every worker that answers in the namespace: the workers table of ``lookout status``."""
    from lookout.commands.status import list_workers

    return list_workers(args)


def workers_start(args: argparse.Namespace) -> int:
    """Runs ``--count`` worker daemons until Ctrl-C or SIGTERM."""
    import signal

    from lookout.client.local_workers import LocalWorkers

    extra = [flag for endpoint in args.listen for flag in ("--listen", endpoint)]
    extra += [flag for endpoint in args.connect for flag in ("--connect", endpoint)]
    extra += ["--config", args.config] if args.config else []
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


def _train_parser(sub) -> None:
    from lookout.commands.train import TrainArgs

    p = sub.add_parser("train", help="train a head policy with PPO on the workers")
    d = TrainArgs()
    p.add_argument("--env", default=d.env, help="simulation preset, e.g. pattern_base, position_demo")
    p.add_argument("--steps", type=float, default=d.steps, help="total env steps (5e6 works)")
    p.add_argument("--envs", type=int, default=None, help="number of envs (default: the PPO preset's)")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--preset", choices=["thesis", "fast"], default=d.preset, help="PPO hyperparameters")
    p.add_argument("--profile", choices=["default", "reference"], default=d.profile, help="simulation profile")
    p.add_argument("--env-overrides", default=None, help="TOML/YAML file of simulation overrides")
    p.add_argument("--local-workers", type=int, default=d.local_workers, help="local workers to start when none answer (0: never)")
    p.add_argument("--device", choices=["auto", "cpu", "cuda"], default=d.device)
    p.add_argument("--runs-dir", type=Path, default=d.runs_dir)
    p.add_argument("--run-name", default=None)
    p.add_argument("--resume", type=Path, default=None, help="checkpoint .zip to continue from")
    p.add_argument("--checkpoint-every", type=float, default=d.checkpoint_every, help="env steps between checkpoints")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--step-timeout-s", type=float, default=d.step_timeout_s)
    zenoh_args(p)


def train_command(args: argparse.Namespace) -> int:
    from lookout.commands.train import TrainArgs, train

    overrides = Path(args.env_overrides).read_text() if args.env_overrides else None
    run_dir = train(
        TrainArgs(
            env=args.env,
            steps=int(args.steps),
            envs=args.envs,
            seed=args.seed,
            preset=args.preset,
            profile=args.profile,
            env_overrides=overrides,
            namespace=args.namespace,
            connect=args.connect,
            zenoh_config=args.config,
            local_workers=args.local_workers,
            device=args.device,
            runs_dir=args.runs_dir,
            run_name=args.run_name,
            resume=args.resume,
            checkpoint_every=int(args.checkpoint_every),
            progress=not args.no_progress,
            step_timeout_s=args.step_timeout_s,
        )
    )
    print(run_dir)
    return 0


def _export_parser(sub) -> None:
    p = sub.add_parser("export", help="export a trained policy to ONNX (checked against torch)")
    p.add_argument("run", type=Path, help="run folder (its model.zip) or a checkpoint .zip")
    p.add_argument("--out", type=Path, default=Path("policy.onnx"))
    p.add_argument("--samples", type=int, default=256, help="random observations of the parity check")
    p.add_argument("--atol", type=float, default=1e-5, help="largest accepted |onnx - torch|")


def export_command(args: argparse.Namespace) -> int:
    from lookout.commands.export import ExportArgs, run_export

    return run_export(ExportArgs(run=args.run, out=args.out, samples=args.samples, atol=args.atol))


def _bench_parser(sub) -> None:
    from lookout.commands.bench.command import BenchArgs

    p = sub.add_parser("bench", help="benchmark ZenohVecEnv against SB3 vector envs and the raw sim; PPO time split")
    d = BenchArgs()
    p.add_argument("--envs", default=",".join(map(str, d.envs)), help="comma-separated env counts per worker, e.g. 1,8,64,256")
    p.add_argument("--workers", default=",".join(map(str, d.workers)), help="comma-separated local worker counts, e.g. 1,2")
    p.add_argument("--seconds", type=float, default=d.seconds, help="measured time per cell, s")
    p.add_argument("--warmup-s", type=float, default=d.warmup_s, help="untimed stepping before each cell, s")
    p.add_argument("--out", type=Path, default=d.out, help="folder for bench.json, bench.md and bench.png")
    p.add_argument("--ppo-iterations", type=int, default=d.ppo_iterations, help="thesis-preset PPO iterations to time (0: skip)")
    p.add_argument("--env", default=d.env, help="simulation preset")
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--device", choices=["auto", "cpu", "cuda"], default=d.device, help="torch device of the PPO split")
    p.add_argument("--no-rust-sim", action="store_true", help="skip the raw simulation cells (lookout-worker bench)")
    p.add_argument("--no-netns", action="store_true", help="skip the cells across network namespaces")
    zenoh_args(p)


def bench_command(args: argparse.Namespace) -> int:
    from lookout.commands.bench.command import BenchArgs, run_bench
    from lookout.commands.bench.results import markdown

    def counts(text: str) -> list[int]:
        return [int(n) for n in text.split(",") if n.strip()]

    result = run_bench(
        BenchArgs(
            envs=counts(args.envs),
            workers=counts(args.workers),
            seconds=args.seconds,
            warmup_s=args.warmup_s,
            out=args.out,
            ppo_iterations=args.ppo_iterations,
            env=args.env,
            seed=args.seed,
            namespace=args.namespace,
            connect=args.connect,
            zenoh_config=args.config,
            device=args.device,
            rust_sim=not args.no_rust_sim,
            netns=not args.no_netns,
        )
    )
    print(markdown(result), end="")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``lookout`` console script."""
    parser = argparse.ArgumentParser(prog="lookout", description="lookout learner tools")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("version", help="print the package and protocol versions")
    workers = sub.add_parser("workers", help="lookout-worker daemons").add_subparsers(dest="action", required=True)
    listing = workers.add_parser("list", help="list the workers answering in a namespace")
    zenoh_args(listing)
    listing.add_argument("--wait-s", type=float, default=3.0, help="how long to look for workers, s")
    starting = workers.add_parser("start", help="run worker daemons for this host until Ctrl-C")
    starting.add_argument("--count", type=int, default=1, help="number of daemons")
    starting.add_argument("--capacity", type=int, default=None, help="env slots per daemon")
    starting.add_argument("--threads", type=int, default=None, help="stepping threads per daemon")
    starting.add_argument("--listen", action="append", default=[], metavar="ENDPOINT", help="Zenoh endpoint to listen on (repeatable; with --count 1)")
    zenoh_args(starting)
    _train_parser(sub)
    _export_parser(sub)
    _bench_parser(sub)
    commands = {name: importlib.import_module(module) for name, module in COMMAND_MODULES.items()}
    for command in commands.values():
        command.add_parser(sub)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.command == "version":
        print(f"lookout {__version__} (protocol v{PROTOCOL_VERSION})")
        return 0
    if args.command in commands:
        return commands[args.command].run(args)
    if args.command == "train":
        return train_command(args)
    if args.command == "export":
        return export_command(args)
    if args.command == "bench":
        return bench_command(args)
    if args.action == "start":
        return workers_start(args)
    return workers_list(args)


if __name__ == "__main__":
    sys.exit(main())
