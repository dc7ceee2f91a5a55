"""Test models for the deploy crate, made with the real exporter (``lookout.export``).

Usage: ``make_models.py SPECS.json OUT_DIR``. ``SPECS.json`` maps a model name to the env spec a
worker would send for it (the Rust test builds it from the sim library). For every name this
writes, in ``OUT_DIR``:

- ``<name>/run.json`` and ``<name>/model.zip``: a run folder with a 64-64 ReLU PPO (the thesis
  network) on a stand-in env with the spec's spaces; its action means reach beyond [-1, 1], and
  its action std is ``ACTION_STD`` (spread over the dimensions, as a trained policy's narrows);
- ``<name>.onnx``: ``lookout.export.export`` of that run;
- ``<name>.parity.json``: 32 random observations with the outputs of torch
  (``model.predict(deterministic=True)``, ``predict_values``, the Gaussian's mean) and of
  onnxruntime on them.

Then two broken models for the refusal tests: ``mislabelled.onnx`` (``position_base``'s graph
whose metadata names preset ``velocity_base``) and ``tampered.onnx`` (``position_history``'s
graph whose metadata claims ``position_base``'s 18 observation values).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import onnx
import onnxruntime
import torch
from gymnasium import spaces
from stable_baselines3 import PPO

from lookout.commands.export import OUTPUTS, export, random_observations, torch_action_mean, torch_outputs

PARITY_SAMPLES = 32
#: The smallest and largest std of the models' Gaussians (geometric steps between them).
ACTION_STD = (0.1, 0.3)


class SpacesOnly(gym.Env):
    """Random observations in the given spaces: enough to build and save a PPO model."""

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Box) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


def spaces_of(spec: dict) -> tuple[spaces.Space, spaces.Box]:
    vec = spaces.Box(0.0, 1.0, (spec["obs_dim"],), np.float32)
    obs = vec if spec["map_shape"] is None else spaces.Dict({"vec": vec, "map": spaces.Box(0, 255, tuple(spec["map_shape"]), np.uint8)})
    return obs, spaces.Box(spec["action_low"], spec["action_high"], (spec["action_dim"],), np.float32)


def make_run(folder: Path, spec: dict, seed: int) -> PPO:
    obs_space, action_space = spaces_of(spec)
    policy = "MultiInputPolicy" if isinstance(obs_space, spaces.Dict) else "MlpPolicy"
    kwargs = dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.ReLU)
    model = PPO(policy, SpacesOnly(obs_space, action_space), n_steps=8, batch_size=8, seed=seed, device="cpu", policy_kwargs=kwargs)
    with torch.no_grad():
        model.policy.action_net.weight.mul_(300.0)
        model.policy.log_std.copy_(torch.log(torch.as_tensor(np.geomspace(*ACTION_STD, spec["action_dim"]))))
    folder.mkdir(parents=True, exist_ok=True)
    model.save(folder / "model.zip")
    record = {"args": {"env": spec["preset"], "profile": spec["profile"], "seed": seed}, "env_spec": spec}
    (folder / "run.json").write_text(json.dumps(record))
    return model


def parity(model: PPO, path: Path, seed: int) -> dict:
    obs = random_observations(model.observation_space, PARITY_SAMPLES, seed)
    feeds = {"obs": obs} if isinstance(obs, np.ndarray) else obs
    ort_action, ort_value, ort_mean = onnxruntime.InferenceSession(str(path)).run(list(OUTPUTS), feeds)
    torch_action, torch_value = torch_outputs(model, obs)
    flat = lambda a: np.asarray(a).reshape(PARITY_SAMPLES, -1).tolist()  # noqa: E731
    return {
        "inputs": {name: flat(x) for name, x in feeds.items()},
        "torch": {"action": flat(torch_action), "value": flat(torch_value), "action_mean": flat(torch_action_mean(model, obs))},
        "onnxruntime": {"action": flat(ort_action), "value": flat(ort_value), "action_mean": flat(ort_mean)},
    }


def relabel(source: Path, target: Path, changes: dict[str, str]) -> None:
    graph = onnx.load(str(source))
    for prop in graph.metadata_props:
        if changes.get(prop.key) is not None:
            prop.value = changes[prop.key]
    onnx.save(graph, str(target))


def main(specs_path: str, out_dir: str) -> int:
    specs = json.loads(Path(specs_path).read_text())
    out = Path(out_dir)
    for seed, (name, spec) in enumerate(specs.items()):
        model = make_run(out / name, spec, seed)
        path = export(out / name, out / f"{name}.onnx", samples=64).path
        (out / f"{name}.parity.json").write_text(json.dumps(parity(model, path, seed + 100)))
    relabel(out / "position_base.onnx", out / "mislabelled.onnx", {"lookout.preset": "velocity_base"})
    base = specs["position_base"]
    relabel(
        out / "position_history.onnx",
        out / "tampered.onnx",
        {
            "lookout.preset": "position_base",
            "lookout.obs_dim": str(base["obs_dim"]),
            "lookout.obs_parts": json.dumps(base["obs_parts"]),
            "lookout.config_toml": base["config_toml"],
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
