"""The ``lookout`` parsers built from the commands' dataclasses take the flags the documented
commands take, with the same defaults and values (no workers needed: nothing runs)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from lookout.commands import cli
from lookout.commands.options import arguments

ZENOH = {"--namespace", "--connect", "--config"}

#: Every flag of every command (positionals by name).
FLAGS = {
    ("train",): {
        "--env", "--steps", "--envs", "--seed", "--preset", "--algo", "--hyperparams", "--profile", "--env-overrides", "--local-workers", "--device",
        "--runs-dir", "--run-name", "--resume", "--checkpoint-every", "--no-progress", "--step-timeout-s", *ZENOH,
    },
    ("export",): {"run", "--out", "--samples", "--atol", "--value-rtol"},
    ("eval",): {
        "--model", "--baseline", "--env", "--episodes", "--seed", "--profile", "--game-log", "--out", "--json",
        "--paired", "--paired-out", "--resamples", "--bootstrap-seed", "--local-workers", "--device", *ZENOH,
    },
    ("experiment",): {"grid", "--out", "--only", "--local-workers", "--device", "--no-progress", "--profile", *ZENOH},
    ("bench",): {
        "--envs", "--workers", "--seconds", "--warmup-s", "--out", "--ppo-iterations", "--env", "--seed", "--device",
        "--no-rust-sim", "--no-netns", *ZENOH,
    },
    ("report",): {
        "inputs", "--out", "--seed", "--profile", "--no-episode", "--episode-run", "--episode-s", "--strip-frames",
        "--gif-every", "--resamples", "--bootstrap-seed", *ZENOH,
    },
    ("status",): {"--watch", "--json", "--timeout-s", "--wait-s", *ZENOH},
    ("workers", "list"): {"--wait-s", *ZENOH},
    ("acl",): {
        "--namespace", "--worker", "--learner", "--out", "--listen", "--router", "--users-file", "--tls-key", "--tls-cert",
        "--tls-ca", "--no-credentials",
    },
    ("workers", "start"): {"--count", "--capacity", "--threads", "--listen", *ZENOH},
}


def subparser(words: tuple[str, ...]) -> argparse.ArgumentParser:
    parser = cli.parser()
    for word in words:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[word]
    return parser


def parsed(*argv: str):
    """The arguments dataclass ``lookout argv...`` runs its command with."""
    args = cli.parser().parse_args(list(argv))
    return arguments(args.lookout_command.args, args)


@pytest.mark.parametrize("words", sorted(FLAGS), ids=" ".join)
def test_each_command_takes_its_documented_flags(words: tuple[str, ...]) -> None:
    actions = [a for a in subparser(words)._actions if not isinstance(a, argparse._HelpAction)]
    assert {flag for a in actions for flag in (a.option_strings or [a.dest])} == FLAGS[words]


def test_the_defaults_are_the_documented_ones() -> None:
    train = parsed("train")
    assert (train.env, train.steps, train.envs, train.seed, train.preset, train.profile) == ("pattern_base", 5_000_000, None, 0, "thesis", "game")
    assert (train.local_workers, train.device, train.runs_dir, train.checkpoint_every, train.progress) == (1, "auto", Path("runs"), 250_000, True)
    assert (train.namespace, train.connect, train.zenoh_config, train.step_timeout_s) == ("default", [], None, 5.0)
    export = parsed("export", "run1")
    assert (export.run, export.out, export.samples, export.atol) == (Path("run1"), Path("policy.onnx"), 256, 1e-5)
    evaluate = parsed("eval")
    assert (evaluate.model, evaluate.baseline, evaluate.episodes, evaluate.seed, evaluate.device) == ([], [], 10, 1_000_000, "cpu")
    bench = parsed("bench")
    assert (bench.envs, bench.workers, bench.out, bench.device, bench.rust_sim, bench.netns) == ([1, 8, 64, 256], [1, 2], Path("docs/bench"), "cpu", True, True)
    report = parsed("report", "runs")
    assert (report.inputs, report.out, report.episode, report.namespace, report.episode_s) == ([Path("runs")], Path("report"), True, None, 21.0)
    status = parsed("status")
    assert (status.watch, status.json, status.timeout_s, status.wait_s) == (None, False, 1.0, 3.0)
    start = parsed("workers", "start")
    assert (start.count, start.capacity, start.threads, start.listen) == (1, None, None, [])


def test_flags_read_their_values(tmp_path: Path) -> None:
    overrides = tmp_path / "o.toml"
    overrides.write_text("episode_steps = 50\n")
    train = parsed(
        "train", "--steps", "2e6", "--checkpoint-every", "1e5", "--env-overrides", str(overrides), "--no-progress",
        "--connect", "tcp/a:1", "--connect", "tcp/b:2", "--config", "z.json5", "--namespace", "lab",
    )
    assert (train.steps, train.checkpoint_every, train.env_overrides, train.progress) == (2_000_000, 100_000, "episode_steps = 50\n", False)
    assert (train.connect, train.zenoh_config, train.namespace) == (["tcp/a:1", "tcp/b:2"], "z.json5", "lab")
    assert parsed("bench", "--envs", "1,8", "--no-rust-sim", "--no-netns").envs == [1, 8]
    evaluate = parsed("eval", "--model", "r1", "--model", "r2", "--baseline", "entropy", "--game-log", "logs/g1", "--json")
    assert (evaluate.model, evaluate.baseline, evaluate.game_log, evaluate.json) == ([Path("r1"), Path("r2")], ["entropy"], [Path("logs/g1")], True)
    assert (parsed("status", "--watch").watch, parsed("status", "--watch", "5").watch) == (2.0, 5.0)
    assert parsed("report", "a", "b", "--no-episode").episode is False
    with pytest.raises(SystemExit):
        parsed("eval", "--baseline", "nobody")
