"""``lookout export``: an SB3 PPO checkpoint as one ONNX file that ``lookout-deploy`` runs in Rust.

The exported graph is the deterministic policy and the value head:

| input | dtype | shape | when |
|---|---|---|---|
| ``obs`` | float32 | ``(batch, obs_dim)`` | vector observation (``Box``, ``MlpPolicy``) |
| ``map``, ``vec`` | uint8, float32 | ``(batch, C, R, W)``, ``(batch, obs_dim)`` | ``*_maps`` presets (``Dict``, ``MultiInputPolicy``) |

| output | dtype | shape | value |
|---|---|---|---|
| ``action`` | float32 | ``(batch, action_dim)`` | ``clip(mean, action_low, action_high)`` |
| ``value`` | float32 | ``(batch, 1)`` | the critic's state value |

``action`` is exactly what ``model.predict(obs, deterministic=True)`` returns: the Gaussian's
mean, clipped to the action space as SB3 clips it before the env sees it (the clip is in the
graph, so a runtime cannot forget it). Observation preprocessing (``map / 255``) is in the
graph too. The batch dimension is dynamic; opset 17.

The model's ``metadata_props`` record what the deploy runtime checks against the simulation's
preset before it runs the model (all values are strings):

| key | value |
|---|---|
| ``lookout.export_format`` | ``"1"``, the version of this table |
| ``lookout.preset``, ``lookout.profile`` | the simulation preset and profile of the run |
| ``lookout.obs_dim`` | floats in the vector observation |
| ``lookout.obs_parts`` | JSON ``[{"name": "base_position", "dims": 2}, ...]`` in order |
| ``lookout.map_shape`` | JSON ``[C, R, W]`` or ``null`` |
| ``lookout.action_dim``, ``lookout.action_low``, ``lookout.action_high`` | the action ``Box`` |
| ``lookout.action_output`` | ``"clip(mean)"``: ``action`` is the clipped mean |
| ``lookout.inputs``, ``lookout.outputs`` | JSON lists of the graph's input and output names |
| ``lookout.protocol_version`` | the wire protocol version of the learner that exported |
| ``lookout.dt_s``, ``lookout.config_toml`` | control period and resolved simulation config, when the run recorded them |
| ``lookout.source``, ``lookout.num_timesteps``, ``lookout.versions`` | provenance |

The spec comes from the run folder's ``run.json`` (key ``env_spec``, written by ``lookout train``
from the workers' ``EnvSpec``: ``preset``, ``profile``, ``obs_dim``, ``obs_parts``,
``map_shape``, ``action_dim``, ``action_low``, ``action_high``, ``dt_s``, ``config_toml``; at
least ``preset``, ``obs_parts``, ``obs_dim`` and ``action_dim`` must be there, ``profile`` falls
back to ``args.profile`` and then ``"default"``) or from the ``env_spec`` argument.

Before :func:`export` returns it runs the file on random observations with onnxruntime (or,
when that is not installed, ``onnx.reference``) and compares with ``model.predict(...,
deterministic=True)`` and ``policy.predict_values``: a difference above ``atol`` (1e-5) is an
:class:`ExportError`, and the file is removed.
"""

from __future__ import annotations

import json
import logging
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lookout.commands.options import Command, option
from lookout.wire.errors import LookoutError

log = logging.getLogger("lookout.export")

#: Version of the metadata table above; ``lookout-deploy`` refuses formats it does not know.
EXPORT_FORMAT = "1"
#: What the ``action`` output is (``lookout.action_output``): the mean, clipped to the action box.
ACTION_OUTPUT = "clip(mean)"
#: The ONNX opset of the exported graph.
OPSET = 17
#: Largest allowed difference between ONNX and torch outputs.
PARITY_ATOL = 1e-5
#: The spec keys an export cannot do without.
REQUIRED_SPEC_KEYS = ("preset", "obs_parts", "obs_dim", "action_dim")


