"""``lookout results``: a page's generated blocks made from synthetic records (report.json, eval
files) with the numbers the page prints; ``--check`` failing on a hand-edited number and naming
the block; a missing record or a bad marker named; a real ``lookout report --actions
mean,sampled`` read as it writes it; and ``docs/results.md`` as committed matching its records."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from lookout.commands import cli
from lookout.commands.paired import Side, compare, signed
from lookout.commands.results.page import PageError, blocks
from lookout_test_support import REPO_ROOT, SOCCER_EVAL_METRICS
from test_report import eval_data, write_both_modes, write_json

METRICS = ("ball_confidence", "robot_confidence", "ball_localised", "robots_localised")
BASELINES = ("track-search", "random")


# --------------------------------------------------------------------------- synthetic records
def comparison(a: str, b: str, rows: dict[str, tuple[float, float, float]], seeds_a: int = 3) -> dict:
    """A ``paired`` entry: ``rows[metric] = (mean difference, low, high)``."""
    metrics = [
        {"metric": m, "mean_a": 0.5 + d, "mean_b": 0.5, "mean_difference": d, "low": low, "high": high, "verdict": "?"}
        for m, (d, low, high) in rows.items()
    ]
    return {"a": a, "b": b, "seeds_a": seeds_a, "seeds_b": 1, "games": 20, "resamples": 10000, "bootstrap_seed": 0, "confidence": 0.95, "metrics": metrics, "not_compared": []}


def same(d: float, low: float, high: float) -> dict[str, tuple[float, float, float]]:
    return {m: (d, low, high) for m in METRICS}


def level(mean: float, std: float = 0.01) -> dict:
    return {"mean": mean, "std": std}


PROVENANCE = {
    "code": {"commit": "0123456789abcdef0123456789abcdef01234567", "dirty": False, "diff_sha256": None},
    "command": "lookout experiment recipe --torch-threads 1",
    "machine": {"cpu_model": "AMD EPYC 7B13", "torch_capability": "AVX2", "torch_threads": 1, "env": {"ATEN_CPU_CAPABILITY": "avx2"}},
    "versions": {"lookout": "0.1.0", "torch": "2.16.0", "stable_baselines3": "2.4.0"},
}


def report_record(*, modes=("mean", "sampled"), provenance: bool = True) -> dict:
    """A two-mode ``report.json`` (``lookout report --actions mean,sampled``) of the recipe, 3
    seeds, and the two baselines; the numbers are chosen to test rounding and bold."""
    sampled = modes == ("mean", "sampled")
    label = "recipe"
    paired = [
        comparison(label, "track-search", {"ball_confidence": (-0.0014, -0.0221, 0.0174), "robot_confidence": (0.1104, 0.0771, 0.1425),
                                           "ball_localised": (0.00004, 0.00002, 0.0009), "robots_localised": (0.2345, 0.2104, 0.2596)}),
        comparison(label, "random", same(0.0144, -0.0186, 0.0461)),
        comparison("track-search", "random", same(-0.155, -0.173, -0.138), seeds_a=1),
    ]
    if sampled:
        paired += [comparison(f"{label} (sampled)", b, same(d, d - 0.02, d + 0.02)) for b, d in (("track-search", 0.0424), ("random", 0.1966))]
    runs = [f"recipe__seed{s}" for s in range(3)]
    return {
        "format": "lookout.report/1",
        "metrics": [m for m in SOCCER_EVAL_METRICS if m["better"] != "Neither"],
        "eval_filter": {"seed": None, "profile": "game", "actions": modes[0], "other_actions": list(modes[1:])},
        "best_configuration": label,
        "configurations": [{"label": label, "runs": runs, "seeds": [0, 1, 2], "over_seeds": {m: level(0.8, 0.0052) for m in METRICS}}],
        "baselines": [{"policy": b, "kind": "baseline", "episodes": 20, **{m: level(0.6, 0.035) for m in METRICS}} for b in BASELINES],
        "other_actions": [
            {"actions": "sampled", "configurations": [f"{label} (sampled)"],
             "runs": [{"policy": f"{run} (sampled)", **{m: level(0.86 + 0.01 * i, 0.05) for m in METRICS}} for i, run in enumerate(runs)]}
        ] if sampled else [],
        "paired": paired,
        "provenance": PROVENANCE | {"command": "lookout report grids/recipe grids/baselines --actions mean,sampled"} if provenance else None,
        "input_provenance": [{"provenance": PROVENANCE, "made": [f"run {r}" for r in runs] + [f"eval of {r}" for r in runs]},
                             {"provenance": PROVENANCE | {"code": PROVENANCE["code"] | {"dirty": True, "diff_sha256": "feedbeef" * 8}},
                              "made": ["baseline track-search", "baseline random"]}] if provenance else [],
    }


PROSE_BEFORE = "# Results\n\nProse the generator never touches: +0.999 [+0.1, +0.2].\n\n"
PAGE = (
    PROSE_BEFORE
    + "<!-- generated: headline from r/recipe/report.json with baselines=track-search random -->\n<!-- end generated -->\n\n"
    + "More prose.\n\n"
    + "<!-- generated: levels from r/recipe/report.json -->\n<!-- end generated -->\n\n"
    + "<!-- generated: sensitivity from\n  exposure 3 ms = r/recipe/report.json,\n  r/mean_only/report.json\n  with baseline=track-search -->\n<!-- end generated -->\n\n"
    + "<!-- generated: provenance from r/recipe/report.json, r/old/report.json -->\n<!-- end generated -->\n\nThe end.\n"
)


@pytest.fixture
def page(tmp_path: Path) -> Path:
    write_json(tmp_path / "r" / "recipe" / "report.json", report_record())
    write_json(tmp_path / "r" / "mean_only" / "report.json", report_record(modes=("mean",)))
    write_json(tmp_path / "r" / "old" / "report.json", report_record(modes=("sampled",), provenance=False))
    path = tmp_path / "results.md"
    path.write_text(PAGE)
    return path


def results(*argv: str | Path) -> int:
    return cli.main(["results", *map(str, argv)])


# --------------------------------------------------------------------------- regenerating
def test_regenerating_fills_each_block_with_its_records_numbers(page, tmp_path, capsys):
    assert results(page, "--root", tmp_path) == 0

    text = page.read_text()
    assert text.startswith(PROSE_BEFORE) and "\n\nMore prose.\n\n" in text and text.endswith("\n\nThe end.\n"), "the prose is kept"
    headline = text.split("<!-- generated: headline")[1].split("<!-- end generated -->")[0]
    assert "`recipe` (3 seeds x 20 games) minus each baseline" in headline
    assert "| actions | baseline | ball confidence | robot confidence | ball localised | robots localised |" in headline
    assert (
        "| action mean | track-search | -0.001 [-0.022, +0.017] | **+0.110** [+0.077, +0.142] "
        "| **+4.0e-05** [+2.0e-05, +0.001] | **+0.234** [+0.210, +0.260] |" in headline
    ), "3 decimals; bold where the interval lies above zero; a difference too small for 3 decimals as report.md prints it"
    assert "| action mean | random | +0.014 [-0.019, +0.046] |" in headline, "an interval containing zero is not bold"
    assert "| sampled actions | track-search | **+0.042** [+0.022, +0.062] |" in headline
    assert "| sampled actions | random | **+0.197** [+0.177, +0.217] |" in headline
    assert headline.index("| action mean | track-search") < headline.index("| action mean | random") < headline.index("| sampled actions |")
    assert "| track-search | random" not in headline, "baselines against each other are not the headline"

    levels = text.split("<!-- generated: levels")[1].split("<!-- end generated -->")[0]
    assert "| recipe | action mean | 0.800 ± 0.005 | 0.800 ± 0.005 | 0.800 ± 0.005 | 0.800 ± 0.005 | 3 training seeds |" in levels
    assert "| recipe (sampled) | sampled actions | 0.870 ± 0.008 |" in levels, "the sampled runs' means (0.86, 0.87, 0.88) over seeds"
    assert "| track-search | - | 0.600 ± 0.035 |" in levels and "| random | - | 0.600 ± 0.035 |" in levels

    sensitivity = text.split("<!-- generated: sensitivity")[1].split("<!-- end generated -->")[0]
    assert "| record | action mean: ball confidence |" in sensitivity and "| sampled actions: robots localised |" in sensitivity
    assert "| exposure 3 ms | -0.001 [-0.022, +0.017] | **+0.110** [+0.077, +0.142] |" in sensitivity
    assert "| mean_only | -0.001 [-0.022, +0.017] |" in sensitivity and sensitivity.rstrip().endswith("| - | - | - | - |"), (
        "a row is named by its folder unless labelled; a mode it lacks is '-'"
    )

    provenance = text.split("<!-- generated: provenance")[1].split("<!-- end generated -->")[0]
    assert (
        "- `lookout experiment recipe --torch-threads 1` at commit `0123456789` (clean); AMD EPYC 7B13, torch AVX2 kernels (pinned), "
        "1 torch thread; lookout 0.1.0, torch 2.16.0, stable_baselines3 2.4.0: made runs recipe__seed0, recipe__seed1, recipe__seed2; "
        "evals of recipe__seed0, recipe__seed1, recipe__seed2." in provenance
    )
    assert "at commit `0123456789` (dirty, differences `feedbeef`)" in provenance and "made baselines track-search, random." in provenance
    assert "`lookout report grids/recipe grids/baselines --actions mean,sampled`" in provenance
    assert "- provenance not recorded: made the inputs of r/old/report.json; the report r/old/report.json." in provenance
    assert "4 of 4 block(s) rewritten" in capsys.readouterr().err

    assert results(page, "--root", tmp_path, "--check") == 0, "a page just made matches its records"
    assert results(page, "--root", tmp_path) == 0 and page.read_text() == text, "making it again changes nothing"


def test_check_fails_on_a_hand_edited_number_and_names_the_block(page, tmp_path, capsys):
    assert results(page, "--root", tmp_path) == 0
    made = page.read_text()
    edited = made.replace("| sampled actions | track-search | **+0.042**", "| sampled actions | track-search | **+0.045**")
    assert edited.count("+0.045") == 1
    page.write_text(edited)
    capsys.readouterr()

    assert results(page, "--root", tmp_path, "--check") == 1

    out, err = capsys.readouterr()
    block = f"{page} line 5, block 'headline from r/recipe/report.json with baselines=track-search random'"
    assert f"--- {block} (on the page)" in out and f"+++ {block} (from its records)" in out
    assert "\n-| sampled actions | track-search | **+0.045**" in out and "\n+| sampled actions | track-search | **+0.042**" in out
    assert "levels from" not in out, "only the block that differs is shown"
    assert f"1 of 4 block(s) differ from their records: {block}" in err
    assert page.read_text() == edited, "--check writes nothing"


def test_a_typed_table_inside_markers_fails_check(page, tmp_path, capsys):
    page.write_text(PAGE.replace("<!-- generated: levels from r/recipe/report.json -->\n", "<!-- generated: levels from r/recipe/report.json -->\n| typed | 0.9 |\n"))
    assert results(page, "--root", tmp_path, "--check") == 1
    assert "-| typed | 0.9 |" in capsys.readouterr().out


def test_a_marker_naming_a_missing_record_fails_naming_the_file(page, tmp_path, capsys):
    page.write_text(PAGE.replace("r/mean_only/report.json", "r/gone/report.json"))

    assert results(page, "--root", tmp_path, "--check") == 2
    err = capsys.readouterr().err
    assert f"{tmp_path / 'r' / 'gone' / 'report.json'}: no such file (named by r/gone/report.json)" in err
    assert f"{page} line 13, block 'sensitivity from exposure 3 ms = r/recipe/report.json, r/gone/report.json with baseline=track-search'" in err
    assert results(page, "--root", tmp_path) == 2 and page.read_text() == PAGE.replace("r/mean_only/report.json", "r/gone/report.json"), "nothing is written"


@pytest.mark.parametrize(
    ("marker", "message"),
    [
        ("<!-- generated: headlines from a.json -->\n<!-- end generated -->", "unknown kind 'headlines' (the kinds: headline, levels, sensitivity, provenance)"),
        ("<!-- generated: headline from a.json with baseline=random -->\n<!-- end generated -->", "option 'baseline=random': a headline block takes KEY=VALUE with KEY one of: baselines, configuration"),
        ("<!-- generated: headline a.json -->\n<!-- end generated -->", "expected 'KIND from RECORD"),
        ("<!-- generated: headline from a.json -->\nno end", "no '<!-- end generated -->' before the next marker or the end of the page"),
        ("text\n<!-- end generated -->", "line 4: '<!-- end generated -->' without a marker before it"),
        (
            "<!-- generated: headline from a.json -->\n<!-- end generated -->\n<!-- end generated -->\n<!-- generated: levels from a.json -->\n<!-- end generated -->",
            "line 5: '<!-- end generated -->' without a marker before it",
        ),
    ],
)
def test_a_bad_marker_is_named(marker, message):
    with pytest.raises(PageError, match=".*") as raised:
        blocks("# page\n\n" + marker + "\n", "p.md")
    assert message in str(raised.value) and "p.md line" in str(raised.value)


def test_a_block_asking_for_what_its_record_lacks_is_named(page, tmp_path, capsys):
    page.write_text("<!-- generated: headline from r/recipe/report.json with configuration=other -->\n<!-- end generated -->\n")
    assert results(page, "--root", tmp_path) == 2
    assert "block 'headline from r/recipe/report.json with configuration=other': r/recipe/report.json: no policy 'other' (it compares recipe)" in capsys.readouterr().err


# --------------------------------------------------------------------------- real records
def test_a_real_two_mode_report_is_read_as_lookout_report_writes_it(tmp_path, capsys):
    inputs, _ = write_both_modes(tmp_path)
    out = tmp_path / "report"
    assert cli.main(["report", *map(str, inputs), "--actions", "mean,sampled", "--out", str(out), "--no-episode", "--resamples", "200"]) == 0
    record = json.loads((out / "report.json").read_text())
    page = tmp_path / "page.md"
    page.write_text(
        "<!-- generated: headline from report/report.json -->\n<!-- end generated -->\n"
        "<!-- generated: levels from report/report.json with configuration=pattern_base -->\n<!-- end generated -->\n"
        "<!-- generated: sensitivity from report/report.json with baseline=random, configuration=pattern_base -->\n<!-- end generated -->\n"
    )

    assert results(page, "--root", tmp_path) == 0

    text = page.read_text()
    for mode, label in (("action mean", "pattern_base"), ("sampled actions", "pattern_base (sampled)")):
        for baseline in ("entropy", "random"):
            entry = next(c for c in record["paired"] if (c["a"], c["b"]) == (label, baseline))
            ball = next(m for m in entry["metrics"] if m["metric"] == "ball_confidence")
            bold = f"**{signed(ball['mean_difference'])}**" if ball["low"] > 0 else signed(ball["mean_difference"])
            assert f"| {mode} | {baseline} | {bold} [{signed(ball['low'])}, {signed(ball['high'])}] |" in text, (mode, baseline)
    assert "| sampled actions | entropy | **+0.510** [" in text, "sampled ball 0.81 over both seeds vs entropy's 0.30"
    assert "| pattern_base | action mean | 0.510 ± 0.010 |" in text and "| pattern_base (sampled) | sampled actions | 0.810 ± 0.010 |" in text
    assert "| report | **+0.310** [" in text, "mean ball 0.51 vs random's 0.20"


def test_a_sensitivity_row_of_eval_files_is_their_paired_comparison(tmp_path):
    folder = tmp_path / "sensitivity" / "exposure_1ms"
    seeds = [eval_data(f"recipe__seed{s}", "absolute_history", ball=0.8 + 0.01 * s, run=f"runs/recipe__seed{s}") for s in range(2)]
    baseline = eval_data("track-search", "position_base", kind="baseline", ball=0.7)
    for s, doc in enumerate(seeds):
        write_json(folder / f"seed{s}.json", doc)
    write_json(folder / "track-search.json", baseline)
    page = tmp_path / "page.md"
    page.write_text("<!-- generated: sensitivity from sensitivity/exposure_1ms with baseline=track-search -->\n<!-- end generated -->\n")

    assert results(page, "--root", tmp_path) == 0

    expected = compare(Side("recipe", seeds), Side("track-search", [baseline]))
    ball = next(m for m in expected.metrics if m.metric == "ball_confidence")
    assert f"| exposure_1ms | **{signed(ball.mean_difference)}** [{signed(ball.low)}, {signed(ball.high)}] |" in page.read_text()
    assert signed(ball.mean_difference) == "+0.105"


def test_levels_of_eval_files_are_a_models_seeds_and_each_baselines_games(tmp_path):
    folder = tmp_path / "baselines_and_recipe"
    seeds = [eval_data(f"recipe__seed{s}", "absolute_history", ball=0.8 + 0.02 * s, run=f"runs/recipe__seed{s}") for s in range(2)]
    for s, doc in enumerate(seeds):
        write_json(folder / f"seed{s}.json", doc)
    write_json(folder / "random.json", eval_data("random", "position_base", kind="baseline", ball=0.7))
    page = tmp_path / "page.md"
    page.write_text("<!-- generated: levels from baselines_and_recipe -->\n<!-- end generated -->\n")

    assert results(page, "--root", tmp_path) == 0

    text = page.read_text()
    # Two seeds: the mean of their means (0.80, 0.82) and the std over the two.
    assert "| recipe | action mean | 0.810 ± 0.010 |" in text and "2 training seeds |" in text
    random = seeds[0]["summary"] | eval_data("random", "position_base", kind="baseline", ball=0.7)["summary"]
    assert f"| random | - | 0.700 ± {random['ball_confidence']['std']:.3f} |" in text


def test_a_sensitivity_row_of_a_paired_file_reads_its_comparisons(tmp_path):
    """``lookout eval --actions mean,sampled --paired-out``: labels ``<config>`` and ``<config> (sampled)``, no provenance."""
    comparisons = [
        comparison("absolute_history", "absolute_history (sampled)", same(-0.04, -0.06, -0.02)),
        comparison("absolute_history", "track-search", same(0.0124, 0.0031, 0.0222)),
        comparison("absolute_history (sampled)", "track-search", same(-0.0301, -0.0502, -0.0101)),
        comparison("random", "track-search", same(0.1, 0.05, 0.15), seeds_a=1),
    ]
    metrics = [m for m in SOCCER_EVAL_METRICS if m["better"] != "Neither"]
    paired = {"format": "lookout.paired/1", "metrics": metrics, "baselines": ["random", "track-search"], "comparisons": comparisons, "refused": []}
    write_json(tmp_path / "blur_half" / "paired.json", paired)
    page = tmp_path / "page.md"
    page.write_text(
        "<!-- generated: sensitivity from blur ramp half = blur_half/paired.json with baseline=track-search -->\n<!-- end generated -->\n"
        "<!-- generated: provenance from blur_half/paired.json -->\n<!-- end generated -->\n"
    )

    assert results(page, "--root", tmp_path) == 0

    text = page.read_text()
    assert "| blur ramp half | **+0.012** [+0.003, +0.022] | **+0.012** [+0.003, +0.022] | **+0.012** [+0.003, +0.022] | **+0.012** [+0.003, +0.022] | -0.030 [-0.050, -0.010] |" in text
    assert "- provenance not recorded: made the comparisons blur_half/paired.json." in text


# --------------------------------------------------------------------------- the committed page
def test_the_committed_results_page_matches_its_records(capsys):
    """Every generated block of docs/results.md is what its records make (none typed or stale)."""
    assert results(REPO_ROOT / "docs" / "results.md", "--root", REPO_ROOT, "--check") == 0, capsys.readouterr().out


def test_a_sensitivity_block_names_its_baseline(page: Path) -> None:
    """Which baseline a row is the policy minus is the page's to say, not a default of lookout's."""
    page.write_text(page.read_text().replace("\n  with baseline=track-search -->", "\n-->"))
    assert results(page, "--root", page.parent) == 2
