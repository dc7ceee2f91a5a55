"""``lookout report``: every figure from synthetic eval files and tensorboard events, the numbers
behind them, the links of ``report.md``, eval selection, bad inputs named and skipped, and (with
a real worker) the episode frames and GIF of a tiny trained run."""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from lookout.commands import cli
from lookout.commands.report import figures
from lookout.commands.report.command import FIGURE_FILES
from lookout.commands.configurations import configurations
from lookout.commands.report.data import combine_curves, read_learning_curve, summed_coverage
from lookout.commands.run_evals import Wanted, collect
from lookout_test_support import SOCCER_EVAL_METRICS

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
ROWS, COLS, CELLS_PER_M = 24, 36, 4


# --------------------------------------------------------------------------- fixture builders
def coverage_counts(hot_cells: list[tuple[int, int]], steps: int = 10) -> list[list[int]]:
    counts = np.zeros((ROWS, COLS), int)
    for row, col in hot_cells:
        counts[row, col] = steps
    return counts.tolist()


def eval_data(name: str, preset: str, *, kind: str = "model", ball: float = 0.7, robot: float = 0.6, seed: int = 0, profile: str = "default", run: str | None = None, hot_cells=((0, 0),)) -> dict:
    """An eval file in the ``lookout.eval/2`` shape; three games at ball/robot -+ 0.05."""
    games = [
        {
            "game": g, "episode_return": 100.0 + g, "length": 4000,
            "mean_ball_confidence": ball + offset, "std_ball_confidence": 0.2,
            "mean_robot_confidence": robot + offset, "std_robot_confidence": 0.1,
            "ball_visible_fraction": 0.3, "mean_visible_robots": 0.9, "field_coverage": 0.8,
            "ball_localised_fraction": 0.4, "robots_localised_fraction": 0.3,
        }
        for g, offset in enumerate((-0.05, 0.0, 0.05))
    ]
    policy = {"kind": kind, "name": name}
    if kind == "model":
        policy |= {"path": f"{run or 'runs/' + name}/model.zip", "run": run or f"runs/{name}"}
    spread = {"mean": 0.5, "std": 0.1}
    return {
        "format": "lookout.eval/2", "metrics": SOCCER_EVAL_METRICS, "policy": policy, "preset": preset, "profile": profile, "seed": seed,
        "episodes": len(games), "game_logs": [],
        "summary": {
            "ball_confidence": {"mean": ball, "std": 0.05}, "robot_confidence": {"mean": robot, "std": 0.05},
            "ball_visible_fraction": spread, "visible_robots": spread, "field_coverage": spread,
            "ball_localised": spread, "robots_localised": spread,
            "episode_return": {"mean": 101.0, "std": 1.0},
        },
        "games": games,
        "coverage": {"cells_per_m": CELLS_PER_M, "rows": ROWS, "cols": COLS, "counts": coverage_counts(list(hot_cells))},
        "wall_s": 1.0,
    }


def write_json(path: Path, data: dict, mtime_s: float | None = None) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    if mtime_s is not None:
        os.utime(path, (mtime_s, mtime_s))
    return path


def write_tb_curve(run_dir: Path, points: list[tuple[int, float]]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    writer = SummaryWriter(log_dir=str(run_dir / "tb" / "ppo_1"))
    for step, value in points:
        writer.add_scalar("rollout/ep_rew_mean", value, step)
    writer.close()


def write_run(runs_dir: Path, preset: str, seed: int, *, ball: float = 0.7, robot: float = 0.6, curve_offset: float = 0.0, evaluate: bool = True, net_arch=(64, 64), status: str = "done") -> Path:
    """A run folder like ``lookout train`` makes (no model), with tb events and one eval."""
    name = f"{preset}__fast__{seed}" + ("" if net_arch == (64, 64) else f"__net{net_arch[0]}")
    run_dir = runs_dir / name
    record = {
        "args": {"env": preset, "steps": 3000, "seed": seed, "preset": "fast", "profile": "default", "env_overrides": None},
        "ppo": {"name": "fast", "net_arch": list(net_arch)},
        "timing": {"rollout_s": 6.0, "update_s": 4.0, "rollout_fraction": 0.6},
        "status": status, "wall_s": 10.0, "num_timesteps": 3000, "env_steps_per_s": 300.0,
    }
    write_json(run_dir / "run.json", record)
    write_tb_curve(run_dir, [(1000, 10.0 + curve_offset), (2000, 20.0 + curve_offset), (3000, 30.0 + curve_offset)])
    if evaluate:
        write_json(run_dir / "eval" / "default_seed0.json", eval_data(name, preset, ball=ball, robot=robot, run=f"runs/{name}"))
    return run_dir


def write_baselines(folder: Path) -> list[Path]:
    return [
        write_json(folder / f"{name}.json", eval_data(name, "position_base", kind="baseline", ball=ball, robot=0.5, seed=1_000_000, hot_cells=((23, 35),)))
        for name, ball in (("entropy", 0.3), ("static-pattern", 0.5), ("random", 0.2))
    ]


def report(*argv: str | Path) -> int:
    return cli.main(["report", *map(str, argv)])


def assert_png(path: Path) -> None:
    assert path.read_bytes()[:8] == PNG_MAGIC, f"{path} is not a PNG"
    with Image.open(path) as image:
        image.verify()


def linked_files(markdown: str) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)