class ExportError(LookoutError):
    """The checkpoint cannot be exported, or the exported file does not match torch."""


@dataclass
class ExportArgs:
    """Arguments of ``lookout export``."""

    run: Path = option(help="run folder (its model.zip) or a checkpoint .zip", positional=True)
    """A run folder (its ``model.zip`` and ``run.json``) or a checkpoint ``.zip``."""
    out: Path = option(Path("policy.onnx"))
    """Where the ONNX file goes."""
    samples: int = option(256, "random observations of the parity check")
    """Random observations of the parity check."""
    atol: float = option(PARITY_ATOL, "largest accepted |onnx - torch|")
    """Largest allowed |ONNX - torch| on any output."""
    seed: int = 0
    """Seed of the parity check's random observations."""


@dataclass
class ExportResult:
    """What :func:`export` wrote and how well it matched torch."""

    path: Path
    """The ONNX file."""
    metadata: dict[str, str]
    """Its ``metadata_props``."""
    checker: str
    """``"onnxruntime"`` or ``"onnx.reference"``."""
    max_abs_diff: dict[str, float] = field(default_factory=dict)
    """Largest |ONNX - torch| per output over the parity observations."""


# --------------------------------------------------------------------------- inputs
def resolve_checkpoint(run_or_checkpoint: str | Path) -> tuple[Path, dict | None]:
    """The checkpoint ``.zip`` and the run record (``run.json`` contents, or None).

    A folder means its ``model.zip`` (else its newest ``checkpoints/*.zip``); a file is the
    checkpoint, and ``run.json`` is looked for beside it and one folder up (``checkpoints/``).
    """
    path = Path(run_or_checkpoint)
    if path.is_dir():
        zips = sorted((path / "checkpoints").glob("*.zip"), key=lambda p: p.stat().st_mtime)
        checkpoint = path / "model.zip" if (path / "model.zip").is_file() else (zips[-1] if zips else None)
        if checkpoint is None:
            raise ExportError(f"{path} holds no model.zip and no checkpoints/*.zip: is it a run folder?")
        if checkpoint.parent != path:
            log.warning(">> [export] %s has no model.zip; exporting the newest checkpoint %s", path, checkpoint.name)
        search = [path]
    elif path.is_file():
        checkpoint, search = path, [path.parent, path.parent.parent]
    else:
        raise ExportError(f"{path} does not exist: pass a run folder or a checkpoint .zip")
    for folder in search:
        record = folder / "run.json"
        if record.is_file():
            try:
                return checkpoint, json.loads(record.read_text())
            except json.JSONDecodeError as err:
                raise ExportError(f"{record} is not valid JSON: {err}") from err
    return checkpoint, None


def env_spec_of(record: Mapping | None, override: Mapping | None = None) -> dict[str, Any]:
    """The env spec an export records: ``override`` or the run record's ``env_spec``, with
    ``profile`` defaulted from the run's arguments. Raises when required keys are missing."""
    spec = dict(override) if override is not None else dict((record or {}).get("env_spec") or {})
    if not spec:
        where = "the run has no run.json" if record is None else "run.json has no env_spec"
        raise ExportError(
            f"no env spec: {where}; pass env_spec={{'preset': ..., 'obs_parts': [...], 'obs_dim': ..., "
            "'action_dim': ...}} (what the workers' EnvSpec says)"
        )
    missing = [key for key in REQUIRED_SPEC_KEYS if spec.get(key) is None]
    if missing:
        raise ExportError(f"the env spec lacks {', '.join(missing)}; it has {', '.join(sorted(spec)) or 'nothing'}")
    spec.setdefault("profile", ((record or {}).get("args") or {}).get("profile") or "default")
    spec["obs_parts"] = [_part(p) for p in spec["obs_parts"]]
    total = sum(p["dims"] for p in spec["obs_parts"])
    if total != int(spec["obs_dim"]):
        raise ExportError(f"the env spec's obs_parts add up to {total} values, but obs_dim is {spec['obs_dim']}")
    return spec


