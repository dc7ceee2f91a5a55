"""``lookout export``: an SB3 checkpoint as one ONNX file that ``lookout-deploy`` runs in Rust.

The exported graph is the policy's action (its clipped mean and the unclipped mean) and the
value head, for the algorithm the run was trained with (``run.json``'s ``args.algo``, PPO when
absent; see :mod:`lookout.commands.algos`): PPO, A2C, TRPO (the value is V(s)), SAC, TD3, TQC
(the value is the critics' estimate of Q(s, pi(s))). RecurrentPPO is refused: its policy carries
an LSTM state between steps, which the graph would take and return as extra inputs and outputs,
and ``lookout-deploy`` feeds observations only.

| input | dtype | shape | when |
|---|---|---|---|
| ``obs`` | float32 | ``(batch, obs_dim)`` | vector observation (``Box``, ``MlpPolicy``) |
| ``map``, ``vec`` | uint8, float32 | ``(batch, C, R, W)``, ``(batch, obs_dim)`` | ``*_maps`` presets (``Dict``, ``MultiInputPolicy``) |

| output | dtype | shape | value |
|---|---|---|---|
| ``action`` | float32 | ``(batch, action_dim)`` | ``clip(mean, action_low, action_high)`` |
| ``value`` | float32 | ``(batch, 1)`` | the critic's value (``lookout.value_output``) |
| ``action_mean`` | float32 | ``(batch, action_dim)`` | ``mean``, not clipped |

``action`` is exactly what ``model.predict(obs, deterministic=True)`` returns: the Gaussian's
mean (SAC, TQC: its tanh, rescaled to the box; TD3: the actor's output), clipped to the action
space as SB3 clips it before the env sees it (the clip is in the graph, so a runtime cannot
forget it). ``action_mean`` is that mean before the clip (PPO, A2C, TRPO: the Gaussian's mean,
``policy.get_distribution(obs).distribution.mean``, which leaves the box for a trained policy's
more decided observations; SAC, TD3, TQC: the rescaled action, inside the box up to rounding).
With ``lookout.action_std`` (PPO, A2C, TRPO with a state-independent ``DiagGaussian``) a runtime
plays ``model.predict(obs, deterministic=False)``: ``clip(action_mean + action_std * N(0, 1))``
per dimension. Observation preprocessing (``map / 255``) is in the graph too. The batch
dimension is dynamic; opset 17.

The model's ``metadata_props`` record what the deploy runtime checks against the simulation's
preset before it runs the model (all values are strings):

| key | value |
|---|---|
| ``lookout.export_format`` | ``"2"``, the version of this table (``"1"`` had no ``action_mean`` and no ``lookout.action_std``) |
| ``lookout.preset``, ``lookout.profile`` | the simulation preset and profile of the run |
| ``lookout.obs_dim`` | floats in the vector observation |
| ``lookout.obs_parts`` | JSON ``[{"name": "base_position", "dims": 2}, ...]`` in order |
| ``lookout.map_shape`` | JSON ``[C, R, W]`` or ``null`` |
| ``lookout.action_dim``, ``lookout.action_low``, ``lookout.action_high`` | the action ``Box`` |
| ``lookout.action_output`` | ``"clip(mean)"``: ``action`` is the clipped mean |
| ``lookout.action_std`` | JSON list of the Gaussian's per-dimension std ``exp(log_std)`` (in action units, each finite and > 0), or ``null`` when the policy has no state-independent Gaussian (gSDE, SAC, TD3, TQC): then only the mean can be played |
| ``lookout.algo``, ``lookout.value_output`` | the algorithm (rl-zoo3's name) and what ``value`` is (``"V(s)"``, ``"min Q(s, pi(s))"``, ...) |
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
deterministic=True)``, the action before the clip (:func:`torch_action_mean`) and the critic:
an action or an ``action_mean`` further than ``atol`` (1e-5) from torch's, or a value further
than ``atol + value_rtol * |value|`` (``value_rtol`` 1e-5, about 80 float32 ulps: returns in the
thousands differ by float32 rounding alone) is an :class:`ExportError`, and the file is removed.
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

from lookout.commands.algos import Algo, AlgoError, action_std, algo_of_record
from lookout.commands.options import Command, option
from lookout.commands.extras import ExtraMissing, optional_import
from lookout.commands.runs import RunError, resolve_checkpoint
from lookout.wire.errors import LookoutError

log = logging.getLogger("lookout.export")

#: Version of the metadata table above; ``lookout-deploy`` refuses formats it does not know.
EXPORT_FORMAT = "2"
#: What the ``action`` output is (``lookout.action_output``): the mean, clipped to the action box.
ACTION_OUTPUT = "clip(mean)"
#: The graph's outputs, in order (``lookout.outputs``).
OUTPUTS = ("action", "value", "action_mean")
#: The ONNX opset of the exported graph.
OPSET = 17
#: Largest allowed |ONNX - torch| of an action (bounded by the box), and the value's floor.
PARITY_ATOL = 1e-5
#: Largest allowed |ONNX - torch| of a value relative to its magnitude (float32 rounding grows with it).
PARITY_VALUE_RTOL = 1e-5
#: The spec keys an export cannot do without.
REQUIRED_SPEC_KEYS = ("preset", "obs_parts", "obs_dim", "action_dim")


class ExportError(LookoutError):
    """The checkpoint cannot be exported, or the exported file does not match torch."""


@dataclass
class ExportArgs:
    """Arguments of ``lookout export``."""

    run: Path = option(positional=True)
    """Run folder (its model.zip and run.json) or a checkpoint .zip."""
    out: Path = option(Path("policy.onnx"))
    """Where the ONNX file goes."""
    samples: int = option(256)
    """Random observations of the parity check."""
    atol: float = option(PARITY_ATOL)
    """Largest accepted |onnx - torch| of an action (and the value's floor)."""
    value_rtol: float = option(PARITY_VALUE_RTOL)
    """Largest accepted |onnx - torch| of a value, relative to |value|."""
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
    """Largest |ONNX - torch| per output over the parity observations (``value_rel``: of the
    value relative to max(|value|, 1))."""


# --------------------------------------------------------------------------- inputs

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
def _exportable_policy(model, algorithm: Algo, input_names: list[str]):
    """A torch module ``(*inputs) -> (action, value, action_mean)``: SB3's deterministic
    predict, the algorithm's critic and the mean before the clip; raises for a recurrent
    policy, naming why."""
    if algorithm.recurrent:
        raise ExportError(
            f"cannot export a {algorithm.cls} ({algorithm.name}) policy: it carries an LSTM state from step to step, "
            "so the graph would need hidden- and cell-state inputs and outputs that lookout-deploy does not feed "
            "(it runs observation -> action); evaluate it with `lookout eval`, or train a feed-forward algorithm"
        )
    if algorithm.off_policy:
        return _off_policy_graph(model.policy, input_names)
    return _actor_critic_graph(model.policy, input_names)


def critic_value(policy, obs, scaled_action):
    """An off-policy critic's value of ``scaled_action`` (in [-1, 1]): the minimum over SAC's and
    TD3's Q-networks, the mean over TQC's quantiles of every critic."""
    import torch

    q = policy.critic(obs, scaled_action)
    if isinstance(q, tuple):
        return torch.min(torch.cat(q, dim=1), dim=1, keepdim=True).values
    return q.mean(dim=(1, 2)).unsqueeze(1)


def _off_policy_graph(policy, input_names: list[str]):
    """SAC, TQC: tanh of the Gaussian's mean; TD3: the actor; rescaled to the box, clipped and
    (``action_mean``) not clipped."""
    import torch

    class DeterministicActor(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.policy = policy
            self.register_buffer("low", torch.as_tensor(policy.action_space.low, dtype=torch.float32))
            self.register_buffer("high", torch.as_tensor(policy.action_space.high, dtype=torch.float32))

        def forward(self, *inputs):
            obs = inputs[0] if input_names == ["obs"] else dict(zip(input_names, inputs))
            actor = self.policy.actor
            if hasattr(actor, "get_action_dist_params"):
                scaled = torch.tanh(actor.get_action_dist_params(obs)[0])
            else:
                scaled = actor(obs)
            action = self.low + 0.5 * (scaled + 1.0) * (self.high - self.low)
            return torch.max(torch.min(action, self.high), self.low), critic_value(self.policy, obs, scaled), action

    return DeterministicActor().eval()


def _actor_critic_graph(policy, input_names: list[str]):
    """PPO, A2C, TRPO: the Gaussian's mean, clipped, the value head, and the mean itself."""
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
            return torch.max(torch.min(mean, self.high), self.low), p.value_net(latent_vf), mean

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


def onnx_metadata(
    model, spec: Mapping, input_names: list[str], checkpoint: Path, record: Mapping | None, *, std: list[float] | None,
) -> dict[str, str]:
    """The ``metadata_props`` of the module docs for ``model`` (its ``action_space`` and
    ``num_timesteps``) exported from ``checkpoint`` with the env ``spec`` of :func:`env_spec_of`;
    ``std`` is :func:`action_std` of the model (``None``: sampling is not offered)."""
    import stable_baselines3
    import torch

    from lookout.version import __version__
    from lookout.wire import PROTOCOL_VERSION

    space = model.action_space
    algorithm = algo_of_record(record)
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
        "lookout.action_std": json.dumps(std),
        "lookout.algo": algorithm.name,
        "lookout.value_output": algorithm.value_output,
        "lookout.inputs": json.dumps(input_names),
        "lookout.outputs": json.dumps(list(OUTPUTS)),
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
    """``(name, run(feeds) -> [action, value, action_mean])`` with onnxruntime, else ``onnx.reference``."""
    try:
        import onnxruntime
    except ImportError:
        onnxruntime = None
    if onnxruntime is not None:
        session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        return "onnxruntime", lambda feeds: session.run(list(OUTPUTS), feeds)
    try:
        from onnx.reference import ReferenceEvaluator
    except ImportError as err:
        raise ExportError(
            "cannot check the exported file: neither onnxruntime nor onnx.reference is installed "
            "(pip install 'lookout[test]' or pip install onnxruntime)"
        ) from err
    evaluator = ReferenceEvaluator(str(path))
    return "onnx.reference", lambda feeds: evaluator.run(list(OUTPUTS), feeds)


def torch_outputs(model, obs) -> tuple[np.ndarray, np.ndarray]:
    """SB3's own answers: ``predict(obs, deterministic=True)`` and the critic's value
    (``predict_values``, or :func:`critic_value` of the deterministic action)."""
    import torch

    action, _ = model.predict(obs, deterministic=True)
    policy = model.policy
    obs_tensor, _ = policy.obs_to_tensor(obs)
    with torch.no_grad():
        if hasattr(policy, "predict_values"):
            value = policy.predict_values(obs_tensor)
        else:
            value = critic_value(policy, obs_tensor, policy._predict(obs_tensor, deterministic=True))
    return np.asarray(action, np.float32), value.cpu().numpy().astype(np.float32)


def torch_action_mean(model, obs) -> np.ndarray:
    """SB3's action before the clip: the Gaussian's mean ``get_distribution(obs).distribution.mean``
    for PPO, A2C and TRPO (DiagGaussian and gSDE), the rescaled ``_predict(obs, deterministic=True)``
    for SAC, TD3 and TQC."""
    import torch

    policy = model.policy
    obs_tensor, _ = policy.obs_to_tensor(obs)
    with torch.no_grad():
        if hasattr(policy, "get_distribution"):
            mean = policy.get_distribution(obs_tensor).distribution.mean
        else:
            mean = torch.as_tensor(policy.unscale_action(policy._predict(obs_tensor, deterministic=True).cpu().numpy()))
    return np.asarray(mean, np.float32)


def _check_parity(
    path: Path, model, input_names: list[str], samples: int, seed: int, atol: float, value_rtol: float,
) -> tuple[str, dict]:
    """Actions and action means within ``atol``; values within ``atol + value_rtol * |value|``;
    a batch of one as the batch's first row. Raises naming the largest differences."""
    obs = random_observations(model.observation_space, samples, seed)
    feeds = {"obs": obs} if input_names == ["obs"] else dict(obs)
    name, run = _runner(path)
    onnx_action, onnx_value, onnx_mean = run(feeds)
    want_action, want_value = torch_outputs(model, obs)
    want_mean = torch_action_mean(model, obs)
    first = {k: v[:1] for k, v in feeds.items()}
    one_action, one_value, one_mean = run(first)
    value_diff = np.abs(onnx_value - want_value)
    diffs = {
        "action": float(np.max(np.abs(onnx_action - want_action))),
        "action_mean": float(np.max(np.abs(onnx_mean - want_mean))),
        "value": float(np.max(value_diff)),
        "value_rel": float(np.max(value_diff / np.maximum(np.abs(want_value), 1.0))),
        "batch1_action": float(np.max(np.abs(one_action - onnx_action[:1]))),
        "batch1_action_mean": float(np.max(np.abs(one_mean - onnx_mean[:1]))),
    }
    problems = []
    for what, key in (("actions", "action"), ("action means", "action_mean")):
        worst = max(diffs[key], diffs[f"batch1_{key}"])
        if not (np.isfinite(worst) and worst <= atol):
            problems.append(f"{what} differ by up to {worst:.3g} (atol {atol:g})")
    for what, got, want in (("values", onnx_value, want_value), ("batch-of-one values", one_value, onnx_value[:1])):
        excess = np.abs(got - want) - (atol + value_rtol * np.abs(want))
        if not np.all(np.isfinite(got)) or np.any(excess > 0):
            worst = int(np.argmax(excess))
            problems.append(
                f"{what} differ by up to {float(np.abs(got - want).flat[worst]):.3g} at |value| {float(np.abs(want).flat[worst]):.3g} "
                f"(tolerance atol {atol:g} + value_rtol {value_rtol:g} x |value|)"
            )
    if problems:
        raise ExportError(
            f"the exported policy does not match torch ({name}, {samples} random observations): " + "; ".join(problems)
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
    value_rtol: float = PARITY_VALUE_RTOL,
    seed: int = 0,
) -> ExportResult:
    """Exports the checkpoint of a run folder (or a checkpoint ``.zip``) to ``out_path`` as ONNX,
    with the metadata of the module docs, and checks it against torch before returning.

    ``env_spec`` replaces the run record's ``env_spec`` (needed when there is no ``run.json``).
    Raises :class:`ExportError` with what is wrong: no spec, spaces that differ from the spec,
    an unsupported policy, an action std that is not finite and positive, or a parity failure
    (the file is then removed).
    """
    import torch

    onnx = optional_import("onnx", "lookout export")
    checkpoint, record = resolve_checkpoint(run_or_checkpoint)
    spec = env_spec_of(record, env_spec)
    algorithm = algo_of_record(record)
    model = algorithm.load_class().load(checkpoint, device="cpu")
    input_names = _input_names(model.observation_space)
    _check_spaces(model, spec, input_names)
    module = _exportable_policy(model, algorithm, input_names)
    std = action_std(model, algorithm)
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
            output_names=list(OUTPUTS),
            dynamic_axes={name: {0: "batch"} for name in [*input_names, *OUTPUTS]},
        )
    graph = onnx.load(str(out))
    metadata = onnx_metadata(model, spec, input_names, checkpoint, record, std=std)
    for key, value in metadata.items():
        graph.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(graph)
    onnx.save(graph, str(out))
    try:
        checker, diffs = _check_parity(out, model, input_names, samples, seed, atol, value_rtol)
    except BaseException:
        out.unlink(missing_ok=True)
        raise
    log.info(
        ">> [export] %s -> %s (%s, max |diff| action %.2g, action_mean %.2g, value %.2g = %.2g relative)",
        checkpoint, out, checker, diffs["action"], diffs["action_mean"], diffs["value"], diffs["value_rel"],
    )
    return ExportResult(path=out, metadata=metadata, checker=checker, max_abs_diff=diffs)


def run_export(args: ExportArgs) -> int:
    """``lookout export RUN --out FILE``: exports, prints a summary, returns the exit code."""
    try:
        result = export(args.run, args.out, samples=args.samples, atol=args.atol, value_rtol=args.value_rtol, seed=args.seed)
    except (ExportError, RunError, AlgoError, ExtraMissing) as err:
        print(f">> [export] error: {err}", file=sys.stderr)
        return 1
    meta = result.metadata
    print(
        f">> [export] wrote {result.path}: preset {meta['lookout.preset']} ({meta['lookout.profile']}), "
        f"{meta['lookout.obs_dim']} observation values -> {meta['lookout.action_dim']} actions; "
        f"{meta['lookout.algo']}, {'sampling offered' if meta['lookout.action_std'] != 'null' else 'mean only'}; "
        f"parity vs torch ({result.checker}): max |diff| action {result.max_abs_diff['action']:.2g}, "
        f"action_mean {result.max_abs_diff['action_mean']:.2g}, "
        f"value {result.max_abs_diff['value']:.2g} ({result.max_abs_diff['value_rel']:.2g} relative)"
    )
    return 0


COMMAND = Command("export", "export a trained policy to ONNX (checked against torch)", ExportArgs, run_export)