# --------------------------------------------------------------------------- the report folder
def test_report_draws_every_figure_and_links_it(tmp_path, capsys):
    runs = tmp_path / "runs"
    write_run(runs, "pattern_base", 0, ball=0.6, robot=0.5)
    write_run(runs, "pattern_base", 1, ball=0.8, robot=0.7, curve_offset=4.0)
    write_run(runs, "position_base", 0, ball=0.4, robot=0.4, status="running")
    write_baselines(tmp_path / "eval")
    out = tmp_path / "report"

    assert report(runs, tmp_path / "eval", "--out", out, "--no-episode") == 0

    assert ">> [report]" in capsys.readouterr().err
    text = (out / "report.md").read_text()
    links = linked_files(text)
    assert sorted(links) == sorted(["baseline_comparison.png", "classwise_confidence.png", "learning_curves.png", "coverage.png"])
    for link in links:
        assert_png(out / link)
    numbers = json.loads((out / "report.json").read_text())
    assert numbers["best_configuration"] == "pattern_base"
    pattern = next(c for c in numbers["configurations"] if c["label"] == "pattern_base")
    assert pattern["seeds"] == [0, 1]
    assert pattern["over_seeds"]["ball_confidence"]["mean"] == pytest.approx(0.7)
    assert pattern["over_seeds"]["ball_confidence"]["std"] == pytest.approx(0.1)
    assert [bars["label"] for bars in numbers["baseline_comparison"]] == ["learned: pattern_base", "entropy", "random", "static-pattern"]
    assert numbers["baseline_comparison"][1]["stds"][0] == pytest.approx(np.std([-0.05, 0.0, 0.05])), "ball confidence, the first headline metric"
    assert [p["label"] for p in numbers["coverage"]] == ["pattern_base", "position_base", "entropy", "random", "static-pattern"]
    assert numbers["coverage"][0]["steps_observed_total"] == 20
    assert "| pattern_base__fast__1 | pattern_base | fast | 1 | 3,000 | 10 | 6 / 4 | 60 % | 300 |" in text
    assert "| entropy | position_base | 1000000 | 3 | 0.300 ± 0.050 |" in text
    assert "| position_base__fast__0 (running) | position_base |" in text


def test_baselines_alone_give_the_comparison_and_coverage(tmp_path):
    out = tmp_path / "report"
    write_json(out / "learning_curves.png", {"left": "by an earlier report"})
    assert report(*write_baselines(tmp_path), "--out", out, "--no-episode") == 0
    text = (out / "report.md").read_text()
    assert sorted(linked_files(text)) == ["baseline_comparison.png", "coverage.png"]
    assert "no learned run with an eval" in text
    assert sorted(path.name for path in out.iterdir()) == ["baseline_comparison.png", "coverage.png", "report.json", "report.md"]


def test_runs_that_differ_in_network_size_are_two_configurations(tmp_path):
    write_run(tmp_path, "pattern_base", 0)
    write_run(tmp_path, "pattern_base", 1)
    write_run(tmp_path, "pattern_base", 0, net_arch=(255, 255))
    configs = configurations(collect([tmp_path]).runs)
    assert [(c.label, len(c.runs)) for c in configs] == [("pattern_base (net 64-64)", 2), ("pattern_base (net 255-255)", 1)]


