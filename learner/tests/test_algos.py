"""``lookout train --algo``: the shipped rl-zoo3 hyperparameter files, how an entry becomes
constructor keywords, and every algorithm training, checkpointing, resuming, evaluating and
exporting (or refusing to) against a real worker with tiny budgets."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from lookout.client.sim_presets import PRESETS, gym_id
from lookout.commands.algos import ALGOS, AlgoError, algo, hyperparams
from lookout.commands.ppo_presets import preset
from lookout.commands.train import TrainArgs, run, train
from lookout.zoo import hyperparams_file, shipped_algos

#: Short episodes, so that evaluations end quickly.
SHORT = "episode_steps = 40"

#: rl-zoo3 entries small enough for a few hundred steps.
TINY = {
    "ppo": {"policy": "MlpPolicy", "n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "a2c": {"policy": "MlpPolicy", "n_steps": 16, "learning_rate": "lin_7e-4"},
    "trpo": {"policy": "MlpPolicy", "n_steps": 64, "batch_size": 32},
    "ppo_lstm": {"policy": "MlpLstmPolicy", "n_steps": 32, "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(lstm_hidden_size=8)"},
    "sac": {"policy": "MlpPolicy", "buffer_size": 2000, "learning_starts": 64, "batch_size": 32, "train_freq": [1, "step"]},
    "td3": {"policy": "MlpPolicy", "buffer_size": 2000, "learning_starts": 64, "batch_size": 32, "noise_type": "normal", "noise_std": 0.1},
    "tqc": {"policy": "MlpPolicy", "buffer_size": 2000, "learning_starts": 64, "batch_size": 32, "policy_kwargs": "dict(n_critics=2, n_quantiles=5)"},
}


def tiny_file(tmp_path: Path, name: str) -> Path:
    path = tmp_path / f"{name}.yml"
    path.write_text(yaml.safe_dump({"default": {"n_envs": 2, **TINY[name]}}))
    return path


# --------------------------------------------------------------------------- the files
def test_every_algorithm_ships_a_file_with_every_maps_preset() -> None:
    assert shipped_algos() == sorted(ALGOS)
    for name in ALGOS:
        table = yaml.safe_load(hyperparams_file(name).read_text())
        maps = {gym_id(p) for p in PRESETS if p.endswith("_maps")}
        assert set(table) == {"default"} | maps, name
        for env_id in maps:
            assert table[env_id]["policy"].startswith("MultiInput"), (name, env_id)
        hp = hyperparams(name, "lookout/PatternBase-v0", None)
        assert hp.policy in ("MlpPolicy", "MlpLstmPolicy") and hp.n_envs


def test_the_shipped_ppo_file_is_the_thesis_preset() -> None:
    hp = hyperparams("ppo", "lookout/PatternBase-v0", None)
    thesis = preset("thesis").ppo_kwargs()
    assert hp.n_envs == preset("thesis").num_envs
    assert {k: v for k, v in hp.kwargs.items() if k != "policy_kwargs"} == {k: v for k, v in thesis.items() if k != "policy_kwargs"}
    assert hp.kwargs["policy_kwargs"] == thesis["policy_kwargs"]


def test_an_entry_becomes_constructor_keywords_as_rl_zoo3_reads_it(tmp_path: Path) -> None:
    hp = hyperparams("td3", "lookout/PatternBase-v0", tiny_file(tmp_path, "td3"))
    kwargs = hp.algo_kwargs(4)
    assert kwargs["action_noise"]._sigma.shape == (4,)
    assert hyperparams("sac", "x", tiny_file(tmp_path, "sac")).kwargs["train_freq"] == (1, "step")
    schedule = hyperparams("a2c", "x", tiny_file(tmp_path, "a2c")).kwargs["learning_rate"]
    assert schedule(1.0) == pytest.approx(7e-4) and schedule(0.5) == pytest.approx(3.5e-4)


def test_wrappers_and_bad_entries_are_refused_by_name(tmp_path: Path) -> None:
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump({"default": {"policy": "MlpPolicy", "normalize": True, "frame_stack": 4}}))
    with pytest.raises(AlgoError, match="normalize, frame_stack .* lookout train does not wrap the env"):
        hyperparams("ppo", "lookout/PatternBase-v0", path)
    path.write_text(yaml.safe_dump({"lookout/Other-v0": {"policy": "MlpPolicy"}}))
    with pytest.raises(ValueError, match="no entry for 'lookout/PatternBase-v0' and no 'default'"):
        hyperparams("ppo", "lookout/PatternBase-v0", path)
    path.write_text(yaml.safe_dump({"default": {"policy": "MlpPolicy", "learning_rate": "exp_1e-3"}}))
    with pytest.raises(AlgoError, match="neither a number nor a schedule"):
        hyperparams("ppo", "x", path)
    with pytest.raises(AlgoError, match="unknown algorithm 'dqn'"):
        algo("dqn")


def test_a_bad_file_is_a_clean_command_error(tmp_path: Path, capsys) -> None:
    path = tmp_path / "bad.yml"
    path.write_text(yaml.safe_dump({"default": {"policy": "MlpPolicy", "normalize": True}}))
    assert run(TrainArgs(algo="a2c", hyperparams=path, runs_dir=tmp_path, local_workers=0)) == 2
    assert "does not wrap the env" in capsys.readouterr().err


# --------------------------------------------------------------------------- on a worker
@pytest.mark.worker
@pytest.mark.parametrize("name", sorted(set(ALGOS) - {"ppo"}))
def test_each_algorithm_trains_resumes_evaluates_and_exports(name: str, worker, tmp_path: Path) -> None:
    from lookout.commands.evaluate import EvalArgs, evaluate
    from lookout.commands.export import ExportError, export

    w = worker(capacity=8)
    common = dict(
        env="position_base", envs=2, algo=name, hyperparams=tiny_file(tmp_path, name), namespace=worker.namespace,
        connect=[w.endpoint], local_workers=0, env_overrides=SHORT, runs_dir=tmp_path / "runs", progress=False,
        checkpoint_every=128, device="cpu",
    )
    run_dir = train(TrainArgs(steps=256, run_name="first", **common))
    record = json.loads((run_dir / "run.json").read_text())
    assert record["status"] == "done" and record["args"]["algo"] == name
    assert record["hyperparams"]["source"].endswith(f"{name}.yml")
    checkpoints = sorted((run_dir / "checkpoints").glob(f"{name}_*_steps.zip"))
    assert checkpoints, "checkpoints are named after the algorithm"
    if algo(name).off_policy:
        assert (run_dir / "replay_buffer.pkl").is_file()
        assert sorted((run_dir / "checkpoints").glob(f"{name}_replay_buffer_*_steps.pkl"))
    resumed = train(TrainArgs(steps=128, run_name="resumed", resume=run_dir / "model.zip", **common))
    assert json.loads((resumed / "run.json").read_text())["num_timesteps"] == 256 + 128
    with pytest.raises(AlgoError, match=f"trained with --algo {name}"):
        train(TrainArgs(steps=64, run_name="wrong", resume=run_dir / "model.zip", **{**common, "algo": "ppo", "hyperparams": None}))

    result = evaluate(EvalArgs(model=run_dir, episodes=2, seed=3, namespace=worker.namespace, connect=[w.endpoint], local_workers=0))
    assert [g["length"] for g in result["games"]] == [40, 40]

    out = tmp_path / f"{name}.onnx"
    if algo(name).recurrent:
        with pytest.raises(ExportError, match="LSTM state"):
            export(run_dir, out)
    else:
        exported = export(run_dir, out)
        assert exported.metadata["lookout.algo"] == name
        assert exported.max_abs_diff["action"] <= 1e-5
