"""The algorithms of ``lookout train --algo``: Stable-Baselines3's and sb3-contrib's, under
rl-zoo3's names, with their hyperparameters read from rl-zoo3-format YAML files.

| ``--algo`` | class | kind | ``lookout export`` / ``lookout-deploy`` |
|---|---|---|---|
| ``ppo`` | ``stable_baselines3.PPO`` | on-policy | action = clip(mean), value = V(s) |
| ``a2c`` | ``stable_baselines3.A2C`` | on-policy | action = clip(mean), value = V(s) |
| ``trpo`` | ``sb3_contrib.TRPO`` | on-policy | action = clip(mean), value = V(s) |
| ``ppo_lstm`` | ``sb3_contrib.RecurrentPPO`` | on-policy, recurrent | refused: the LSTM state |
| ``sac`` | ``stable_baselines3.SAC`` | off-policy | action = squashed mean, value = min Q(s, pi(s)) |
| ``td3`` | ``stable_baselines3.TD3`` | off-policy | action = actor(s), value = min Q(s, pi(s)) |
| ``tqc`` | ``sb3_contrib.TQC`` | off-policy | action = squashed mean, value = mean quantile of Q(s, pi(s)) |

The hyperparameters of a run come from ``--hyperparams FILE`` (rl-zoo3's format: a mapping of
env ids, with ``default`` as the fallback) or from the file shipped in :mod:`lookout.zoo`;
``ppo`` without a file keeps the PPO presets of :mod:`lookout.commands.ppo_presets`
(``--preset``). The entry is turned into constructor keywords as rl-zoo3 does: ``policy``,
``n_envs`` (the default ``--envs``), ``policy_kwargs`` as a Python expression over ``nn`` and
``dict``, ``lin_<x>`` schedules, ``train_freq`` lists, ``noise_type``/``noise_std`` action noise.
``n_timesteps`` and ``env_kwargs`` describe rl-zoo3's run, not the algorithm: ``lookout train``
takes ``--steps`` and its own env flags instead. Keys that wrap the env (``normalize``,
``frame_stack``, ``env_wrapper``, ...) are refused by name: train those with rl-zoo3.
"""

from __future__ import annotations

import importlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: rl-zoo3 keys that describe the run rather than the algorithm; ``lookout train`` has flags for them.
RUN_KEYS = ("n_timesteps", "env_kwargs", "eval_env_kwargs")
#: rl-zoo3 keys that wrap the env or add callbacks, which ``lookout train`` does not apply.
WRAPPER_KEYS = ("normalize", "normalize_kwargs", "frame_stack", "env_wrapper", "vec_env_wrapper", "callback", "monitor_kwargs")


class AlgoError(ValueError):
    """An unknown algorithm, or hyperparameters that ``lookout train`` cannot apply."""


@dataclass(frozen=True)
class Algo:
    """One learning algorithm: where its class lives and what kind it is."""

    name: str
    """rl-zoo3's name, the ``--algo`` value."""
    module: str
    cls: str
    off_policy: bool = False
    """Learns from a replay buffer (checkpoints carry it; ``value`` is a Q estimate)."""
    recurrent: bool = False
    """Carries an LSTM state between steps."""
    value_output: str = "V(s)"
    """What an exported model's ``value`` output is."""

    def load_class(self):
        """The algorithm class (imports SB3 or sb3-contrib)."""
        try:
            return getattr(importlib.import_module(self.module), self.cls)
        except ImportError as err:
            raise AlgoError(f"--algo {self.name} needs {self.module}: pip install {self.module.replace('_', '-')} ({err})") from None


ALGOS = {
    a.name: a
    for a in (
        Algo("ppo", "stable_baselines3", "PPO"),
        Algo("a2c", "stable_baselines3", "A2C"),
        Algo("trpo", "sb3_contrib", "TRPO"),
        Algo("ppo_lstm", "sb3_contrib", "RecurrentPPO", recurrent=True),
        Algo("sac", "stable_baselines3", "SAC", off_policy=True, value_output="min Q(s, pi(s))"),
        Algo("td3", "stable_baselines3", "TD3", off_policy=True, value_output="min Q(s, pi(s))"),
        Algo("tqc", "sb3_contrib", "TQC", off_policy=True, value_output="mean quantile Q(s, pi(s))"),
    )
}


def algo(name: str) -> Algo:
    """The algorithm of ``--algo name``; raises naming the available ones."""
    try:
        return ALGOS[name]
    except KeyError:
        raise AlgoError(f"unknown algorithm {name!r}; available: {', '.join(ALGOS)}") from None


def algo_of_record(record: dict | None) -> Algo:
    """The algorithm a run record (``run.json``) was trained with; runs before ``--algo`` are PPO."""
    return algo(((record or {}).get("args") or {}).get("algo") or "ppo")