def test_runs_with_another_reward_are_another_configuration_named_by_their_grid_config(tmp_path):
    for seed in (0, 1):
        thesis = write_run(tmp_path / "thesis_reward", "absolute_history", seed)
        thesis.rename(thesis.with_name(f"absolute_history__seed{seed}"))
        confidence = write_run(tmp_path / "confidence_reward", "absolute_history", seed)
        record = json.loads((confidence / "run.json").read_text())
        record["args"]["env_overrides"] = "[reward]\nball_confidence = 1.0\n"
        write_json(confidence / "run.json", record)
        confidence.rename(confidence.with_name(f"absolute_history_confidence__seed{seed}"))
    configs = configurations(collect([tmp_path / "thesis_reward", tmp_path / "confidence_reward"]).runs)
    assert [(c.label, len(c.runs)) for c in configs] == [
        ("absolute_history", 2),
        ("absolute_history_confidence", 2),
    ]
    assert configs[1].env_overrides == "[reward]\nball_confidence = 1.0"


def test_learning_curve_is_the_mean_over_seeds_with_a_min_max_band(tmp_path):
    first = write_run(tmp_path, "pattern_base", 0)
    second = write_run(tmp_path, "pattern_base", 1, curve_offset=4.0)
    curves = [read_learning_curve(first), read_learning_curve(second)]
    assert curves[0][0].tolist() == [1000, 2000, 3000]
    curve = combine_curves("pattern_base", curves)
    assert curve.timesteps.tolist() == [1000, 2000, 3000]
    assert curve.mean.tolist() == pytest.approx([12.0, 22.0, 32.0])
    assert curve.low.tolist() == pytest.approx([10.0, 20.0, 30.0])
    assert curve.high.tolist() == pytest.approx([14.0, 24.0, 34.0])


def test_coverage_sums_the_seeds_of_a_configuration(tmp_path):
    write_run(tmp_path, "pattern_base", 0)
    write_run(tmp_path, "pattern_base", 1)
    (config,) = configurations(collect([tmp_path]).runs)
    panel = summed_coverage(config.label, [run.eval for run in config.runs], [])
    assert panel.counts.shape == (ROWS, COLS) and panel.counts[0, 0] == 20 and panel.counts.sum() == 20


def test_episode_strip_and_gif_from_frames(tmp_path):
    frames = [np.full((30, 45, 3), 40 * i, np.uint8) for i in range(5)]
    assert_png(figures.episode_strip(frames[:3], [0.0, 1.0, 2.0], tmp_path / "strip.png", "test"))
    gif = figures.episode_gif(frames, 0.2, tmp_path / "episode.gif")
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames == len(frames)


# --------------------------------------------------------------------------- inputs
def test_bad_inputs_are_named_and_skipped(tmp_path, capsys):
    good = write_run(tmp_path / "runs", "pattern_base", 0)
    unevaluated = write_run(tmp_path / "runs", "position_base", 0, evaluate=False)
    other_format = write_json(tmp_path / "bench.json", {"format": "lookout.bench/1"})
    missing = tmp_path / "no_such_run"
    out = tmp_path / "report"

    assert report(good, unevaluated, other_format, missing, "--out", out, "--no-episode") == 0

    err = capsys.readouterr().err
    assert f"skipped {missing}: does not exist" in err
    assert f"`lookout eval --model {unevaluated}`" in err
    assert "not a lookout eval file: its format is 'lookout.bench/1'" in err
    text = (out / "report.md").read_text()
    assert "## Skipped inputs" in text and str(missing) in text and "pattern_base__fast__0" in text


def test_an_eval_file_of_the_wrong_shape_is_named(tmp_path):
    data = eval_data("entropy", "position_base", kind="baseline")
    del data["summary"]["robot_confidence"]
    data["games"][1].pop("mean_ball_confidence")
    inputs = collect([write_json(tmp_path / "entropy.json", data)])
    assert not inputs.baselines
    reason = inputs.skipped[0].reason
    assert "summary.robot_confidence is not {mean, std}" in reason and "a game without mean_ball_confidence" in reason


def test_nothing_to_report_is_an_error(tmp_path, capsys):
    assert report(tmp_path / "missing", "--out", tmp_path / "report", "--no-episode") == 1
    assert "nothing to report" in capsys.readouterr().err
    assert not (tmp_path / "report").exists()


