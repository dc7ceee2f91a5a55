"""The ``lookout`` parsers built from the commands' dataclasses take the flags the documented
commands take, with the same defaults and values (no workers needed: nothing runs)."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import pytest

from lookout.commands import cli
from lookout.commands.options import add_flags, arguments, field_docs, option, plain_help

ZENOH = {"--namespace", "--connect", "--config"}
#: The commands that open sessions on workers also take the learner id they do it under, and
#: the pins of torch (threads, kernel width).
LEARNER = {*ZENOH, "--learner-id", "--torch-threads", "--torch-capability"}

#: Every flag of every command (positionals by name).
FLAGS = {
    ("train",): {
        "--env", "--steps", "--envs", "--seed", "--preset", "--algo", "--hyperparams", "--profile", "--env-overrides", "--local-workers", "--device",
        "--runs-dir", "--run-name", "--resume", "--checkpoint-every", "--no-progress", "--step-timeout-s", *LEARNER,
    },
    ("export",): {"run", "--out", "--samples", "--atol", "--value-rtol"},
    ("eval",): {
        "--model", "--baseline", "--env", "--episodes", "--seed", "--profile", "--game-log", "--out", "--json",
        "--paired", "--paired-out", "--resamples", "--bootstrap-seed", "--local-workers", "--device", "--sampled", "--actions", "--action-seed",
        "--extra-overrides",
        *LEARNER,
    },
    ("experiment",): {"grid", "--out", "--only", "--local-workers", "--device", "--no-progress", "--profile", *LEARNER},
    ("bench",): {
        "--envs", "--workers", "--seconds", "--warmup-s", "--out", "--ppo-iterations", "--env", "--seed", "--device",
        "--no-rust-sim", "--no-netns", "--wan", "--wan-delays-ms", "--wan-envs", "--wan-jitter-pct", "--wan-loss-pct", *LEARNER,
    },
    ("report",): {
        "inputs", "--out", "--seed", "--profile", "--no-episode", "--episode-run", "--episode-s", "--strip-frames",
        "--gif-every", "--resamples", "--bootstrap-seed", "--sampled", "--actions", *LEARNER,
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
def test_every_flag_is_helped_by_its_fields_docstring(words: tuple[str, ...]) -> None:
    parser = subparser(words)
    docs = field_docs(parser.get_default("lookout_command").args)
    for action in parser._actions:
        if not isinstance(action, argparse._HelpAction):
            assert action.help.endswith(plain_help(docs[action.dest])[1:]), action.dest


def test_a_docstring_becomes_plain_help_and_a_no_flag_says_do_not() -> None:
    @dataclasses.dataclass
    class Args:
        watch_s: float = option(2.0)
        """Refresh every ``watch_s`` seconds, 50 % of :func:`lookout.commands.status.refresh`'s
        default."""
        colour: bool = option(True)
        """Print the table in colour."""

    parser = argparse.ArgumentParser()
    add_flags(parser, Args)
    helps = {a.dest: a.help for a in parser._actions}
    assert helps["watch_s"] == "Refresh every watch_s seconds, 50 %% of refresh's default."
    assert helps["colour"] == "do not print the table in colour."
    assert "50 % of refresh's" in " ".join(parser.format_help().split())


def test_an_option_without_a_docstring_is_refused_by_name() -> None:
    @dataclasses.dataclass
    class Args:
        seconds: float = option(1.0)

    with pytest.raises(TypeError, match="Args.seconds has no docstring"):
        add_flags(argparse.ArgumentParser(), Args)


def test_plain_help_drops_rest_markup() -> None:
    assert plain_help("The ``seed`` of :data:`~lookout.x.DEFAULT`,\n   :class:`Grid` ones.") == "The seed of DEFAULT, Grid ones."


@pytest.mark.parametrize("words", sorted(FLAGS), ids=" ".join)
def test_each_command_takes_its_documented_flags(words: tuple[str, ...]) -> None:
    actions = [a for a in subparser(words)._actions if not isinstance(a, argparse._HelpAction)]
    assert {flag for a in actions for flag in (a.option_strings or [a.dest])} == FLAGS[words]


def test_the_defaults_are_the_documented_ones() -> None:
    train = parsed("train")
    assert (train.env, train.steps, train.envs, train.seed, train.preset, train.profile) == ("pattern_base", 5_000_000, None, 0, "thesis", None)
    assert (train.local_workers, train.device, train.runs_dir, train.checkpoint_every, train.progress) == (1, "auto", Path("runs"), 250_000, True)
    assert (train.namespace, train.connect, train.zenoh_config, train.step_timeout_s) == ("default", [], None, 5.0)
    # No learner id: each env picks its own <host>-<pid>-<random>.
    assert [parsed(*words).learner_id for words in (("train",), ("eval",), ("experiment", "g.toml"), ("bench",), ("report", "r"))] == [None] * 5
    export = parsed("export", "run1")
    assert (export.run, export.out, export.samples, export.atol) == (Path("run1"), Path("policy.onnx"), 256, 1e-5)
    evaluate = parsed("eval")
    assert (evaluate.model, evaluate.baseline, evaluate.episodes, evaluate.seed, evaluate.device) == ([], [], 10, 1_000_000, "cpu")
    bench = parsed("bench")
    assert (bench.envs, bench.workers, bench.out, bench.device, bench.rust_sim, bench.netns) == ([1, 8, 64, 256], [1, 2], Path("docs/bench"), "cpu", True, True)
    assert (bench.wan, bench.wan_delays_ms, bench.wan_envs, bench.wan_jitter_pct, bench.wan_loss_pct) == (False, [0, 1, 10, 50], [8, 64, 256], 10, 1)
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
        parsed("train", "--preset", "nobody")
    # A scripted policy or profile is the workers' to offer: the parser takes any name.
    assert (parsed("eval", "--baseline", "spin").baseline, parsed("train", "--profile", "mine").profile) == (["spin"], "mine")


def test_the_learner_id_is_one_key_segment(capsys) -> None:
    assert parsed("train", "--learner-id", "alice.lab-1_x").learner_id == "alice.lab-1_x"
    assert parsed("eval", "--learner-id", "alice").learner_id == "alice"
    for bad in ("a/b", "a*", "", "al ice", "é"):
        with pytest.raises(SystemExit):
            parsed("train", "--learner-id", bad)
        assert "argument --learner-id: " in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parsed("status", "--learner-id", "alice")  # looks only: it opens no session


def test_torch_threads_is_a_count_of_at_least_one(capsys) -> None:
    assert parsed("train", "--torch-threads", "1").torch_threads == 1
    assert parsed("experiment", "recipe").torch_threads is None
    for bad in ("0", "-2", "1.5", "two"):
        with pytest.raises(SystemExit):
            parsed("eval", "--torch-threads", bad)
        assert "argument --torch-threads: " in capsys.readouterr().err


def test_torch_threads_limits_torch_before_the_command_runs(tmp_path: Path) -> None:
    """``--torch-threads`` is in force when the command starts (here a report that finds
    nothing to report and ends at once)."""
    import torch

    before = torch.get_num_threads()
    wanted = before + 1  # not torch's default on any host
    try:
        assert cli.main(["report", str(tmp_path), "--no-episode", "--out", str(tmp_path / "out"), "--torch-threads", str(wanted)]) != 0
        assert torch.get_num_threads() == wanted
    finally:
        torch.set_num_threads(before)


class Opened(Exception):
    """Raised by the stand-ins below in place of opening an env or a transport."""


def test_the_learner_id_reaches_every_env_and_transport_the_commands_open(monkeypatch, tmp_path: Path) -> None:
    """``--learner-id`` is the id of the ``ZenohVecEnv`` of ``train``, of the ``Transport`` that
    asks the workers of ``eval --model`` and of ``eval --baseline`` what they advertise, and of both steps of an ``experiment`` cell;
    the look for workers before (``workers_or_local``) declares no learner token."""
    from lookout.client import local_workers, transport, vec_env
    from lookout.commands import evaluate, experiment, train

    seen: list[tuple[str, object]] = []

    def env(*args, **kwargs):
        seen.append(("env", kwargs.get("learner_id")))
        raise Opened

    def learner_transport(namespace, learner_id, config, announce=True, **kwargs):
        seen.append(("transport" if announce else "probe", learner_id))
        raise Opened

    monkeypatch.setattr(train, "open_vec_env", env)
    monkeypatch.setattr(vec_env, "ZenohVecEnv", env)
    monkeypatch.setattr(transport, "Transport", learner_transport)
    base = ["--learner-id", "alice", "--connect", "tcp/127.0.0.1:9", "--namespace", "lab"]
    with pytest.raises(Opened):
        train.train(parsed("train", "--runs-dir", str(tmp_path / "runs"), *base))
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "model.zip").write_bytes(b"")
    (tmp_path / "run" / "run.json").write_text('{"args": {"env": "pattern_base", "profile": "game"}}')
    with pytest.raises(Opened):
        evaluate.evaluate(evaluate.EvalArgs(model=tmp_path / "run", learner_id="alice", connect=["tcp/127.0.0.1:9"]))
    with pytest.raises(Opened):
        evaluate.evaluate(evaluate.EvalArgs(baseline="random", learner_id="alice", connect=["tcp/127.0.0.1:9"]))
    assert seen == [("env", "alice"), ("transport", "alice"), ("transport", "alice")]

    cell_args: list[object] = []
    monkeypatch.setattr(train, "train", cell_args.append)
    monkeypatch.setattr(evaluate, "evaluate", lambda a: cell_args.append(a) or {"policy": {}, "games": []})
    monkeypatch.setattr(evaluate, "write_result", lambda *a: None)
    monkeypatch.setattr(evaluate, "result_path", lambda *a: None)
    grid = tmp_path / "g.toml"
    grid.write_text('name = "g"\nsteps = 64\nseeds = [0]\neval_episodes = 1\n[[config]]\nname = "c"\nenv = "pattern_base"\n')
    experiment.run_grid(parsed("experiment", str(grid), "--out", str(tmp_path / "grids"), *base))
    assert [type(a).__name__ for a in cell_args] == ["TrainArgs", "EvalArgs"]
    assert [a.learner_id for a in cell_args] == ["alice", "alice"]

    seen.clear()
    with pytest.raises(Opened):
        local_workers.workers_or_local("lab", [], None, 1)
    assert [kind for kind, _ in seen] == ["probe"]