@dataclass
class Hyperparams:
    """What a run's rl-zoo3 entry resolves to."""

    source: str
    """The file it came from."""
    entry: dict
    """The entry as written (for the run record)."""
    policy: str
    n_envs: int | None
    kwargs: dict
    """Keywords of the algorithm class (live objects: schedules, torch modules), but the noise."""
    noise: tuple[str, Any] | None = None
    """``(noise_type, noise_std)``, sized to the env's actions by :meth:`algo_kwargs`."""

    def algo_kwargs(self, action_dim: int) -> dict:
        """The constructor keywords, with the action noise for ``action_dim`` actions."""
        if self.noise is None:
            return dict(self.kwargs)
        return {**self.kwargs, "action_noise": _action_noise(*self.noise, action_dim, self.source)}


def hyperparams(name: str, env_id: str, path: Path | None) -> Hyperparams:
    """The hyperparameters of ``name`` for ``env_id`` from ``path`` (default: the shipped file)."""
    from lookout.zoo import hyperparams_file, hyperparams_for

    source = Path(path) if path is not None else hyperparams_file(name)
    entry = hyperparams_for(env_id, source)
    refused = [k for k in WRAPPER_KEYS if k in entry]
    if refused:
        raise AlgoError(
            f"{source} sets {', '.join(refused)} for {env_id}: lookout train does not wrap the env; "
            "remove them, or train with rl-zoo3 (python -m rl_zoo3.train --gym-packages lookout ...)"
        )
    kwargs = {k: v for k, v in entry.items() if k not in RUN_KEYS}
    policy = kwargs.pop("policy", None)
    if not policy:
        raise AlgoError(f"{source}: the entry for {env_id} names no policy (e.g. policy: MlpPolicy)")
    n_envs = kwargs.pop("n_envs", None)
    for key in ("learning_rate", "clip_range", "clip_range_vf"):
        if isinstance(kwargs.get(key), str):
            kwargs[key] = _schedule(kwargs[key], key, source)
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = _python_expression(kwargs["policy_kwargs"], "policy_kwargs", source)
    noise_type, noise_std = kwargs.pop("noise_type", None), kwargs.pop("noise_std", None)
    noise = None if noise_type is None else (str(noise_type), noise_std)
    return Hyperparams(str(source), json.loads(json.dumps(entry, default=str)), str(policy), n_envs, kwargs, noise)


def _schedule(text: str, key: str, source: Path):
    """rl-zoo3's ``lin_<x>``: x times the remaining progress (1 -> 0)."""
    if not text.startswith("lin_"):
        raise AlgoError(f"{source}: {key} {text!r} is neither a number nor a schedule 'lin_<value>'")
    start = float(text[len("lin_"):])
    return lambda progress_remaining: progress_remaining * start


def _python_expression(text: str, key: str, source: Path) -> Any:
    """An rl-zoo3 ``policy_kwargs`` string, evaluated over ``nn`` (torch.nn) and ``dict``."""
    import torch

    try:
        return eval(text, {"__builtins__": {}, "nn": torch.nn, "th": torch, "dict": dict})  # noqa: S307 (rl-zoo3's format)
    except Exception as err:
        raise AlgoError(f"{source}: {key} {text!r} does not evaluate: {err}") from None


def _action_noise(noise_type: str, noise_std: float | None, action_dim: int, source: str):
    import numpy as np
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    if noise_std is None:
        raise AlgoError(f"{source}: noise_type {noise_type!r} needs noise_std")
    sigma = float(noise_std) * np.ones(action_dim)
    if noise_type.strip() == "normal":
        return NormalActionNoise(np.zeros(action_dim), sigma)
    if noise_type.strip() == "ornstein-uhlenbeck":
        return OrnsteinUhlenbeckActionNoise(np.zeros(action_dim), sigma)
    raise AlgoError(f"{source}: unknown noise_type {noise_type!r}; use 'normal' or 'ornstein-uhlenbeck'")


def action_std(model, algorithm: Algo) -> list[float] | None:
    """The per-dimension std ``exp(log_std)`` (float32 values, action units) of a PPO, A2C or
    TRPO policy whose Gaussian does not depend on the state (``DiagGaussianDistribution``), what
    ``lookout.action_std`` records; ``None`` for gSDE and the off-policy algorithms, whose noise
    a runtime cannot draw from a fixed std. Raises when the std is not finite and positive."""
    import numpy as np
    from stable_baselines3.common.distributions import DiagGaussianDistribution

    policy = model.policy
    if algorithm.off_policy or not isinstance(policy.action_dist, DiagGaussianDistribution):
        return None
    std = policy.log_std.detach().cpu().exp().numpy().astype(np.float32)
    if std.shape != model.action_space.shape or not np.all(np.isfinite(std) & (std > 0)):
        raise AlgoError(
            f"the policy's action std exp(log_std) is {std.tolist()} for actions of shape {model.action_space.shape}: "
            "expected one finite value > 0 per action dimension"
        )
    return [float(x) for x in std]
