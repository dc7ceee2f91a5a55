"""``lookout eval`` against real workers: the same seed gives the same numbers, however many
workers play the games; models and baselines meet the same games; recorded games are loaded
only from directories the worker allows; bad input gets a named error."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from stable_baselines3 import PPO

from lookout.client.vec_env import ZenohVecEnv
from lookout.commands import cli
from lookout.commands.evaluate import EVAL_FORMAT, EvalArgs, EvaluationError, evaluate, markdown_table

pytestmark = pytest.mark.worker

SHORT = "episode_steps = 120\n"


def baseline_args(worker, endpoints, name="entropy", **kw) -> EvalArgs:
    return EvalArgs(baseline=name, episodes=4, seed=7, namespace=worker.namespace, connect=endpoints, local_workers=0, **kw)


def without_wall_time(result: dict) -> dict:
    return {k: v for k, v in result.items() if k != "wall_s"}


def test_baseline_results_repeat_and_do_not_depend_on_the_worker_count(worker):
    first = worker(capacity=4)
    one = evaluate(baseline_args(worker, [first.endpoint]))
    again = evaluate(baseline_args(worker, [first.endpoint]))
    second = worker(capacity=4)
    spread = evaluate(baseline_args(worker, worker.endpoints))
    assert without_wall_time(one) == without_wall_time(again)
    assert one["games"] == spread["games"] and one["coverage"] == spread["coverage"]
    assert second.endpoint in worker.endpoints
    other_seed = evaluate(EvalArgs(**{**baseline_args(worker, [first.endpoint]).__dict__, "seed": 8}))
    assert other_seed["games"] != one["games"]


def test_a_result_holds_the_metrics_the_workers_name_and_the_coverage_heatmap(worker):
    w = worker(capacity=4)
    result = evaluate(baseline_args(worker, [w.endpoint], name="static-pattern"))
    assert result["format"] == EVAL_FORMAT and result["policy"] == {"kind": "baseline", "name": "static-pattern"}
    assert (result["preset"], result["episodes"], [g["game"] for g in result["games"]]) == ("position_base", 4, [0, 1, 2, 3])
    assert all(g["length"] == 4000 for g in result["games"])
    metrics = result["metrics"]
    assert [m["name"] for m in metrics if m["headline"]] == [
        "mean_ball_confidence", "mean_robot_confidence", "ball_localised_fraction", "robots_localised_fraction",
    ], "the soccer workers' headline"
    assert [m["name"] for m in metrics[-2:]] == ["field_coverage", "episode_return"], "and what every evaluation adds"
    compared = [m for m in metrics if m["better"] != "Neither"]
    assert list(result["summary"]) == [m["label"].replace(" ", "_") for m in compared]
    for m in compared:
        values = [g[m["name"]] for g in result["games"]]
        assert math.isclose(result["summary"][m["label"].replace(" ", "_")]["mean"], float(np.mean(values)), rel_tol=1e-12)
    assert all("std_ball_confidence" in g for g in result["games"]), "a descriptive metric is kept per game"
    counts = np.array(result["coverage"]["counts"])
    cells = result["coverage"]["cells_per_m"]
    assert (cells, counts.shape) == (4, (6 * 4, 9 * 4)), "the coverage the workers advertise for evaluations"
    per_game_in_view = sum(g["field_coverage"] * counts.size * g["length"] for g in result["games"])
    assert math.isclose(counts.sum(), per_game_in_view, rel_tol=1e-9)
    assert 0 < counts.max() <= 4 * 4000
    assert "| static-pattern | position_base | game | 4 |" in markdown_table([result]), "baselines play the game profile by default"


def test_baselines_refuse_presets_of_other_action_spaces(worker):
    w = worker(capacity=4)
    with pytest.raises(EvaluationError, match="action.kind"):
        evaluate(baseline_args(worker, [w.endpoint], env="pattern_base"))


def trained_run(tmp_path, worker, endpoint) -> "Path":  # noqa: F821
    """A run folder with an (untrained) PPO model of a short-episode position preset."""
    run = tmp_path / "position_base__fast__0"
    run.mkdir()
    venv = ZenohVecEnv(2, "position_base", seed=0, namespace=worker.namespace, connect=[endpoint], multicast=False, env_overrides=SHORT)
    try:
        PPO("MlpPolicy", venv, seed=0, n_steps=64, batch_size=64).save(run / "model.zip")
    finally:
        venv.close()
    (run / "run.json").write_text(json.dumps({"args": {"env": "position_base", "env_overrides": SHORT, "seed": 0, "profile": "thesis"}}))
    return run


def test_a_model_plays_the_games_deterministically_and_writes_its_result(worker, tmp_path, capsys):
    w = worker(capacity=8)
    run = trained_run(tmp_path, worker, w.endpoint)
    argv = ["eval", "--model", str(run), "--episodes", "3", "--seed", "5", "--namespace", worker.namespace, "--connect", w.endpoint, "--local-workers", "0"]
    assert cli.main(argv) == 0
    assert "| position_base__fast__0 | position_base | thesis | 3 |" in capsys.readouterr().out, "a model plays its run's profile"
    written = run / "eval" / "position_base__fast__0__position_base__thesis__seed5.json"
    first = json.loads(written.read_text())
    assert cli.main(argv) == 0
    second = json.loads(written.read_text())
    assert without_wall_time(first) == without_wall_time(second)
    assert first["policy"]["kind"] == "model" and first["policy"]["run"] == str(run)
    assert [g["length"] for g in first["games"]] == [120, 120, 120], "the run's own overrides apply"
    assert first["env_overrides"]["episode_steps"] == 120, "the file records the overrides its games were played with"
    assert sum(map(sum, first["coverage"]["counts"])) > 0


def test_sampled_actions_are_seeded_recorded_and_kept_apart_from_the_mean(worker, tmp_path, capsys):
    w = worker(capacity=8)
    run = trained_run(tmp_path, worker, w.endpoint)
    zenoh = ["--namespace", worker.namespace, "--connect", w.endpoint, "--local-workers", "0"]
    base = ["eval", "--model", str(run), "--episodes", "3", "--seed", "5", *zenoh]
    assert cli.main(base) == 0
    assert cli.main([*base, "--sampled", "--action-seed", "3"]) == 0
    assert "| position_base__fast__0 (sampled) | position_base |" in capsys.readouterr().out
    folder = run / "eval"
    mean = json.loads((folder / "position_base__fast__0__position_base__thesis__seed5.json").read_text())
    sampled_file = folder / "position_base__fast__0__position_base__thesis__seed5__sampled3.json"
    sampled = json.loads(sampled_file.read_text())
    assert (mean["policy"]["actions"], mean["policy"]["action_seed"]) == ("mean", None)
    assert (sampled["policy"]["actions"], sampled["policy"]["action_seed"]) == ("sampled", 3)
    assert sampled["games"] != mean["games"], "an untrained policy's samples are not its mean"
    assert cli.main([*base, "--sampled", "--action-seed", "3"]) == 0
    assert without_wall_time(json.loads(sampled_file.read_text())) == without_wall_time(sampled), "the same action seed repeats"
    assert cli.main([*base, "--sampled", "--action-seed", "4"]) == 0
    other = json.loads((folder / "position_base__fast__0__position_base__thesis__seed5__sampled4.json").read_text())
    assert other["games"] != sampled["games"]


def test_one_call_evaluates_a_model_by_its_mean_and_sampled(worker, tmp_path, capsys, caplog):
    w = worker(capacity=8)
    run = trained_run(tmp_path, worker, w.endpoint)
    short = tmp_path / "short.toml"
    short.write_text(SHORT)  # the baseline's games as short as the model's, so the two pair
    zenoh = ["--namespace", worker.namespace, "--connect", w.endpoint, "--local-workers", "0"]
    base = ["eval", "--model", str(run), "--episodes", "3", "--seed", "5", "--profile", "thesis", "--extra-overrides", str(short), *zenoh]
    both = [*base, "--baseline", "random", "--out", str(tmp_path / "eval"), "--actions", "mean,sampled", "--action-seed", "3"]

    assert cli.main([*both, "--paired"]) == 0

    out = capsys.readouterr().out
    for row in ("| position_base__fast__0 | position_base | thesis | 3 |", "| position_base__fast__0 (sampled) | position_base | thesis | 3 |", "| random |"):
        assert row in out, row
    for pair in ("position_base vs position_base (sampled)", "position_base vs random", "position_base (sampled) vs random"):
        assert f"### {pair}\n" in out, pair
    sampled_file, mean_file = sorted((run / "eval").glob("*__ov*.json"), key=lambda path: "__sampled" not in path.name)
    assert sampled_file.name.endswith("__sampled3.json") and "__sampled" not in mean_file.name
    mean, sampled = json.loads(mean_file.read_text()), json.loads(sampled_file.read_text())
    assert (mean["policy"]["actions"], sampled["policy"]["actions"], sampled["policy"]["action_seed"]) == ("mean", "sampled", 3)
    assert sampled["games"] != mean["games"]
    assert cli.main([*base, "--sampled", "--action-seed", "3"]) == 0
    assert json.loads(sampled_file.read_text())["games"] == sampled["games"], "the same games as a --sampled call"
    capsys.readouterr()
    assert cli.main([*base, "--actions", "sampled,mean", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert [r["policy"]["actions"] for r in listed] == ["sampled", "mean"], "the modes in the order given"
    assert listed[1]["games"] == mean["games"]

    for flags, problem in [
        (["--sampled", "--actions", "mean"], "--sampled is --actions sampled: give one of the two"),
        (["--actions", "mean", "--action-seed", "1"], "--action-seed 1 needs --sampled (or sampled in --actions)"),
        (["--actions", "mean,sampled", "--out", str(tmp_path / "one.json")], "names one file, but 2 evaluations were asked for"),
    ]:
        assert cli.main([*base, *flags]) == 2, flags
        assert problem in caplog.text, problem
    with pytest.raises(SystemExit):
        cli.main([*base, "--actions", "mean,greedy"])
    assert "'mean,greedy' has 'greedy': the action modes are 'mean' and 'sampled'" in capsys.readouterr().err


def test_env_overrides_play_other_games_recorded_apart(worker, tmp_path, caplog):
    w = worker(capacity=4)
    harder = tmp_path / "shutter.toml"
    harder.write_text("[detection]\nexposure_s = 0.05\n")
    zenoh = ["--namespace", worker.namespace, "--connect", w.endpoint, "--local-workers", "0"]
    base = ["eval", "--baseline", "random", "--episodes", "2", "--seed", "5", "--profile", "game", "--out", str(tmp_path), *zenoh]
    assert cli.main(base) == 0
    assert cli.main([*base, "--extra-overrides", str(harder)]) == 0
    plain = json.loads((tmp_path / "random__position_base__game__seed5.json").read_text())
    (other_file,) = tmp_path.glob("random__position_base__game__seed5__ov*.json")
    other = json.loads(other_file.read_text())
    assert (plain["eval_overrides"], other["eval_overrides"]) == (None, harder.read_text())
    assert other["env_overrides"]["detection"] == {"exposure_s": 0.05}
    assert other["summary"]["ball_confidence"]["mean"] < plain["summary"]["ball_confidence"]["mean"], "a 50 ms shutter blurs a whipping head"
    for text, problem in [
        ("[detection\n", "is not valid TOML"),
        ("[observation]\nparts = []\n", "sets [observation]"),
        ("metrics = 1\n", "sets [metrics]"),
        ("motion = 'x'\n", "motion must be a table"),
        ("[motion]\ngame_logs = ['x']\n", "sets motion.game_logs"),
    ]:
        harder.write_text(text)
        assert cli.main([*base, "--extra-overrides", str(harder)]) == 2
        assert problem in caplog.text and f"--extra-overrides {harder}" in caplog.text
    harder.write_bytes(b"\xff\xfe")
    assert cli.main([*base, "--extra-overrides", str(harder)]) == 2
    assert "is not UTF-8 text" in caplog.text
    assert cli.main([*base, "--action-seed", "3"]) == 2 and "--action-seed 3 needs --sampled" in caplog.text
    assert cli.main([*base, "--sampled", "--action-seed", str(2**64)]) == 2 and "from 0 to 2**64 - 1" in caplog.text


def test_paired_compares_what_was_evaluated_on_the_same_games(worker, tmp_path, capsys):
    w = worker(capacity=4)
    zenoh = ["--namespace", worker.namespace, "--connect", w.endpoint, "--local-workers", "0"]
    paired = tmp_path / "paired.json"
    argv = ["eval", "--baseline", "track-search", "--baseline", "random", "--episodes", "4", "--seed", "5", "--out", str(tmp_path), "--paired-out", str(paired)]
    assert cli.main([*argv, *zenoh]) == 0
    assert "### track-search vs random" in capsys.readouterr().out
    (comparison,) = json.loads(paired.read_text())["comparisons"]
    assert (comparison["a"], comparison["b"], comparison["games"], comparison["resamples"]) == ("track-search", "random", 4, 10_000)
    ball = comparison["metrics"][0]
    assert ball["metric"] == "ball_confidence" and ball["low"] <= ball["mean_difference"] <= ball["high"]


def write_game_log(directory, name: str = "game", duration_s: int = 420) -> "Path":  # noqa: F821
    """A Webots web log (``.x3d`` + ``.json``): a ball and four robots moving slowly over the
    field for ``duration_s`` seconds, one frame per second (field centre at the origin)."""
    robots = "".join(f'<Transform id="n{20 + i}" name="player {i}"/>' for i in range(4))
    x3d = f'<?xml version="1.0"?>\n<X3D><Scene><Transform id="n10" name="robocup soccer ball"/>{robots}</Scene></X3D>'
    frames = []
    for t in range(duration_s + 1):
        poses = [{"id": 10, "translation": f"{3 * math.sin(t / 30):.3f} {2 * math.cos(t / 40):.3f} 0.07"}]
        for i in range(4):
            x, y = -3.5 + 2.2 * i + 0.5 * math.sin(t / 20 + i), 2.5 * math.sin(t / 50 + i)
            poses.append({"id": 20 + i, "translation": f"{x:.3f} {y:.3f} 0.4", "rotation": f"0 0 1 {t / 25 + i:.3f}"})
        frames.append({"time": 1000 * t, "poses": poses})
    (directory / f"{name}.x3d").write_text(x3d)
    (directory / f"{name}.json").write_text(json.dumps({"basicTimeStep": 8, "frames": frames}))
    return directory / name


def test_recorded_games_load_only_where_the_worker_allows(worker, tmp_path):
    log = write_game_log(tmp_path)
    result = evaluate(EvalArgs(baseline="static-pattern", episodes=2, seed=1, game_logs=[log], local_workers=1))
    assert result["game_logs"] == [str(log)] and [g["length"] for g in result["games"]] == [4000, 4000]
    generated = evaluate(EvalArgs(baseline="static-pattern", episodes=2, seed=1, namespace=worker.namespace, connect=[worker().endpoint], local_workers=0))
    assert result["games"] != generated["games"], "the recorded game, not the generators, was played"
    with pytest.raises(EvaluationError, match="--game-log-dir"):
        evaluate(EvalArgs(baseline="static-pattern", episodes=1, game_logs=[log], namespace=worker.namespace, connect=worker.endpoints, local_workers=0))


def test_bad_input_is_named(tmp_path):
    with pytest.raises(EvaluationError, match="no trained model"):
        evaluate(EvalArgs(model=tmp_path / "nope", local_workers=0))
    with pytest.raises(EvaluationError, match="exactly one"):
        evaluate(EvalArgs())
    with pytest.raises(EvaluationError, match="missing"):
        evaluate(EvalArgs(baseline="random", game_logs=[tmp_path / "game"], local_workers=0))


def test_sampled_play_is_refused_for_a_policy_without_a_fixed_gaussian(tmp_path):
    import gymnasium as gym
    from stable_baselines3 import SAC

    from lookout.commands.algos import algo
    from lookout.commands.evaluate import check_samples_a_gaussian

    env = gym.make("Pendulum-v1")
    check_samples_a_gaussian(PPO("MlpPolicy", env, n_steps=64, batch_size=64), algo("ppo"), tmp_path / "ppo.zip")
    with pytest.raises(EvaluationError, match="cannot play sampled actions of a sac policy"):
        check_samples_a_gaussian(SAC("MlpPolicy", env, buffer_size=100), algo("sac"), tmp_path / "sac.zip")
    with pytest.raises(EvaluationError, match="no state-independent Gaussian"):
        check_samples_a_gaussian(PPO("MlpPolicy", env, n_steps=64, batch_size=64, use_sde=True), algo("ppo"), tmp_path / "sde.zip")


def test_a_baseline_plays_the_profile_the_workers_advertise_and_only_their_policies(worker):
    w = worker(capacity=4)
    result = evaluate(baseline_args(worker, [w.endpoint]))
    assert result["profile"] == "game", "no --profile: the workers' advertised default"
    assert evaluate(baseline_args(worker, [w.endpoint], profile="thesis"))["profile"] == "thesis"
    with pytest.raises(EvaluationError, match=r"no profile 'gaem'; they offer: thesis, game, reference"):
        evaluate(baseline_args(worker, [w.endpoint], profile="gaem"))
    with pytest.raises(EvaluationError, match=r"no worker offers the scripted policy 'spin'.*they offer: entropy, random, static-pattern, track-search"):
        evaluate(baseline_args(worker, [w.endpoint], name="spin"))


def test_a_model_evaluation_reports_its_progress(worker, tmp_path, capsys, monkeypatch):
    from lookout.commands import progress

    monkeypatch.setattr(progress, "EVERY_S", 0.0)  # a line at every step of this short run
    w = worker(capacity=8)
    run = trained_run(tmp_path, worker, w.endpoint)
    argv = ["eval", "--model", str(run), "--episodes", "2", "--namespace", worker.namespace, "--connect", w.endpoint, "--local-workers", "0"]
    assert cli.main(argv) == 0
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith(">> [eval]") and "env steps" in line]
    assert lines and lines[-1].endswith("2 of 2 games ended") and " / " in lines[0], lines[-3:]
