"""The worker serves environments other than soccer: the CartPole of ``sim-server/cartpole``
(``lookout-cartpole-worker``, the generic worker machinery with a 250-line environment) is
stepped by the unchanged ``ZenohVecEnv``, passes SB3's environment checks and trains with PPO.
"""

from __future__ import annotations

import subprocess
from collections.abc import Iterator

import numpy as np
import pytest
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.env_checker import check_env

from lookout import ZenohVecEnv
from lookout.client.gym_env import LookoutEnv
from lookout_test_support import REPO_ROOT, free_port, loopback_config, unique_namespace
from tests.conftest import WorkerProcess, wait_listening

CARTPOLE_WORKER = REPO_ROOT / "target" / "release" / "lookout-cartpole-worker"
DEPLOY = REPO_ROOT / "target" / "release" / "lookout-deploy"


@pytest.fixture
def cartpole() -> Iterator[dict]:
    """A CartPole worker on loopback: the keywords a ``ZenohVecEnv`` needs to reach it."""
    if not CARTPOLE_WORKER.is_file():
        pytest.fail(f"no {CARTPOLE_WORKER}: run `make build`")
    namespace, endpoint = unique_namespace("cartpole"), f"tcp/127.0.0.1:{free_port()}"
    proc = WorkerProcess(CARTPOLE_WORKER, namespace, endpoint, "cartpole-0", 16, 1)
    wait_listening(endpoint, proc)
    yield {"namespace": namespace, "zenoh_config": loopback_config([endpoint]), "endpoint": endpoint}
    proc.stop()


def reach(cartpole: dict) -> dict:
    """The ``ZenohVecEnv`` keywords of the fixture."""
    return {"namespace": cartpole["namespace"], "zenoh_config": cartpole["zenoh_config"]}


def test_the_vec_env_contract_holds_for_another_environment(cartpole: dict) -> None:
    env = ZenohVecEnv(4, "cartpole", seed=3, **reach(cartpole))
    try:
        assert env.observation_space == spaces.Box(0.0, 1.0, (4,), np.float32)
        assert env.action_space == spaces.Box(-1.0, 1.0, (1,), np.float32)
        assert env.spec is None and env.env_spec.preset == "cartpole", "no gymnasium id is registered for it"
        obs = first = env.reset()
        assert obs.shape == (4, 4) and np.all((obs >= 0) & (obs <= 1))
        episodes = []
        for _ in range(200):
            obs, rewards, dones, infos = env.step(np.zeros((4, 1), np.float32))
            assert np.all(rewards == 1.0)
            for done, info in zip(dones, infos):
                if done:
                    assert info["terminal_observation"].shape == (4,)
                    assert info["TimeLimit.truncated"] is False, "an unpushed pole falls: a termination"
                    episodes.append(info["episode"]["l"])
        assert len(episodes) >= 4 and all(length < 500 for length in episodes)
        again = ZenohVecEnv(4, "cartpole", seed=3, **reach(cartpole))
        try:
            np.testing.assert_array_equal(again.reset(), first, "the same seed gives the same episodes")
        finally:
            again.close()
    finally:
        env.close()


def test_the_single_env_passes_sb3_check_env(cartpole: dict) -> None:
    env = LookoutEnv("cartpole", local_workers=0, **reach(cartpole))
    try:
        check_env(env, warn=True)
    finally:
        env.close()


def test_ppo_learns_to_balance_the_pole(cartpole: dict) -> None:
    env = ZenohVecEnv(8, "cartpole", seed=0, **reach(cartpole))
    try:
        model = PPO("MlpPolicy", env, n_steps=256, batch_size=256, learning_rate=1e-3, seed=0, verbose=0)
        model.learn(40_000)
        lengths = [info["l"] for info in model.ep_info_buffer]
    finally:
        env.close()
    # An unpushed or randomly pushed pole falls within about 20-40 steps; a policy that
    # balances it lasts several times longer.
    assert np.mean(lengths) > 150, f"mean episode length {np.mean(lengths):.0f} after 40k steps"


def test_lookout_train_needs_no_profile_flag_for_cartpole(cartpole: dict, tmp_path) -> None:
    """The profile a learner names none of is the workers' advertised default: for the CartPole
    worker its one profile, not the soccer worker's ``game``; the run records it."""
    import json

    from lookout.commands import cli

    argv = ["train", "--env", "cartpole", "--algo", "a2c", "--steps", "64", "--envs", "2", "--local-workers", "0",
            "--no-progress", "--namespace", cartpole["namespace"], "--connect", cartpole["endpoint"],
            "--runs-dir", str(tmp_path), "--run-name", "pole"]
    assert cli.main(argv) == 0
    record = json.loads((tmp_path / "pole" / "run.json").read_text())
    assert record["args"]["profile"] == record["env_spec"]["profile"] == "default"


def test_lookout_train_into_a_log_file_prints_progress_lines(cartpole: dict, tmp_path) -> None:
    """A training whose output goes to a file (no terminal, no bar) says every few seconds how
    far it is, how fast, the workers in use and the latest episodes."""
    import os
    import re
    import subprocess
    import sys

    log = tmp_path / "train.log"
    argv = [sys.executable, "-m", "lookout.commands.cli", "train", "--env", "cartpole", "--algo", "a2c", "--steps", "6000",
            "--envs", "4", "--local-workers", "0", "--namespace", cartpole["namespace"], "--connect", cartpole["endpoint"],
            "--runs-dir", str(tmp_path), "--run-name", "logged"]
    with log.open("w") as out:
        done = subprocess.run(argv, stdout=out, stderr=subprocess.STDOUT, env={**os.environ, "LOOKOUT_PROGRESS_EVERY_S": "0.2"}, timeout=300)
    text = log.read_text()
    assert done.returncode == 0, text[-3000:]
    lines = re.findall(r">> \[train\] ([\d,]+) / 6,000 env steps \(\d+ %\), [\d,]+ env steps/s, .*; 1 worker\(s\), 4 envs; (.*)", text)
    assert len(lines) >= 2, text[-3000:]
    assert int(lines[-1][0].replace(",", "")) >= 6000, "the last line is the end of the run"
    assert any(summary.startswith("last ") and "return" in summary for _, summary in lines), lines