def _part(part: Any) -> dict[str, Any]:
    """An observation part as ``{"name", "dims"}`` from a dict or a ``(name, dims)`` pair."""
    if isinstance(part, Mapping):
        return {"name": str(part["name"]), "dims": int(part["dims"])}
    name, dims = part
    return {"name": str(name), "dims": int(dims)}


# --------------------------------------------------------------------------- the graph
def _exportable_policy(policy, input_names: list[str]):
    """A torch module ``(*inputs) -> (action, value)`` equal to SB3's deterministic predict."""
    import torch
    from stable_baselines3.common.distributions import DiagGaussianDistribution, StateDependentNoiseDistribution
    from stable_baselines3.common.policies import BaseModel

    if not isinstance(policy.action_dist, (DiagGaussianDistribution, StateDependentNoiseDistribution)):
        raise ExportError(
            f"cannot export a policy with a {type(policy.action_dist).__name__}: lookout's action spaces are "
            "continuous Boxes (DiagGaussian or gSDE)"
        )
    if policy.squash_output:
        raise ExportError("cannot export a policy with squash_output=True (lookout trains without it)")

    class DeterministicPolicy(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.policy = policy
            self.register_buffer("low", torch.as_tensor(policy.action_space.low, dtype=torch.float32))
            self.register_buffer("high", torch.as_tensor(policy.action_space.high, dtype=torch.float32))

        def forward(self, *inputs):
            obs = inputs[0] if input_names == ["obs"] else dict(zip(input_names, inputs))
            p = self.policy
            latent_pi = p.mlp_extractor.forward_actor(BaseModel.extract_features(p, obs, p.pi_features_extractor))
            latent_vf = p.mlp_extractor.forward_critic(BaseModel.extract_features(p, obs, p.vf_features_extractor))
            mean = p.action_net(latent_pi)
            return torch.max(torch.min(mean, self.high), self.low), p.value_net(latent_vf)

    return DeterministicPolicy().eval()


def _input_names(observation_space) -> list[str]:
    from gymnasium import spaces

    if isinstance(observation_space, spaces.Box):
        return ["obs"]
    if isinstance(observation_space, spaces.Dict) and set(observation_space.spaces) == {"vec", "map"}:
        return list(observation_space.spaces)
    raise ExportError(
        f"cannot export observation space {observation_space}: expected a Box or a Dict of 'vec' and 'map'"
    )


def _check_spaces(model, spec: Mapping, input_names: list[str]) -> None:
    """The checkpoint's spaces must be the spec's; raises naming the difference."""
    obs_space = model.observation_space
    vec = obs_space if input_names == ["obs"] else obs_space["vec"]
    problems = []
    if vec.shape != (int(spec["obs_dim"]),):
        problems.append(f"the checkpoint observes {vec.shape} floats, the env spec says ({spec['obs_dim']},)")
    map_shape = spec.get("map_shape")
    model_map = None if input_names == ["obs"] else list(obs_space["map"].shape)
    if (list(map_shape) if map_shape is not None else None) != model_map:
        problems.append(f"the checkpoint's map is {model_map}, the env spec's {map_shape}")
    if model.action_space.shape != (int(spec["action_dim"]),):
        problems.append(f"the checkpoint acts with {model.action_space.shape}, the env spec says ({spec['action_dim']},)")
    if problems:
        raise ExportError("checkpoint and env spec disagree: " + "; ".join(problems))


def onnx_metadata(model, spec: Mapping, input_names: list[str], checkpoint: Path, record: Mapping | None) -> dict[str, str]:
    """The ``metadata_props`` of the module docs for ``model`` (its ``action_space`` and
    ``num_timesteps``) exported from ``checkpoint`` with the env ``spec`` of :func:`env_spec_of`."""
    import stable_baselines3
    import torch

    from lookout.version import __version__
    from lookout.wire.codec import PROTOCOL_VERSION

    space = model.action_space
    meta = {
        "lookout.export_format": EXPORT_FORMAT,
        "lookout.preset": str(spec["preset"]),
        "lookout.profile": str(spec["profile"]),
        "lookout.obs_dim": str(int(spec["obs_dim"])),
        "lookout.obs_parts": json.dumps(spec["obs_parts"]),
        "lookout.map_shape": json.dumps(list(spec["map_shape"]) if spec.get("map_shape") is not None else None),
        "lookout.action_dim": str(int(spec["action_dim"])),
        "lookout.action_low": repr(float(np.min(space.low))),
        "lookout.action_high": repr(float(np.max(space.high))),
        "lookout.action_output": ACTION_OUTPUT,
        "lookout.inputs": json.dumps(input_names),
        "lookout.outputs": json.dumps(["action", "value"]),
        "lookout.protocol_version": str(PROTOCOL_VERSION),
        "lookout.source": str(checkpoint),
        "lookout.num_timesteps": str(int(getattr(model, "num_timesteps", 0))),
        "lookout.versions": json.dumps(
            {"lookout": __version__, "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__}
        ),
    }
    for key in ("dt_s", "config_toml"):
        if spec.get(key) is not None:
            meta[f"lookout.{key}"] = str(spec[key])
    return meta


# --------------------------------------------------------------------------- parity
def random_observations(observation_space, count: int, seed: int) -> dict[str, np.ndarray] | np.ndarray:
    """``count`` observations inside the space (uniform), the first all-low and the second
    all-high, as SB3 takes them (an array, or a dict of arrays)."""
    from gymnasium import spaces

    rng = np.random.default_rng(seed)

    def draw(box: spaces.Box) -> np.ndarray:
        low, high = np.broadcast_to(box.low, box.shape), np.broadcast_to(box.high, box.shape)
        if np.issubdtype(box.dtype, np.integer):
            x = rng.integers(low, high, size=(count, *box.shape), endpoint=True)
        else:
            x = rng.uniform(low, high, size=(count, *box.shape))
        x[0], x[min(1, count - 1)] = low, high
        return x.astype(box.dtype)

    if isinstance(observation_space, spaces.Dict):
        return {key: draw(sub) for key, sub in observation_space.spaces.items()}
    return draw(observation_space)


def _runner(path: Path):
    """``(name, run(feeds) -> [action, value])`` with onnxruntime, else ``onnx.reference``."""
    try:
        import onnxruntime
    except ImportError:
        onnxruntime = None
    if onnxruntime is not None:
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        return "onnxruntime", lambda feeds: session.run(["action", "value"], feeds)
    try:
        from onnx.reference import ReferenceEvaluator
    except ImportError as err:
        raise ExportError(
            "cannot check the exported file: neither onnxruntime nor onnx.reference is installed "
            "(pip install 'lookout[test]' or pip install onnxruntime)"
        ) from err
    evaluator = ReferenceEvaluator(str(path))
    return "onnx.reference", lambda feeds: evaluator.run(["action", "value"], feeds)


def torch_outputs(model, obs) -> tuple[np.ndarray, np.ndarray]:
    """SB3's own answers: ``predict(obs, deterministic=True)`` and ``predict_values``."""
    import torch

    action, _ = model.predict(obs, deterministic=True)
    obs_tensor, _ = model.policy.obs_to_tensor(obs)
    with torch.no_grad():
        value = model.policy.predict_values(obs_tensor).cpu().numpy()
    return np.asarray(action, np.float32), value.astype(np.float32)


def _check_parity(path: Path, model, input_names: list[str], samples: int, seed: int, atol: float) -> tuple[str, dict]:
    obs = random_observations(model.observation_space, samples, seed)
    feeds = {"obs": obs} if input_names == ["obs"] else dict(obs)
    name, run = _runner(path)
    onnx_action, onnx_value = run(feeds)
    want_action, want_value = torch_outputs(model, obs)
    first = {k: v[:1] for k, v in feeds.items()}
    one_action, one_value = run(first)
    diffs = {
        "action": float(np.max(np.abs(onnx_action - want_action))),
        "value": float(np.max(np.abs(onnx_value - want_value))),
        "batch1": float(max(np.max(np.abs(one_action - onnx_action[:1])), np.max(np.abs(one_value - onnx_value[:1])))),
    }
    if not all(np.isfinite(v) and v <= atol for v in diffs.values()):
        raise ExportError(
            f"the exported policy does not match torch ({name}, {samples} random observations): "
            f"max |diff| {diffs} exceeds {atol}"
        )
    return name, diffs


# --------------------------------------------------------------------------- export
def export(
    run_or_checkpoint: str | Path,
    out_path: str | Path,
    *,
    env_spec: Mapping | None = None,
    samples: int = 256,
    atol: float = PARITY_ATOL,
    seed: int = 0,
) -> ExportResult:
    """Exports the checkpoint of a run folder (or a checkpoint ``.zip``) to ``out_path`` as ONNX,
    with the metadata of the module docs, and checks it against torch before returning.

    ``env_spec`` replaces the run record's ``env_spec`` (needed when there is no ``run.json``).
    Raises :class:`ExportError` with what is wrong: no spec, spaces that differ from the spec,
    an unsupported policy, or a parity failure (the file is then removed).
    """
    import onnx
    import torch
    from stable_baselines3 import PPO

    checkpoint, record = resolve_checkpoint(run_or_checkpoint)
    spec = env_spec_of(record, env_spec)
    model = PPO.load(checkpoint, device="cpu")
    input_names = _input_names(model.observation_space)
    _check_spaces(model, spec, input_names)
    module = _exportable_policy(model.policy, input_names)
    example = random_observations(model.observation_space, 1, seed)
    args = (torch.as_tensor(example),) if input_names == ["obs"] else tuple(torch.as_tensor(example[k]) for k in input_names)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            module,
            args,
            str(out),
            dynamo=False,
            opset_version=OPSET,
            input_names=input_names,
            output_names=["action", "value"],
            dynamic_axes={name: {0: "batch"} for name in [*input_names, "action", "value"]},
        )
    graph = onnx.load(str(out))
    metadata = onnx_metadata(model, spec, input_names, checkpoint, record)
    for key, value in metadata.items():
        graph.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(graph)
    onnx.save(graph, str(out))
    try:
        checker, diffs = _check_parity(out, model, input_names, samples, seed, atol)
    except BaseException:
        out.unlink(missing_ok=True)
        raise
    log.info(">> [export] %s -> %s (%s, max |diff| %.2g)", checkpoint, out, checker, max(diffs.values()))
    return ExportResult(path=out, metadata=metadata, checker=checker, max_abs_diff=diffs)


def run_export(args: ExportArgs) -> int:
    """``lookout export RUN --out FILE``: exports, prints a summary, returns the exit code."""
    try:
        result = export(args.run, args.out, samples=args.samples, atol=args.atol, seed=args.seed)
    except ExportError as err:
        print(f">> [export] error: {err}", file=sys.stderr)
        return 1
    meta = result.metadata
    print(
        f">> [export] wrote {result.path}: preset {meta['lookout.preset']} ({meta['lookout.profile']}), "
        f"{meta['lookout.obs_dim']} observation values -> {meta['lookout.action_dim']} actions; "
        f"parity vs torch ({result.checker}): max |diff| {max(result.max_abs_diff.values()):.2g}"
    )
    return 0


COMMAND = Command("export", "export a trained policy to ONNX (checked against torch)", ExportArgs, run_export)
