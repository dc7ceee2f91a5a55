"""A trained policy gives the same evaluation in Python and in the Rust deployment runtime:
``lookout eval`` (PPO through ``ZenohVecEnv`` on a worker) and ``lookout-deploy eval`` (the
exported ONNX through tract, no Python) play the same seeded games to the same numbers."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
import torch
from stable_baselines3 import PPO

from lookout import wire
from lookout.client.vec_env import ZenohVecEnv
from lookout.commands.evaluate import EvalArgs, evaluate
from lookout.commands.export import export

REPO_ROOT = Path(__file__).resolve().parents[2]
DEPLOY = REPO_ROOT / "target" / "release" / "lookout-deploy"
OVERRIDES = "episode_steps = 300\n"
SEED, GAMES = 11, 3
#: torch and tract differ by ~1e-7 per action; over 300 steps the metrics agree far closer
#: than this unless the two runtimes play different games.
METRIC_ATOL = 1e-4


def make_run(folder: Path, worker) -> Path:
    """A run folder of a PPO policy for ``position_history`` with scaled-up action weights (so
    the policy moves the head decisively and the clip at [-1, 1] matters)."""
    w = worker(capacity=4)
    venv = ZenohVecEnv(2, "position_history", seed=0, namespace=worker.namespace, connect=[w.endpoint], multicast=False, env_overrides=OVERRIDES, profile="default")
    try:
        model = PPO("MlpPolicy", venv, seed=3, n_steps=64, batch_size=64, device="cpu")
        with torch.no_grad():
            model.policy.action_net.weight.mul_(20.0)
        folder.mkdir(parents=True)
        model.save(folder / "model.zip")
        record = {"args": {"env": "position_history", "env_overrides": OVERRIDES, "profile": "default", "seed": 0}, "env_spec": wire.spec_record(venv.env_spec)}
        (folder / "run.json").write_text(json.dumps(record))
    finally:
        venv.close()
    return folder


def test_deploy_eval_equals_lookout_eval_for_the_same_seed(worker, tmp_path):
    if not DEPLOY.is_file():
        pytest.fail(f"{DEPLOY} is missing: run `cargo build --release --workspace` (make build) first")
    run = make_run(tmp_path / "run", worker)
    onnx = export(run, tmp_path / "policy.onnx").path
    python = evaluate(EvalArgs(model=run, episodes=GAMES, seed=SEED, namespace=worker.namespace, connect=worker.endpoints, local_workers=0))
    overrides = tmp_path / "overrides.toml"
    overrides.write_text(OVERRIDES)
    out = subprocess.run(
        [str(DEPLOY), "eval", "--model", str(onnx), "--episodes", str(GAMES), "--seed", str(SEED), "--env-overrides", str(overrides), "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert out.returncode == 0, out.stderr
    rust = json.loads(out.stdout)["summary"]
    assert rust["episodes"] == GAMES == python["episodes"]
    differences = {
        (key, stat): abs(rust[key][stat] - python["summary"][key][stat])
        for key in ("ball_confidence", "robot_confidence", "ball_visible_fraction", "visible_robots", "field_coverage", "episode_return")
        for stat in ("mean", "std")
    }
    print("largest |deploy - python| per metric:", max(differences.values()))
    assert max(differences.values()) <= METRIC_ATOL, differences
    assert python["summary"]["ball_visible_fraction"]["mean"] > 0, "the policy saw the ball at least once"
