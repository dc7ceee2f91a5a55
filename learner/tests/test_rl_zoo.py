"""rl-zoo3 on lookout through ``--gym-packages lookout``, as its users run it: training with the
shipped hyperparameter file (:mod:`lookout.zoo`), evaluating the result with ``rl_zoo3.enjoy``,
and tuning with ``--optimize`` for a few trials; tiny budgets, short episodes, one real worker."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from lookout.zoo import hyperparams_file

pytest.importorskip("rl_zoo3")
pytestmark = pytest.mark.worker

ENV = "lookout/PatternBase-v0"


@pytest.fixture
def zoo(worker, tmp_path: Path):
    """``run(module, *args)``: ``python -m rl_zoo3.<module> --env ENV --gym-packages lookout
    -f <tmp>/logs`` plus ``args``, with env kwargs that reach the test's worker; returns the output."""
    w = worker(capacity=8)
    env_kwargs = [
        f"namespace:'{worker.namespace}'", f"connect:['{w.endpoint}']", "multicast:False", "local_workers:0",
        "env_overrides:{'episode_steps': 30}",
    ]

    def run(module: str, *args: str, timeout: float = 240) -> str:
        command = [sys.executable, "-m", f"rl_zoo3.{module}", "--env", ENV, "--gym-packages", "lookout", "-f", str(tmp_path / "logs"), *args]
        if module == "train":
            command += ["--env-kwargs", *env_kwargs]
        done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=timeout)
        assert done.returncode == 0, f"{' '.join(command)}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        return done.stdout + done.stderr

    run.logs = tmp_path / "logs"
    return run


def test_rl_zoo_trains_with_the_shipped_file_and_enjoy_evaluates(zoo) -> None:
    out = zoo(
        "train", "--algo", "ppo", "--conf-file", str(hyperparams_file("ppo")), "-n", "256", "--eval-freq", "-1", "--seed", "0",
        "--hyperparams", "n_envs:2", "n_steps:64", "batch_size:64", "n_epochs:1",
    )
    assert f"Loading hyperparameters from: {hyperparams_file('ppo')}" in out
    run = zoo.logs / "ppo" / "lookout-PatternBase-v0_1"
    assert (run / "lookout-PatternBase-v0.zip").is_file()
    assert sorted(p.name for p in run.glob("*.monitor.csv")) == ["0.monitor.csv", "1.monitor.csv"]
    # enjoy reads the env kwargs back from the run's args.yml: the same worker, 30-step episodes.
    out = zoo("enjoy", "--algo", "ppo", "--exp-id", "1", "-n", "70", "--no-render", "--deterministic")
    assert "Episode Length 30" in out and "Mean reward" in out


def test_rl_zoo_tunes_a_few_trials(zoo, tmp_path: Path) -> None:
    conf = tmp_path / "sac.yml"
    conf.write_text("default:\n  n_envs: 1\n  policy: MlpPolicy\n  buffer_size: 2000\n  learning_starts: 64\n  n_timesteps: 200\n")
    out = zoo(
        "train", "--algo", "sac", "--conf-file", str(conf), "-n", "200", "-optimize", "--n-trials", "2", "--n-jobs", "1",
        "--sampler", "random", "--pruner", "none", "--n-evaluations", "1", "--eval-episodes", "1", "--seed", "0", timeout=400,
    )
    assert "Number of finished trials:  2" in out
    assert list((zoo.logs / "sac").glob("report_lookout-PatternBase-v0_2-trials-200-random-none_*.csv"))