def test_each_run_uses_the_matching_eval_else_the_newest(tmp_path):
    run_dir = write_run(tmp_path, "pattern_base", 0, evaluate=False)
    name, now_s = run_dir.name, time.time()
    write_json(run_dir / "eval" / "old.json", eval_data(name, "pattern_base", ball=0.1), now_s - 100)
    write_json(run_dir / "eval" / "new.json", eval_data(name, "pattern_base", ball=0.2), now_s - 50)
    write_json(run_dir / "eval" / "reference.json", eval_data(name, "pattern_base", ball=0.3, seed=1, profile="reference"), now_s - 200)

    assert collect([run_dir]).runs[0].eval.path.name == "new.json"
    assert collect([run_dir], Wanted(seed=1)).runs[0].eval.path.name == "reference.json"
    assert collect([run_dir], Wanted(profile="default", seed=0)).runs[0].eval.path.name == "new.json"
    unmatched = collect([run_dir], Wanted(seed=5))
    assert not unmatched.runs and "lookout eval --model" in unmatched.skipped[0].reason


def test_sampled_and_mean_evals_of_a_run_are_chosen_apart(tmp_path):
    run_dir = write_run(tmp_path, "pattern_base", 0, evaluate=False)
    name, now_s = run_dir.name, time.time()
    sampled = eval_data(name, "pattern_base", ball=0.9)
    sampled["policy"] |= {"actions": "sampled", "action_seed": 0}
    write_json(run_dir / "eval" / "mean.json", eval_data(name, "pattern_base", ball=0.2), now_s - 100)
    write_json(run_dir / "eval" / "sampled.json", sampled, now_s - 50)

    assert collect([run_dir]).runs[0].eval.path.name == "mean.json", "the mean unless told, even when a sampled eval is newer"
    assert collect([run_dir], Wanted(actions="sampled")).runs[0].eval.path.name == "sampled.json"
    (run_dir / "eval" / "mean.json").unlink()
    only_sampled = collect([run_dir])
    assert not only_sampled.runs and "(it has sampled evals: pass --sampled)" in only_sampled.skipped[0].reason
    (run_dir / "eval" / "sampled.json").unlink()
    write_json(run_dir / "eval" / "mean.json", eval_data(name, "pattern_base", ball=0.2))
    unmatched = collect([run_dir], Wanted(actions="sampled"))
    reason = unmatched.skipped[0].reason
    assert not unmatched.runs and "(it has mean evals: leave out --sampled)" in reason
    assert reason.endswith(f"`lookout eval --model {run_dir} --sampled`")


def sampled_eval(name: str, preset: str, **kw) -> dict:
    """A model eval of sampled actions (action seed 0)."""
    data = eval_data(name, preset, **kw)
    data["policy"] |= {"actions": "sampled", "action_seed": 0}
    return data


def write_both_modes(tmp_path: Path) -> tuple[list[Path], Path]:
    """Two seeds of pattern_base evaluated by their mean and sampled, a position_base run with its
    mean eval only, and two baselines on the same games (eval seed 0)."""
    runs = tmp_path / "runs"
    for seed, (mean_ball, sampled_ball) in enumerate(((0.50, 0.80), (0.52, 0.82))):
        run_dir = write_run(runs, "pattern_base", seed, ball=mean_ball)
        write_json(run_dir / "eval" / "sampled.json", sampled_eval(run_dir.name, "pattern_base", ball=sampled_ball, run=f"runs/{run_dir.name}"))
    mean_only = write_run(runs, "position_base", 0, ball=0.4)
    for name, ball in (("entropy", 0.3), ("random", 0.2)):
        write_json(tmp_path / "eval" / f"{name}.json", eval_data(name, "position_base", kind="baseline", ball=ball, robot=0.5))
    return [runs, tmp_path / "eval"], mean_only


