"""Training against real workers: PPO learns, ``lookout train`` writes a complete run folder,
resumes from a checkpoint, and starts local workers when none answer."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import PPO

from lookout.client.vec_env import ZenohVecEnv
from lookout.commands.ppo_presets import preset
from lookout.commands.train import TrainArgs, train

pytestmark = pytest.mark.worker

SHORT_EPISODES = {"episode_steps": 400}


def mean_return(venv, policy, steps: int = 400) -> float:
    obs = venv.reset()
    total = np.zeros(venv.num_envs)
    for _ in range(steps):
        obs, rewards, _, _ = venv.step(policy(obs))
        total += rewards
    return float(total.mean())


def test_ppo_beats_a_random_policy_by_a_clear_margin(worker):
    w = worker(capacity=16)
    venv = ZenohVecEnv(16, "position_base", seed=0, namespace=worker.namespace, connect=[w.endpoint], multicast=False, env_overrides=SHORT_EPISODES)
    try:
        kwargs = preset("fast").ppo_kwargs() | {"n_steps": 256, "batch_size": 1024}
        model = PPO("MlpPolicy", venv, seed=0, **kwargs)
        model.learn(100_000)
        trained = mean_return(venv, lambda o: model.predict(o, deterministic=True)[0])
        rng = np.random.default_rng(0)
        random = mean_return(venv, lambda o: rng.uniform(-1, 1, (16, 2)).astype(np.float32))
    finally:
        venv.close()
    assert trained > 1.2 * random, f"trained return {trained:.1f} vs random {random:.1f}"


def rust_zenoh_version() -> str:
    """The version the workspace pins the Rust ``zenoh`` crate to (``=X.Y.Z`` in Cargo.toml)."""
    cargo = (Path(__file__).resolve().parents[2] / "Cargo.toml").read_text()
    return re.search(r'^zenoh = \{ version = "=([0-9.]+)"', cargo, re.M).group(1)


def test_train_writes_the_run_folder_and_resumes(worker, tmp_path):
    w = worker(capacity=8)
    args = TrainArgs(
        env="pattern_base", steps=4096, envs=8, preset="fast", namespace=worker.namespace, connect=[w.endpoint],
        local_workers=0, runs_dir=tmp_path, run_name="first", checkpoint_every=4096, progress=False,
        env_overrides="episode_steps = 100",
    )
    run = train(args)
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "done" and record["num_timesteps"] == 4096
    assert record["env_spec"]["preset"] == "pattern_base" and record["env_spec"]["obs_dim"] == 18
    assert record["ppo"]["name"] == "fast" and record["provenance"]["versions"]["protocol"] >= 1
    # The Python Zenoh the run trained with: the version the Rust workers are built on.
    assert record["provenance"]["versions"]["eclipse_zenoh"] == rust_zenoh_version()
    assert record["timing"]["rollout_s"] > 0 and record["timing"]["update_s"] > 0
    assert (run / "model.zip").is_file() and list((run / "checkpoints").glob("*.zip"))
    assert list((run / "tb").rglob("events.out.tfevents.*"))
    resumed = train(TrainArgs(**{**args.__dict__, "run_name": "resumed", "resume": run / "model.zip"}))
    assert json.loads((resumed / "run.json").read_text())["num_timesteps"] == 8192


def test_run_json_names_the_code_as_it_was_when_training_started(worker, tmp_path, monkeypatch):
    """A commit that lands while a run trains is not the run's code: the provenance is taken once,
    at the start, and the finished record keeps it."""
    import lookout.commands.train as train_module

    taken = iter(range(100))
    monkeypatch.setattr(train_module, "provenance", lambda: {"taken": next(taken)})
    w = worker(capacity=8)
    run = train(TrainArgs(
        env="pattern_base", steps=2048, envs=8, preset="fast", namespace=worker.namespace, connect=[w.endpoint],
        local_workers=0, runs_dir=tmp_path, run_name="origin", checkpoint_every=2048, progress=False,
        env_overrides="episode_steps = 100",
    ))
    record = json.loads((run / "run.json").read_text())
    assert record["status"] == "done" and record["provenance"] == {"taken": 0}


def test_train_starts_a_local_worker_when_none_answers(tmp_path):
    from lookout_test_support import skip_reason, unique_namespace

    if skip_reason():
        pytest.skip(skip_reason())
    args = TrainArgs(
        env="position_base", steps=2048, envs=4, preset="fast", namespace=unique_namespace("train"),
        local_workers=1, discover_timeout_s=1.0, runs_dir=tmp_path, run_name="local", progress=False,
    )
    run = train(args)
    assert json.loads((run / "run.json").read_text())["status"] == "done"
