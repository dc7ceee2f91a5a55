"""``lookout.commands.export``: parity with torch, the recorded metadata, Dict observations, refusals,
and the sampled policy (``action_mean`` and ``lookout.action_std`` against SB3's distribution).

Checkpoints come from PPO models built on stand-in gymnasium envs with the spaces a worker's
``EnvSpec`` gives (no worker needed), saved with a ``run.json`` shaped as ``lookout train``
writes it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

onnx = pytest.importorskip("onnx")
PPO = pytest.importorskip("stable_baselines3").PPO

from lookout.commands.algos import AlgoError  # noqa: E402
from lookout.commands.export import ExportArgs, ExportError, export, random_observations, run_export, torch_outputs  # noqa: E402
from lookout import wire  # noqa: E402

#: ``pattern_base``'s observation parts (``sim-server/sim/src/observation.rs``).
PATTERN_BASE_PARTS = [
    {"name": "base_position", "dims": 2},
    {"name": "base_heading", "dims": 2},
    {"name": "neck_joints", "dims": 2},
    {"name": "ball", "dims": 3},
    {"name": "robots", "dims": 9},
]


class SpacesOnly(gym.Env):
    """An env with given spaces whose steps are random: enough to build and save a PPO model."""

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Box) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def spec(preset: str = "pattern_base", map_shape=None, action_dim: int = 4) -> dict:
    return {
        "preset": preset,
        "profile": "default",
        "obs_dim": 18,
        "obs_parts": PATTERN_BASE_PARTS,
        "map_shape": map_shape,
        "action_dim": action_dim,
        "action_low": -1.0,
        "action_high": 1.0,
        "episode_steps": 4000,
        "dt_s": 0.1,
    }


def make_run(folder: Path, obs_space: spaces.Space, env_spec: dict | None, action_dim: int = 4) -> Path:
    """A run folder: ``model.zip`` of a 64-64 ReLU PPO (the thesis network) whose action means
    reach beyond [-1, 1] (so the clip matters), and ``run.json`` with ``env_spec``."""
    policy = "MultiInputPolicy" if isinstance(obs_space, spaces.Dict) else "MlpPolicy"
    env = SpacesOnly(obs_space, spaces.Box(-1.0, 1.0, (action_dim,), np.float32))
    kwargs = dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.ReLU)
    model = PPO(policy, env, n_steps=8, batch_size=8, seed=1, device="cpu", policy_kwargs=kwargs)
    with torch.no_grad():
        model.policy.action_net.weight.mul_(300.0)
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / "model.zip")
    if env_spec is not None:
        record = {"args": {"env": env_spec["preset"], "profile": "default", "seed": 1}, "env_spec": env_spec}
        (folder / "run.json").write_text(json.dumps(record))
    return folder


VEC = spaces.Box(0.0, 1.0, (18,), np.float32)


@pytest.fixture
def vec_run(tmp_path: Path) -> Path:
    return make_run(tmp_path / "run", VEC, spec())


def test_export_matches_predict_and_records_the_metadata(vec_run: Path, tmp_path: Path) -> None:
    result = export(vec_run, tmp_path / "policy.onnx")
    assert result.checker == "onnxruntime"
    assert max(result.max_abs_diff.values()) <= 1e-5
    graph = onnx.load(str(result.path))
    meta = {p.key: p.value for p in graph.metadata_props}
    assert meta["lookout.preset"] == "pattern_base"
    assert meta["lookout.profile"] == "default"
    assert meta["lookout.obs_dim"] == "18"
    assert json.loads(meta["lookout.obs_parts"]) == PATTERN_BASE_PARTS
    assert json.loads(meta["lookout.map_shape"]) is None
    assert (meta["lookout.action_dim"], meta["lookout.action_low"], meta["lookout.action_high"]) == ("4", "-1.0", "1.0")
    assert meta["lookout.protocol_version"] == str(wire.PROTOCOL_VERSION)
    assert meta["lookout.dt_s"] == "0.1"
    assert json.loads(meta["lookout.inputs"]) == ["obs"]
    assert json.loads(meta["lookout.outputs"]) == [o.name for o in graph.graph.output] == ["action", "value", "action_mean"]
    assert meta["lookout.export_format"] == "2"
    assert json.loads(meta["lookout.action_std"]) == [1.0] * 4, "a fresh PPO's log_std is 0"
    assert graph.opset_import[0].version >= 17
    batch = graph.graph.input[0].type.tensor_type.shape.dim[0]
    assert batch.dim_param, "the batch dimension is dynamic"


def test_exported_actions_are_the_clipped_mean(vec_run: Path, tmp_path: Path) -> None:
    import onnxruntime

    path = export(vec_run, tmp_path / "policy.onnx").path
    model = PPO.load(vec_run / "model.zip", device="cpu")
    obs = random_observations(VEC, 64, seed=5)
    action, value = onnxruntime.InferenceSession(str(path)).run(["action", "value"], {"obs": obs})
    want_action, want_value = torch_outputs(model, obs)
    np.testing.assert_allclose(action, want_action, atol=1e-5, rtol=0)
    np.testing.assert_allclose(value, want_value, atol=1e-5, rtol=0)
    assert np.any(np.abs(action) == 1.0), "some means lie beyond the bounds and are clipped"
    assert np.all(np.abs(action) <= 1.0)


def test_the_action_mean_and_std_are_sb3s_gaussian_and_sample_as_predict(tmp_path: Path) -> None:
    """``action_mean`` is the unclipped mean of ``get_distribution``, ``lookout.action_std`` its
    std, and ``clip(action_mean + action_std * eps)`` with torch's own noise ``eps`` is exactly
    ``model.predict(obs, deterministic=False)``."""
    import onnxruntime

    run = make_run(tmp_path / "run", VEC, spec())
    model = PPO.load(run / "model.zip", device="cpu")
    with torch.no_grad():
        model.policy.log_std.copy_(torch.tensor([-1.5, -0.5, 0.0, 0.4]))
    model.save(run / "model.zip")
    result = export(run, tmp_path / "policy.onnx")
    assert result.max_abs_diff["action_mean"] <= 1e-5
    std = np.asarray(json.loads(result.metadata["lookout.action_std"]), np.float32)
    obs = random_observations(VEC, 128, seed=9)
    action, _, mean = onnxruntime.InferenceSession(str(result.path)).run(None, {"obs": obs})
    with torch.no_grad():
        gaussian = model.policy.get_distribution(model.policy.obs_to_tensor(obs)[0]).distribution
    np.testing.assert_allclose(mean, gaussian.mean.numpy(), atol=1e-5, rtol=0)
    np.testing.assert_allclose(np.broadcast_to(std, mean.shape), gaussian.stddev.numpy(), atol=0, rtol=1e-6)
    np.testing.assert_array_equal(action, np.clip(mean, -1.0, 1.0))
    assert np.mean(np.abs(mean) > 1.0) > 0.1, "many means lie outside the box, so the unclipped mean matters"
    torch.manual_seed(4)
    sampled, _ = model.predict(obs, deterministic=False)
    torch.manual_seed(4)
    eps = torch.empty(mean.shape).normal_().numpy()
    np.testing.assert_allclose(np.clip(mean + std * eps, -1.0, 1.0), sampled, atol=2e-5, rtol=0)
    assert not np.allclose(sampled, action), "the samples are not the mean"


def test_a_gsde_policy_exports_its_mean_and_no_std(tmp_path: Path) -> None:
    env = SpacesOnly(VEC, spaces.Box(-1.0, 1.0, (4,), np.float32))
    model = PPO("MlpPolicy", env, use_sde=True, n_steps=8, batch_size=8, seed=1, device="cpu")
    result = export(_run_of(tmp_path, "ppo", model), tmp_path / "gsde.onnx", samples=64)
    assert json.loads(result.metadata["lookout.action_std"]) is None
    assert result.max_abs_diff["action_mean"] <= 1e-5 and result.max_abs_diff["action"] <= 1e-5


def test_a_std_that_is_not_finite_is_refused_before_writing(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run", VEC, spec())
    model = PPO.load(run / "model.zip", device="cpu")
    with torch.no_grad():
        model.policy.log_std[2] = float("nan")
    model.save(run / "model.zip")
    with pytest.raises(AlgoError, match=r"action std exp\(log_std\) is \[1.0, 1.0, nan, 1.0\]"):
        export(run, tmp_path / "policy.onnx")
    assert not (tmp_path / "policy.onnx").exists()


def test_dict_observations_export_with_both_inputs(tmp_path: Path) -> None:
    map_space = spaces.Box(0, 255, (2, 60, 90), np.uint8)
    run = make_run(tmp_path / "run", spaces.Dict({"vec": VEC, "map": map_space}), spec("pattern_base_maps", [2, 60, 90]))
    result = export(run, tmp_path / "maps.onnx", samples=32)
    assert max(result.max_abs_diff.values()) <= 1e-5
    graph = onnx.load(str(result.path))
    inputs = {i.name: i.type.tensor_type.elem_type for i in graph.graph.input}
    assert inputs == {"map": onnx.TensorProto.UINT8, "vec": onnx.TensorProto.FLOAT}
    meta = {p.key: p.value for p in graph.metadata_props}
    assert json.loads(meta["lookout.map_shape"]) == [2, 60, 90]


def test_onnx_reference_checks_when_onnxruntime_is_missing(vec_run: Path, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    result = export(vec_run, tmp_path / "policy.onnx", samples=16)
    assert result.checker == "onnx.reference"


def test_a_parity_failure_is_loud_and_leaves_no_file(vec_run: Path, tmp_path: Path, monkeypatch) -> None:
    import lookout.commands.export as export_module

    def off_by_a_bit(model, obs):
        action, value = torch_outputs(model, obs)
        return action, value + 1e-3

    monkeypatch.setattr(export_module, "torch_outputs", off_by_a_bit)
    out = tmp_path / "policy.onnx"
    with pytest.raises(ExportError, match="does not match torch"):
        export(vec_run, out)
    assert not out.exists()


def test_checkpoint_inside_the_run_finds_run_json(vec_run: Path, tmp_path: Path) -> None:
    (vec_run / "checkpoints").mkdir()
    (vec_run / "model.zip").rename(vec_run / "checkpoints" / "ppo_100_steps.zip")
    from_folder = export(vec_run, tmp_path / "a.onnx", samples=8)
    from_file = export(vec_run / "checkpoints" / "ppo_100_steps.zip", tmp_path / "b.onnx", samples=8)
    assert from_folder.metadata["lookout.preset"] == from_file.metadata["lookout.preset"] == "pattern_base"


def test_a_spec_that_disagrees_with_the_checkpoint_is_refused(tmp_path: Path) -> None:
    wrong = dict(spec(), obs_dim=22, obs_parts=PATTERN_BASE_PARTS + [{"name": "neck_history", "dims": 2}, {"name": "action_history", "dims": 2}])
    run = make_run(tmp_path / "run", VEC, wrong)
    with pytest.raises(ExportError, match=r"observes \(18,\) floats, the env spec says \(22,\)"):
        export(run, tmp_path / "policy.onnx")


def test_missing_spec_and_inconsistent_parts_are_named(tmp_path: Path) -> None:
    bare = make_run(tmp_path / "bare", VEC, None)
    with pytest.raises(ExportError, match="no run.json"):
        export(bare, tmp_path / "policy.onnx")
    result = export(bare, tmp_path / "policy.onnx", env_spec=spec(), samples=8)
    assert result.metadata["lookout.obs_dim"] == "18"
    with pytest.raises(ExportError, match="add up to 18 values, but obs_dim is 19"):
        export(bare, tmp_path / "policy.onnx", env_spec=dict(spec(), obs_dim=19))
    with pytest.raises(ExportError, match="lacks obs_parts"):
        export(bare, tmp_path / "policy.onnx", env_spec={"preset": "x", "obs_dim": 18, "action_dim": 4})


def test_cli_entry_point_reports_success_and_errors(vec_run: Path, tmp_path: Path, capsys) -> None:
    assert run_export(ExportArgs(run=vec_run, out=tmp_path / "p.onnx", samples=8)) == 0
    assert "wrote" in capsys.readouterr().out
    assert run_export(ExportArgs(run=tmp_path / "nowhere", out=tmp_path / "q.onnx")) == 1
    assert "does not exist" in capsys.readouterr().err


def test_large_values_export_with_the_defaults(tmp_path: Path) -> None:
    """As after real training (returns in the thousands): float32 rounding of the value head
    alone exceeds 1e-5 absolute, and the defaults still accept it (value relative to |value|)."""
    run = make_run(tmp_path / "run", VEC, spec())
    model = PPO.load(run / "model.zip", device="cpu")
    with torch.no_grad():
        model.policy.value_net.weight.mul_(4000.0)
        model.policy.value_net.bias.fill_(3000.0)
    model.save(run / "model.zip")
    result = export(run, tmp_path / "policy.onnx")
    obs = random_observations(VEC, 256, seed=0)
    _, values = torch_outputs(model, obs)
    assert np.min(np.abs(values)) > 1000.0, "the values are large"
    assert result.max_abs_diff["action"] <= 1e-5
    assert result.max_abs_diff["value_rel"] <= 1e-5
    print(f"large values: max |diff| {result.max_abs_diff}")


def _run_of(tmp_path: Path, algo_name: str, model) -> Path:
    folder = tmp_path / algo_name
    folder.mkdir()
    model.save(folder / "model.zip")
    record = {"args": {"env": "pattern_base", "profile": "default", "seed": 1, "algo": algo_name}, "env_spec": spec()}
    (folder / "run.json").write_text(json.dumps(record))
    return folder


@pytest.mark.parametrize("algo_name", ["a2c", "sac", "td3", "tqc"])
def test_every_feed_forward_algorithm_exports(algo_name: str, tmp_path: Path) -> None:
    from lookout.commands.algos import algo

    env = SpacesOnly(VEC, spaces.Box(-1.0, 1.0, (4,), np.float32))
    kwargs = {"buffer_size": 100} if algo(algo_name).off_policy else {}
    model = algo(algo_name).load_class()("MlpPolicy", env, seed=1, device="cpu", **kwargs)
    result = export(_run_of(tmp_path, algo_name, model), tmp_path / f"{algo_name}.onnx", samples=64)
    assert result.max_abs_diff["action"] <= 1e-5 and result.max_abs_diff["value_rel"] <= 1e-5
    assert result.metadata["lookout.algo"] == algo_name
    assert result.metadata["lookout.value_output"] == algo(algo_name).value_output
    assert result.max_abs_diff["action_mean"] <= 1e-5
    std = json.loads(result.metadata["lookout.action_std"])
    if algo(algo_name).off_policy:
        assert std is None, "no state-independent Gaussian: sampling is not offered"
    else:
        assert std == [1.0] * 4


def test_a_recurrent_policy_is_refused_naming_its_state(tmp_path: Path) -> None:
    from sb3_contrib import RecurrentPPO

    env = SpacesOnly(VEC, spaces.Box(-1.0, 1.0, (4,), np.float32))
    run = _run_of(tmp_path, "ppo_lstm", RecurrentPPO("MlpLstmPolicy", env, n_steps=8, batch_size=8, device="cpu"))
    with pytest.raises(ExportError, match="LSTM state .* lookout-deploy does not feed"):
        export(run, tmp_path / "lstm.onnx")
    assert not (tmp_path / "lstm.onnx").exists()