def test_one_report_compares_both_action_modes_with_every_baseline(tmp_path, capsys):
    inputs, mean_only = write_both_modes(tmp_path)
    out = tmp_path / "report"

    assert report(*inputs, "--actions", "mean,sampled", "--out", out, "--no-episode", "--resamples", "200") == 0

    text = (out / "report.md").read_text()
    assert "evaluated both by their action mean (deterministic) and by actions sampled" in text
    mean_part, sampled_part = text.split("### Action mean: each configuration vs each baseline")[1].split("### Sampled actions: each configuration vs each baseline")
    sampled_part, other_part = sampled_part.split("### Other pairs")
    for part, label in ((mean_part, "pattern_base"), (sampled_part, "pattern_base (sampled)")):
        for baseline in ("entropy", "random"):
            assert f"#### {label} vs {baseline}\n" in part and f"| {label} vs {baseline} |" in part, (label, baseline)
    assert "| position_base vs entropy |" in mean_part and "position_base (sampled)" not in text, "a run without a sampled eval has no sampled side"
    assert "| pattern_base (sampled) vs entropy | +0.510 [" in sampled_part, "sampled ball 0.81 vs entropy's 0.30, over both seeds"
    assert "| pattern_base vs entropy | +0.210 [" in mean_part
    assert "#### pattern_base vs pattern_base (sampled)" in other_part and "#### entropy vs random" in other_part
    assert "| pattern_base__fast__0 (sampled) | pattern_base | 0 | 3 | 0.800 ± 0.050 |" in text
    assert "| pattern_base__fast__0 | pattern_base | 0 | 3 | 0.500 ± 0.050 |" in text
    skipped = text.split("## Skipped inputs")[1]
    assert f"`{mean_only}`: no eval with sampled actions: make one with `lookout eval --model {mean_only} --sampled`" in skipped
    assert "leave out --sampled" not in skipped, "the report uses its mean evals: no hint to drop a flag"
    numbers = json.loads((out / "report.json").read_text())
    assert numbers["eval_filter"]["actions"] == "mean" and numbers["eval_filter"]["other_actions"] == ["sampled"]
    (sampled,) = numbers["other_actions"]
    assert sampled["actions"] == "sampled" and sampled["configurations"] == ["pattern_base (sampled)"]
    assert [row["policy"] for row in sampled["runs"]] == ["pattern_base__fast__0 (sampled)", "pattern_base__fast__1 (sampled)"]
    pairs = {(c["a"], c["b"]) for c in numbers["paired"]}
    assert {("pattern_base", "entropy"), ("pattern_base (sampled)", "entropy"), ("pattern_base (sampled)", "random")} <= pairs
    assert not numbers["paired_refused"]


def test_a_one_mode_report_stays_as_it_was(tmp_path):
    inputs, _ = write_both_modes(tmp_path)
    for flags in (["--sampled"], ["--actions", "sampled"]):
        out = tmp_path / f"report{len(flags)}"
        assert report(*inputs, *flags, "--out", out, "--no-episode", "--resamples", "200") == 0
        text = (out / "report.md").read_text()
        assert "The learned policies play actions sampled from their policy (`lookout eval --sampled`)" in text
        assert "### pattern_base vs entropy" in text and "(sampled)" not in text.split("## Skipped inputs")[0]
        assert "Sampled actions: each configuration" not in text
        numbers = json.loads((out / "report.json").read_text())
        assert numbers["other_actions"] == [] and numbers["eval_filter"]["actions"] == "sampled"
        assert numbers["runs"][0]["eval"]["ball_confidence"]["mean"] == pytest.approx(0.8)


def test_contradicting_or_unknown_action_modes_are_refused(tmp_path, capsys):
    inputs, _ = write_both_modes(tmp_path)
    assert report(*inputs, "--sampled", "--actions", "mean", "--out", tmp_path / "r", "--no-episode") == 1
    assert "--sampled is --actions sampled: give one of the two" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    for bad, problem in (("greedy", "has 'greedy': the action modes are 'mean' and 'sampled'"), ("mean,mean", "names a mode twice")):
        with pytest.raises(SystemExit):
            report(*inputs, "--actions", bad, "--out", tmp_path / "r", "--no-episode")
        assert problem in capsys.readouterr().err


