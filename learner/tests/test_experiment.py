"""``lookout experiment``: grid files are checked with named errors, every cell is trained and
evaluated into its own run folder, and a grid run killed mid-cell resumes: finished cells are
kept, the cut cell continues from its newest checkpoint."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

from lookout.commands.experiment import SHIPPED_GRIDS, ExperimentArgs, GridError, evaluated, load_grid, newest_checkpoint, run_grid

GRID = """
name = "tiny"
ppo = "fast"
profile = "thesis"
envs = 8
seeds = [3]
eval_episodes = 2
checkpoint_every = 4096

[[config]]
name = "quick"
env = "position_base"
steps = 4096
env_overrides = "episode_steps = 100"

[[config]]
name = "long"
env = "pattern_base"
steps = 40960
env_overrides = "episode_steps = 100"
"""


def write_grid(tmp_path: Path, text: str = GRID) -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    return path


def test_shipped_grids_hold_the_thesis_studies():
    thesis = load_grid(SHIPPED_GRIDS / "thesis.toml")
    assert len(thesis.cells) == 24 and {c.seed for c in thesis.cells} == {0, 1, 2}
    assert {c.ppo for c in thesis.cells} == {"thesis"} and {c.steps for c in thesis.cells} == {5_000_000}
    network = load_grid(SHIPPED_GRIDS / "network.toml")
    assert {tuple(c.net_arch or (64, 64)) for c in network.cells} == {(64, 64), (255, 255)}
    cnn = load_grid(SHIPPED_GRIDS / "cnn.toml")
    assert {c.steps for c in cnn.cells} == {10_000_000} and any(c.env.endswith("_maps") for c in cnn.cells)
    assert load_grid(SHIPPED_GRIDS / "results.toml").cells[0].ppo == "fast"
    recipe = load_grid(SHIPPED_GRIDS / "recipe.toml")
    assert recipe.profile == "game" and {c.seed for c in recipe.cells} == {0, 1, 2} and recipe.eval_episodes == 20
    assert recipe.eval_actions == ("mean", "sampled"), "the recipe's policies are evaluated both ways a team can deploy them"
    fast = load_grid(SHIPPED_GRIDS / "thesis_fast.toml")
    assert {c.config for c in fast.cells} == {c.config for c in thesis.cells} and len(fast.cells) == 24
    assert {c.ppo for c in fast.cells} == {"fast"} and fast.eval_episodes == 20 and fast.eval_actions == ("mean",)


def test_a_cell_counts_as_evaluated_only_in_the_grids_action_mode(tmp_path):
    grid = load_grid(write_grid(tmp_path))
    run_dir = tmp_path / "run"
    (run_dir / "eval").mkdir(parents=True)
    games = {"profile": grid.profile, "seed": grid.eval_seed, "game_logs": []}
    (run_dir / "eval" / "mean.json").write_text(json.dumps({**games, "policy": {"kind": "model", "name": "run"}}))
    assert evaluated(run_dir, grid, "mean"), "an eval without an action mode is one of the mean"
    assert not evaluated(run_dir, grid, "sampled")
    sampled = {**games, "policy": {"kind": "model", "name": "run", "actions": "sampled", "action_seed": 0}}
    (run_dir / "eval" / "sampled.json").write_text(json.dumps(sampled))
    assert evaluated(run_dir, grid, "sampled")
    assert not evaluated(run_dir, replace(grid, eval_seed=grid.eval_seed + 1), "sampled"), "other games are another evaluation"


def test_a_resumed_cell_gets_the_eval_of_each_mode_it_lacks(tmp_path, monkeypatch):
    """A trained cell with its mean eval, in a grid that asks for both modes: only the sampled
    eval is played (a faked ``evaluate``, no worker), and a second run plays nothing."""
    from lookout.commands import evaluate as evaluate_module

    grid = write_grid(tmp_path, GRID.replace("eval_episodes = 2", 'eval_episodes = 2\neval_actions = ["mean", "sampled"]'))
    out = tmp_path / "grids"
    played = []

    def fake_evaluate(args):
        played.append((args.model.name, args.sampled, args.seed, args.episodes))
        policy = {"kind": "model", "name": args.model.name, "run": str(args.model), "actions": "sampled" if args.sampled else "mean"}
        policy["action_seed"] = args.action_seed if args.sampled else None
        return {"policy": policy, "preset": "position_base", "profile": "thesis", "seed": args.seed, "game_logs": [], "eval_overrides": None}

    monkeypatch.setattr(evaluate_module, "evaluate", fake_evaluate)
    for cell in ("quick__seed3", "long__seed3"):
        (out / "tiny" / cell / "eval").mkdir(parents=True)
        (out / "tiny" / cell / "run.json").write_text(json.dumps({"status": "done"}))
    mean_only = {"profile": "thesis", "seed": 1_000_000, "game_logs": [], "policy": {"kind": "model", "name": "quick__seed3", "actions": "mean"}}
    (out / "tiny" / "quick__seed3" / "eval" / "mean.json").write_text(json.dumps(mean_only))
    args = ExperimentArgs(grid=grid, out=out, local_workers=0, progress=False, device="cpu")

    run_grid(args)

    assert played == [("quick__seed3", True, 1_000_000, 2), ("long__seed3", False, 1_000_000, 2), ("long__seed3", True, 1_000_000, 2)]
    names = sorted(path.name for path in (out / "tiny" / "quick__seed3" / "eval").iterdir())
    assert names == ["mean.json", "quick__seed3__position_base__thesis__seed1000000__sampled0.json"]
    played.clear()
    run_grid(args)
    assert played == [], "every cell has both evals now"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("steps = 1\n", "no [[config]]"),
        ("stpes = 1\n[[config]]\nenv = 'pattern_base'\n", "unknown key(s) stpes"),
        ("[[config]]\nenvv = 'pattern_base'\n", "config #1: unknown key(s) envv"),
        ("ppo = 'quick'\n[[config]]\nenv = 'pattern_base'\n", "unknown ppo preset 'quick'"),
        ("[[config]]\nenv = 'a'\n[[config]]\nenv = 'a'\n", "share a name"),
        ("seeds = []\n[[config]]\nenv = 'a'\n", "seeds must be"),
        ("[[config]\n", "not valid TOML"),
        ("eval_sampled = true\n[[config]]\nenv = 'a'\n", 'eval_sampled is replaced by eval_actions: write eval_actions = ["sampled"]'),
        ("eval_actions = 'mean'\n[[config]]\nenv = 'a'\n", "eval_actions must be a non-empty list of 'mean' and 'sampled', got 'mean'"),
        ("eval_actions = []\n[[config]]\nenv = 'a'\n", "eval_actions must be a non-empty list"),
        ("eval_actions = ['greedy']\n[[config]]\nenv = 'a'\n", "eval_actions has 'greedy': the action modes are 'mean' and 'sampled'"),
        ("eval_actions = ['mean', 'mean']\n[[config]]\nenv = 'a'\n", "eval_actions names a mode twice"),
    ],
)
def test_bad_grid_files_name_the_problem(tmp_path, text, message):
    with pytest.raises(GridError, match=message.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        load_grid(write_grid(tmp_path, text))


@pytest.mark.parametrize(
    ("grid", "config", "message"),
    [
        ("../../escape", "a", "grid name '../../escape' must not contain '/'"),
        ("..", "a", "grid name '..' must not contain '..'"),
        ("a..b", "a", "grid name 'a..b' must not contain '..'"),
        (".hidden", "a", "grid name '.hidden' must not start with '.'"),
        ("", "a", "grid name '' must not be empty"),
        ("a\\b", "a", "grid name 'a\\\\b' must not contain '/' or '\\'"),
        ("a\u0007b", "a", "grid name 'a\\x07b' must not contain control characters"),
        ("a\nb", "a", "grid name 'a\\nb' must not contain control characters"),
        (7, "a", "grid name 7 must be a string"),
        ("ok", "..", "config #1: config name '..' must not contain '..'"),
        ("ok", "..__x", "config #1: config name '..__x' must not contain '..'"),
        ("ok", ".a", "config #1: config name '.a' must not start with '.'"),
        ("ok", "a/b", "config #1: config name 'a/b' must not contain '/'"),
        ("ok", "", "config #1: config name '' must not be empty"),
        ("ok", "a\u202eb", "config #1: config name 'a\\u202eb' must not contain control characters"),
        ("ok", ["a"], "config #1: config name ['a'] must be a string"),
    ],
)
def test_grid_and_config_names_must_be_one_folder_name(tmp_path, grid, config, message):
    """Grid and config names name folders under --out: a grid file cannot make a run write
    outside it, into a hidden folder, or under a name a terminal would mangle; the error
    names the grid or the config."""
    text = f"name = {json.dumps(grid)}\n[[config]]\nname = {json.dumps(config)}\nenv = 'pattern_base'\n"
    with pytest.raises(GridError, match=re.escape(message)):
        load_grid(write_grid(tmp_path, text))


def test_a_grid_without_a_name_takes_its_file_name_which_is_checked_too(tmp_path):
    path = tmp_path / ".tiny.toml"
    path.write_text("[[config]]\nenv = 'pattern_base'\n")
    with pytest.raises(GridError, match=r"grid name '\.tiny' must not start with '\.'"):
        load_grid(path)
    assert load_grid(write_grid(tmp_path, "[[config]]\nenv = 'pattern_base'\n")).name == "tiny"


def cell_state(grid_dir: Path, cell: str) -> tuple[str | None, float | None]:
    record = grid_dir / cell / "run.json"
    model = grid_dir / cell / "model.zip"
    status = json.loads(record.read_text()).get("status") if record.is_file() else None
    return status, model.stat().st_mtime_ns if model.is_file() else None


@pytest.mark.worker
def test_a_killed_grid_run_resumes_where_it_stopped(worker, tmp_path):
    w = worker(capacity=16)
    grid, out = write_grid(tmp_path), tmp_path / "grids"
    argv = [
        sys.executable, "-m", "lookout.commands.cli", "experiment", str(grid), "--out", str(out), "--namespace", worker.namespace,
        "--connect", w.endpoint, "--local-workers", "0", "--no-progress", "--device", "cpu",
    ]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    long_dir = out / "tiny" / "long__seed3"
    try:
        deadline = time.monotonic() + 240
        while newest_checkpoint(long_dir) is None:
            assert proc.poll() is None, f"grid run exited early with {proc.returncode}"
            assert time.monotonic() < deadline, "no checkpoint of the second cell within 240 s"
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    quick_before = cell_state(out / "tiny", "quick__seed3")
    assert quick_before[0] == "done" and (out / "tiny" / "quick__seed3" / "eval").is_dir()
    assert cell_state(out / "tiny", "long__seed3")[0] == "running"
    _, checkpoint_steps = newest_checkpoint(long_dir)

    run_grid(ExperimentArgs(grid=grid, out=out, namespace=worker.namespace, connect=[w.endpoint], local_workers=0, progress=False, device="cpu"))

    assert cell_state(out / "tiny", "quick__seed3") == quick_before, "a finished cell is not trained again"
    record = json.loads((long_dir / "run.json").read_text())
    assert record["status"] == "done" and record["args"]["resume"].endswith(f"ppo_{checkpoint_steps}_steps.zip")
    assert record["num_timesteps"] >= 40960
    for cell in ("quick__seed3", "long__seed3"):
        evals = list((out / "tiny" / cell / "eval").glob("*.json"))
        assert len(evals) == 1 and json.loads(evals[0].read_text())["episodes"] == 2
