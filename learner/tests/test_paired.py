"""Paired statistics (``lookout.commands.paired``) on synthetic eval files whose answer is known:
a constant per-game difference, one side higher on every game, identical policies, seeds that
widen the interval exactly as the hierarchical bootstrap says, refusals of different games,
reproducibility with the seed, the interval's coverage on normal data, and the "A vs B" output
of ``lookout report`` and ``lookout eval --paired``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from lookout.commands import cli
from lookout.commands import evaluate as evaluate_module
from lookout.commands.eval_file import EVAL_FORMAT
from lookout.commands.evaluate import EvalCommandArgs, evaluate_all, summarise
from lookout.commands.metrics import Metric
from lookout.commands.paired import NO_DIFFERENCE, PairingError, Side, compare, compare_all, markdown_comparison, signed

ROWS, COLS = 24, 36
#: The compared metrics of these eval files (the soccer workers', then what evaluations add), and two descriptive ones.
COMPARED = [
    Metric("mean_ball_confidence", "ball confidence", "1", "Higher", True),
    Metric("mean_robot_confidence", "robot confidence", "1", "Higher", True),
    Metric("ball_localised_fraction", "ball localised", "1", "Higher", True),
    Metric("robots_localised_fraction", "robots localised", "1", "Higher", True),
    Metric("ball_visible_fraction", "ball visible fraction", "1", "Higher", False),
    Metric("mean_visible_robots", "visible robots", "robots", "Higher", False),
    Metric("field_coverage", "field coverage", "1", "Higher", False),
    Metric("episode_return", "episode return", "1", "Higher", False),
]
METRICS = [*COMPARED, Metric("std_ball_confidence", "ball confidence spread", "1", "Neither", False)]
OFFSETS = (0.0, 0.1, -0.05, 0.2, 0.05, -0.1, 0.15, 0.0)


def eval_doc(name: str, values: list[float] | np.ndarray, *, kind: str = "baseline", seed: int = 1_000_000, profile: str = "game", preset: str = "position_base", lengths: list[int] | None = None, indices: list[int] | None = None, overrides: dict | None = None, run: str | None = None) -> dict:
    """An eval document in the ``lookout.eval/2`` shape whose every compared metric of game ``j`` is
    ``values[j]`` (plus a fixed offset per metric, the same for every policy)."""
    indices = list(range(len(values))) if indices is None else indices
    lengths = [4000] * len(values) if lengths is None else lengths
    games = []
    for j, value in zip(indices, values, strict=True):
        game = {"game": j, "length": lengths[len(games)], "std_ball_confidence": 0.1}
        game |= {m.name: float(value) + offset for m, offset in zip(COMPARED, OFFSETS, strict=True)}
        games.append(game)
    policy = {"kind": kind, "name": name} | ({"path": f"{run}/model.zip", "run": run} if kind == "model" else {})
    return {
        "format": EVAL_FORMAT, "metrics": [m.as_record() for m in METRICS], "policy": policy, "preset": preset, "profile": profile, "seed": seed,
        "episodes": len(games), "game_logs": [], "env_overrides": {"metrics": {"coverage_cells_per_m": 4}} if overrides is None else overrides,
        "summary": summarise(games, METRICS), "games": games,
        "coverage": {"cells_per_m": 4, "rows": ROWS, "cols": COLS, "counts": np.zeros((ROWS, COLS), int).tolist()},
        "wall_s": 1.0,
    }


def side(label: str, *value_lists, **kw) -> Side:
    return Side(label, [eval_doc(label, values, **kw) for values in value_lists])


BASE = np.linspace(0.2, 0.6, 10) + np.array([0.03, -0.02, 0.05, 0.0, -0.04, 0.02, 0.01, -0.03, 0.04, -0.01])


# --------------------------------------------------------------------------- known answers
def test_a_constant_per_game_difference_gives_a_zero_width_interval_at_that_value():
    comparison = compare(side("A", BASE + 0.125), side("B", BASE))
    assert [row.metric for row in comparison.metrics] == [m.key for m in COMPARED], "the compared metrics, by key"
    assert comparison.headline == ["ball_confidence", "robot_confidence", "ball_localised", "robots_localised"]
    for row in comparison.metrics:
        assert row.mean_difference == pytest.approx(0.125, abs=1e-12)
        assert row.low == pytest.approx(0.125, abs=1e-12) and row.high == pytest.approx(0.125, abs=1e-12)
        assert row.verdict == "A higher"
    assert (comparison.games, comparison.seeds_a, comparison.seeds_b, comparison.resamples) == (10, 1, 1, 10_000)


def test_a_side_higher_on_every_game_is_named_higher():
    rng = np.random.default_rng(3)
    better = BASE + rng.uniform(0.01, 0.2, BASE.size)
    forward = compare(side("learned", better), side("entropy", BASE))
    assert {row.verdict for row in forward.metrics} == {"learned higher"}
    assert all(row.low > 0 for row in forward.metrics)
    backward = compare(side("entropy", BASE), side("learned", better))
    assert {row.verdict for row in backward.metrics} == {"learned higher"}
    assert all(row.high < 0 for row in backward.metrics)
    text = markdown_comparison(forward)
    assert "### learned vs entropy" in text and "| ball confidence |" in text
    assert "learned higher: ball confidence, robot confidence, ball localised" in text


def test_identical_policies_show_no_difference():
    comparison = compare(side("A", BASE, BASE), side("B", BASE))
    for row in comparison.metrics:
        assert (row.mean_difference, row.low, row.high, row.verdict) == (0.0, 0.0, 0.0, NO_DIFFERENCE)
    assert "no difference shown: ball confidence" in markdown_comparison(comparison)


def test_noise_around_no_difference_is_no_difference_shown():
    noise = np.random.default_rng(5).normal(0, 0.05, BASE.size)
    comparison = compare(side("A", BASE + noise - noise.mean()), side("B", BASE))
    row = comparison.metrics[0]
    assert row.low < 0 < row.high and row.verdict == NO_DIFFERENCE


def test_an_interval_just_clear_of_zero_does_not_print_as_zero():
    assert (signed(0.0), signed(0.00012), signed(-0.0003), signed(0.0123)) == ("+0.000", "+1.2e-04", "-3.0e-04", "+0.012")


def test_training_seeds_are_resampled_too():
    """A's two seeds sit 0.1 either side of a constant game difference of 0.3: a resample draws
    seeds {0, 0}, {0, 1} or {1, 1} (1/4, 1/2, 1/4), so the statistic is 0.2, 0.3 or 0.4 and the
    95 % interval is [0.2, 0.4]; games alone would give [0.3, 0.3]."""
    comparison = compare(side("A", BASE + 0.4, BASE + 0.2), side("B", BASE))
    row = comparison.metrics[0]
    assert comparison.seeds_a == 2 and row.mean_difference == pytest.approx(0.3)
    assert row.low == pytest.approx(0.2) and row.high == pytest.approx(0.4)


def test_the_bootstrap_is_reproducible_with_its_seed():
    rng = np.random.default_rng(11)
    a, b = side("A", BASE + rng.normal(0.02, 0.05, BASE.size)), side("B", BASE)
    first, again = compare(a, b, bootstrap_seed=7), compare(a, b, bootstrap_seed=7)
    other = compare(a, b, bootstrap_seed=8)
    assert first == again
    assert first.metrics[0].low != other.metrics[0].low
    assert first.metrics[0].mean_difference == other.metrics[0].mean_difference


def test_the_interval_covers_the_true_difference_about_95_percent_of_the_time():
    """200 seeded draws of 20 games, per-game difference normal with mean 0.05 and std 0.1."""
    rng = np.random.default_rng(2024)
    true_difference, draws, covered = 0.05, 200, 0
    for k in range(draws):
        b_values = rng.normal(0.5, 0.2, 20)
        a_values = b_values + rng.normal(true_difference, 0.1, 20)
        row = compare(side("A", a_values), side("B", b_values), resamples=2000, bootstrap_seed=k).metrics[0]
        covered += row.low <= true_difference <= row.high
    assert 0.89 <= covered / draws <= 0.99, f"coverage {covered / draws:.3f}"


# --------------------------------------------------------------------------- refusals
@pytest.mark.parametrize(
    ("change", "named"),
    [
        ({"seed": 7}, "game seed 1000000 vs 7"),
        ({"profile": "thesis"}, "profile 'game' vs 'thesis'"),
        ({"indices": [0, 1, 2, 3, 4, 5, 6, 7, 8, 11]}, "game indices 9 vs 11 at position 9"),
        ({"overrides": {"motion": {"ball_speed_m_per_s": 2.0}}}, "game-shaping env overrides"),
    ],
)
def test_evaluations_on_other_games_are_refused_naming_what_differs(change, named):
    with pytest.raises(PairingError, match="not evaluated on the same games") as refused:
        compare(side("A", BASE), side("B", BASE, **change))
    assert named in str(refused.value) and "cannot pair A with B" in str(refused.value)


def test_game_lengths_decide_only_for_files_without_their_overrides():
    """A policy may end a game before its time limit (a pole falls): with the overrides recorded,
    other lengths are the same games; without them, lengths are all that says the time limit."""
    early = side("B", BASE, lengths=[4000] * 9 + [120])
    assert compare(side("A", BASE), early).games == 10
    old = [Side(s.label, [{k: v for k, v in s.evals[0].items() if k != "env_overrides"}]) for s in (side("A", BASE), early)]
    with pytest.raises(PairingError, match=r"game lengths \(steps\) 4000 vs 120 at position 9"):
        compare(*old)


def test_another_episode_count_is_refused():
    with pytest.raises(PairingError, match=r"episode count 10 vs 9"):
        compare(side("A", BASE), side("B", BASE[:9]))


def test_game_logs_must_be_the_same():
    other = side("B", BASE)
    other.evals[0]["game_logs"] = ["logs/game1"]
    with pytest.raises(PairingError, match=r"game logs \[\] vs \['logs/game1'\]"):
        compare(side("A", BASE), other)


def test_extra_overrides_are_other_games_even_against_an_old_file():
    old = side("A", BASE)
    del old.evals[0]["env_overrides"]
    harder = side("B", BASE)
    harder.evals[0]["eval_overrides"] = "[detection]\nexposure_s = 0.05\n"
    with pytest.raises(PairingError, match=r"extra overrides \(--extra-overrides\) None vs"):
        compare(old, harder)


def test_the_runs_of_one_side_must_share_their_games_too():
    mixed = Side("A", [eval_doc("A", BASE), eval_doc("A", BASE, seed=3)])
    with pytest.raises(PairingError, match="game seed 1000000 vs 3"):
        compare(mixed, side("B", BASE))


def test_presets_reward_overrides_and_old_files_without_overrides_still_pair():
    learned = side("learned", BASE + 0.1, preset="pattern_base", overrides={"reward": {"ball_visible": 2.0}, "metrics": {"coverage_cells_per_m": 4}})
    old = Side("old", [{k: v for k, v in eval_doc("old", BASE).items() if k != "env_overrides"}])
    assert compare(learned, side("entropy", BASE)).metrics[0].verdict == "learned higher"
    assert compare(learned, old).metrics[0].verdict == "learned higher"


def test_a_metric_some_game_lacks_is_left_out_and_said_so():
    old = side("B", BASE)
    for game in old.evals[0]["games"]:
        del game["field_coverage"]
    comparison = compare(side("A", BASE), old)
    assert "field_coverage" not in [row.metric for row in comparison.metrics] and comparison.not_compared == ["field coverage"]
    assert "Not compared (not named by every eval, or a game without the field): field coverage." in markdown_comparison(comparison)


def test_only_the_metrics_both_sides_name_are_compared_and_a_file_naming_none_is_refused():
    other = side("B", BASE)
    other.evals[0]["metrics"] = [m.as_record() for m in COMPARED[:2]]
    comparison = compare(side("A", BASE), other)
    assert [row.metric for row in comparison.metrics] == ["ball_confidence", "robot_confidence"]
    assert "ball localised" in comparison.not_compared
    del other.evals[0]["metrics"]
    with pytest.raises(PairingError, match="names no metrics"):
        compare(side("A", BASE), other)


def test_compare_all_pairs_every_two_sides_and_lists_the_refused():
    sides = [side("A", BASE + 0.1), side("B", BASE), side("C", BASE, seed=5)]
    comparisons, refused = compare_all(sides, resamples=100)
    assert [(c.a, c.b) for c in comparisons] == [("A", "B")]
    assert len(refused) == 2 and all("game seed" in reason for reason in refused)


# --------------------------------------------------------------------------- the commands
def write_json(path: Path, data: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


def write_run(runs: Path, seed: int, values: np.ndarray) -> Path:
    name = f"pattern_base__fast__{seed}"
    run_dir = runs / name
    record = {"args": {"env": "pattern_base", "seed": seed, "preset": "fast", "profile": "game"}, "ppo": {"name": "fast", "net_arch": [64, 64]}}
    write_json(run_dir / "run.json", record)
    write_json(run_dir / "eval" / "game.json", eval_doc(name, values, kind="model", preset="pattern_base", run=str(run_dir)))
    return run_dir


def test_the_report_has_a_table_per_pair_and_names_the_refused(tmp_path):
    runs = tmp_path / "runs"
    write_run(runs, 0, BASE + 0.2)
    write_run(runs, 1, BASE + 0.3)
    write_json(tmp_path / "eval" / "entropy.json", eval_doc("entropy", BASE))
    write_json(tmp_path / "eval" / "random.json", eval_doc("random", BASE))
    write_json(tmp_path / "eval" / "static.json", eval_doc("static-pattern", BASE, seed=7))
    out = tmp_path / "report"

    assert cli.main(["report", str(runs), str(tmp_path / "eval"), "--out", str(out), "--no-episode", "--resamples", "500"]) == 0

    text = (out / "report.md").read_text()
    assert "## Paired comparisons (A vs B)" in text
    assert "### pattern_base vs entropy" in text and "### entropy vs random" in text
    assert "2 seeds" in text and "pattern_base higher: ball confidence" in text
    assert "| ball confidence | 0.655 | 0.405 | +0.250 | [+0.200, +0.300] | pattern_base higher |" in text
    assert "no difference shown: ball confidence" in text
    assert "cannot pair pattern_base with static-pattern" in text and "game seed 1000000 vs 7" in text
    numbers = json.loads((out / "report.json").read_text())
    first = numbers["paired"][0]
    assert (first["a"], first["b"], first["seeds_a"], first["resamples"]) == ("pattern_base", "entropy", 2, 500)
    assert first["metrics"][0]["verdict"] == "pattern_base higher"
    assert len(numbers["paired_refused"]) == 3


def fake_results(tmp_path: Path, values: dict[str, np.ndarray], seed_of: dict[str, int] | None = None):
    """``evaluate`` for ``evaluate_all``: the synthetic eval of each policy by name."""
    seed_of = seed_of or {}

    def fake(eval_args):
        if eval_args.model is not None:
            run = str(eval_args.model)
            return eval_doc(Path(run).name, values[Path(run).name], kind="model", preset="pattern_base", run=run)
        return eval_doc(eval_args.baseline, values[eval_args.baseline], seed=seed_of.get(eval_args.baseline, 1_000_000))

    return fake


def test_eval_paired_prints_and_writes_every_pair(tmp_path, monkeypatch, capsys):
    runs = tmp_path / "runs"
    run0, run1 = write_run(runs, 0, BASE), write_run(runs, 1, BASE)
    values = {run0.name: BASE + 0.2, run1.name: BASE + 0.3, "entropy": BASE, "random": BASE - 0.1}
    monkeypatch.setattr(evaluate_module, "evaluate", fake_results(tmp_path, values))
    paired_file = tmp_path / "paired.json"
    args = EvalCommandArgs(model=[run0, run1], baseline=["entropy", "random"], out=tmp_path / "eval", paired_out=paired_file, resamples=300)

    assert evaluate_all(args, [("model", run0), ("model", run1), ("baseline", "entropy"), ("baseline", "random")], "ns", []) == 0

    printed = capsys.readouterr().out
    assert "| entropy | position_base | game | 10 |" in printed and "## Paired comparisons" in printed
    assert "### pattern_base vs entropy" in printed and "### pattern_base vs random" in printed and "### entropy vs random" in printed
    document = json.loads(paired_file.read_text())
    assert document["format"] == "lookout.paired/1" and document["refused"] == []
    assert [(c["a"], c["b"], c["seeds_a"]) for c in document["comparisons"]] == [("pattern_base", "entropy", 2), ("pattern_base", "random", 2), ("entropy", "random", 1)]
    assert document["comparisons"][2]["metrics"][0]["verdict"] == "entropy higher"


def test_eval_paired_refuses_other_games_with_exit_code_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(evaluate_module, "evaluate", fake_results(tmp_path, {"entropy": BASE, "random": BASE}, {"random": 3}))
    args = EvalCommandArgs(baseline=["entropy", "random"], out=tmp_path / "eval", paired=True, json=True, resamples=100)

    assert evaluate_all(args, [("baseline", "entropy"), ("baseline", "random")], "ns", []) == 2

    printed = json.loads(capsys.readouterr().out)
    assert [r["policy"]["name"] for r in printed["results"]] == ["entropy", "random"]
    assert printed["paired"]["comparisons"] == [] and "game seed 1000000 vs 3" in printed["paired"]["refused"][0]


def test_eval_paired_flags_parse():
    from lookout.commands.cli import parser
    from lookout.commands.options import arguments

    parsed = parser().parse_args(["eval", "--baseline", "entropy", "--paired", "--paired-out", "p.json", "--resamples", "500", "--bootstrap-seed", "3"])
    args = arguments(EvalCommandArgs, parsed)
    assert (args.paired, args.paired_out, args.resamples, args.bootstrap_seed) == (True, Path("p.json"), 500, 3)