def test_evals_on_other_games_are_neither_a_runs_nor_a_baseline(tmp_path):
    run_dir = write_run(tmp_path / "runs", "pattern_base", 0, evaluate=False)
    harder = eval_data(run_dir.name, "pattern_base", ball=0.1) | {"eval_overrides": "[detection]\nexposure_s = 0.05\n"}
    write_json(run_dir / "eval" / "harder.json", harder)
    write_json(tmp_path / "eval" / "random.json", eval_data("random", "position_base", kind="baseline"))
    write_json(tmp_path / "eval" / "random_harder.json", eval_data("random", "position_base", kind="baseline") | {"eval_overrides": "x = 1\n"})
    write_json(tmp_path / "eval" / "random_reference.json", eval_data("random", "position_base", kind="baseline", profile="reference"))
    inputs = collect([tmp_path], Wanted(profile="default"))
    assert [e.path.name for e in inputs.baselines] == ["random.json"]
    reasons = {Path(s.input).name: s.reason for s in inputs.skipped}
    assert "--extra-overrides" in reasons["random_harder.json"] and "profile default" in reasons["random_reference.json"]
    assert not inputs.runs and "(its other evals were played with --extra-overrides: other games)" in reasons[run_dir.name]


def test_a_damaged_action_mode_is_named(tmp_path):
    data = eval_data("run", "pattern_base")
    data["policy"] |= {"actions": "greedy", "action_seed": "seven"}
    inputs = collect([write_json(tmp_path / "bad.json", data)])
    reason = inputs.skipped[0].reason
    assert "policy.actions is 'greedy'" in reason and "policy.action_seed is 'seven'" in reason


def test_an_eval_file_finds_its_run_folder(tmp_path, monkeypatch):
    run_dir = write_run(tmp_path / "runs", "pattern_base", 0, evaluate=False)
    eval_file = write_json(tmp_path / "out" / "eval" / "pattern.json", eval_data(run_dir.name, "pattern_base", run=f"runs/{run_dir.name}"))
    monkeypatch.chdir(tmp_path / "out")
    (run,) = collect([eval_file]).runs
    assert run.path == run_dir.resolve() and run.record["args"]["seed"] == 0 and run.eval.path == eval_file.resolve()


def test_a_model_eval_without_its_run_still_counts(tmp_path):
    eval_file = write_json(tmp_path / "pattern.json", eval_data("gone__fast__0", "pattern_base", run="runs/gone__fast__0"))
    (run,) = collect([eval_file]).runs
    assert run.name == "gone__fast__0" and run.record == {} and run.preset == "pattern_base"


# --------------------------------------------------------------------------- with a real worker
@pytest.mark.worker
def test_report_of_a_tiny_trained_and_evaluated_run_has_every_figure(worker, tmp_path):
    from lookout.commands.train import TrainArgs, train

    w = worker(capacity=8)
    zenoh = ["--namespace", worker.namespace, "--connect", w.endpoint]
    run_dir = train(
        TrainArgs(
            env="pattern_base", steps=4096, envs=8, preset="fast", namespace=worker.namespace, connect=[w.endpoint],
            local_workers=0, runs_dir=tmp_path / "runs", run_name="tiny", progress=False, env_overrides="episode_steps = 100",
        )
    )
    assert cli.main(["eval", "--model", str(run_dir), "--episodes", "2", "--seed", "7", *zenoh]) == 0
    baselines = [flag for name in ("entropy", "static-pattern", "random") for flag in ("--baseline", name)]
    assert cli.main(["eval", *baselines, "--episodes", "2", "--seed", "7", "--out", str(tmp_path / "eval"), *zenoh]) == 0
    out = tmp_path / "report"

    assert report(run_dir, tmp_path / "eval", "--out", out, "--episode-s", "3", *zenoh) == 0

    links = linked_files((out / "report.md").read_text())
    assert sorted(links) == sorted(FIGURE_FILES.values())
    for link in [link for link in links if link.endswith(".png")]:
        assert_png(out / link)
    numbers = json.loads((out / "report.json").read_text())
    assert [b["label"] for b in numbers["baseline_comparison"]] == ["learned: pattern_base", "entropy", "random", "static-pattern"]
    assert numbers["runs"][0]["eval"]["eval_seed"] == 7 and numbers["runs"][0]["eval"]["episodes"] == 2
    assert all(panel["steps_observed_total"] > 0 for panel in numbers["coverage"])
    episode = numbers["episode"]
    assert episode["steps"] == 30 and episode["dt_s"] == pytest.approx(0.1) and episode["env_seed"] == 7
    assert episode["strip_times_s"] == pytest.approx([0.0, 0.6, 1.2, 1.8, 2.4, 3.0])
    with Image.open(out / "episode.gif") as gif:
        assert gif.n_frames == episode["gif_frames"] == 16