def test_a_baseline_evaluation_into_a_log_file_says_how_many_games_are_played(cartpole: dict, tmp_path) -> None:
    """A scripted policy's games run on the workers in requests; the log says after them how
    many games of how many were played, how fast, and on how many workers."""
    import os
    import re
    import subprocess
    import sys

    log = tmp_path / "eval.log"
    argv = [sys.executable, "-m", "lookout.commands.cli", "eval", "--baseline", "balance", "--episodes", "6", "--out",
            str(tmp_path / "eval"), "--local-workers", "0", "--namespace", cartpole["namespace"], "--connect", cartpole["endpoint"]]
    with log.open("w") as out:
        done = subprocess.run(argv, stdout=out, stderr=subprocess.STDOUT, env={**os.environ, "LOOKOUT_PROGRESS_EVERY_S": "0"}, timeout=300)
    text = log.read_text()
    assert done.returncode == 0, text[-3000:]
    counts = re.findall(r">> \[eval\] (\d) / 6 games \(\d+ %\), [\d,.]+ games/s, .*; 1 worker\(s\)", text)
    assert counts and counts[-1] == "6", text[-3000:]
    assert [int(c) for c in counts] == sorted(int(c) for c in counts), "the count only grows"


def test_cartpole_end_to_end_with_no_profile_flag(cartpole: dict, tmp_path) -> None:
    """Another env from training to the Rust runtime with the generic commands: train, evaluate
    the model and the env's own scripted policy (named as the CartPole worker names its metrics
    and policies, no soccer in sight), pair them, export the policy, and play the ONNX policy
    on the worker with ``lookout-deploy eval --on-workers``: the same games as Python's."""
    import json

    from lookout.commands import cli

    reach_flags = ["--namespace", cartpole["namespace"], "--connect", cartpole["endpoint"], "--local-workers", "0"]
    train = ["train", "--env", "cartpole", "--algo", "ppo", "--preset", "fast", "--steps", "2048", "--envs", "4",
             "--no-progress", "--runs-dir", str(tmp_path), "--run-name", "pole", *reach_flags]
    assert cli.main(train) == 0
    run = tmp_path / "pole"
    out = tmp_path / "eval"
    evaluate = ["eval", "--model", str(run), "--baseline", "balance", "--episodes", "4", "--out", str(out),
                "--paired-out", str(tmp_path / "paired.json"), *reach_flags]
    assert cli.main(evaluate) == 0
    model = json.loads(next((run / "eval").glob("*.json")).read_text())
    balance = json.loads((out / "balance__cartpole__default__seed1000000.json").read_text())
    for result in (model, balance):
        assert result["profile"] == "default", "the CartPole worker's advertised default"
        assert [m["name"] for m in result["metrics"]] == ["mean_abs_pole_angle_rad", "mean_abs_cart_position_m", "episode_return"]
        assert result["coverage"] is None and "field_coverage" not in result["games"][0], "CartPole counts no coverage"
    assert all(g["length"] == 500 for g in balance["games"]), "the scripted controller balances every game"
    assert list(balance["summary"]) == ["pole_angle", "cart_offset", "episode_return"]
    paired = json.loads((tmp_path / "paired.json").read_text())
    assert paired["baselines"] == ["balance"]
    (comparison,) = paired["comparisons"]
    assert [m["metric"] for m in comparison["metrics"]] == ["pole_angle", "cart_offset", "episode_return"]
    assert comparison["headline"] == ["pole_angle"]
    assert cli.main(["eval", "--baseline", "entropy", "--episodes", "2", "--out", str(out), *reach_flags]) == 2, "another env's policy"
    onnx = tmp_path / "pole.onnx"
    assert cli.main(["export", str(run), "--out", str(onnx)]) == 0
    deploy = [str(DEPLOY), "eval", "--model", str(onnx), "--on-workers", "--namespace", cartpole["namespace"],
              "--connect", cartpole["endpoint"], "--episodes", "4", "--seed", "1000000"]
    done = subprocess.run([*deploy, "--json"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    rust = json.loads(done.stdout)
    assert (rust["preset"], rust["profile"]) == ("cartpole", "default")
    assert [m["name"] for m in rust["metrics"]] == ["mean_abs_pole_angle_rad", "mean_abs_cart_position_m"]
    assert [g["length"] for g in rust["games"]] == [g["length"] for g in model["games"]], "tract's mean is torch's"
    for ours, theirs in zip(rust["games"], model["games"], strict=True):
        assert ours["metrics"] == pytest.approx([theirs["mean_abs_pole_angle_rad"], theirs["mean_abs_cart_position_m"]], rel=1e-4)
    table = subprocess.run(deploy, capture_output=True, text=True, timeout=120).stdout
    assert "| game | steps | return | pole angle | cart offset |" in table and "| mean |" in table
    soccer = REPO_ROOT / "deploy" / "tests" / "fixtures" / "position_history.onnx"
    refused = subprocess.run([*deploy[:3], str(soccer), *deploy[4:], "--env", "cartpole"], capture_output=True, text=True, timeout=120)
    assert refused.returncode != 0 and "refused the open (InvalidConfig)" in refused.stderr, "a thesis-profile model"
