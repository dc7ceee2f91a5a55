"""lookout: train active-vision head policies with Stable-Baselines3 against Rust simulation
workers reached over Zenoh.

# Layout, in layers (each imports only from the ones above it)
- :mod:`lookout.wire`: the wire format of ``proto/`` (the messages and their codec, compiled
  from the Rust crate as :mod:`lookout._wire`; key expressions) and every exception, each
  naming what to do. No I/O.
- :mod:`lookout.client`: the learner's side of the workers: :class:`ZenohVecEnv`
  (:mod:`lookout.client.vec_env`, the SB3 ``VecEnv``: spaces from the workers, auto-reset
  infos, placement, fault tolerance), its sessions across workers (:mod:`lookout.client.fleet`),
  the one module that talks Zenoh (:mod:`lookout.client.transport`), local worker daemons and
  the gymnasium env.
- :mod:`lookout.commands`: the ``lookout`` command line (:mod:`lookout.commands.cli`): train,
  eval, export, experiment, report, bench, status, workers.
- :mod:`lookout.zoo`: rl-zoo3 hyperparameter files (package data), read by rl-zoo3 and by
  ``lookout train --algo``; it imports nothing from the layers.

# Example
```python
from stable_baselines3 import PPO
from lookout import ZenohVecEnv

env = ZenohVecEnv(8, "pattern_base", seed=0, connect=["tcp/127.0.0.1:7447"])
PPO("MlpPolicy", env).learn(10_000)
env.close()
```

``ZenohVecEnv`` is imported lazily, so ``import lookout`` (and ``import lookout.wire``)
does not pull in torch.

# gymnasium ids
``import lookout`` registers ``lookout/<Preset>-v0`` for every simulation preset (idempotent;
gymnasium and numpy only), as ale_py and gymnasium_robotics do: ``gymnasium.make(
"lookout:lookout/PatternBase-v0")`` and rl-zoo3's ``--gym-packages lookout`` work with no
other call. :mod:`lookout.zoo` ships rl-zoo3 hyperparameter files for them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from lookout.client.gym_env import register_envs
from lookout.version import __version__
from lookout.wire import PROTOCOL_VERSION
from lookout.wire.errors import (
    AccessRefused,
    CapacityShort,
    DecodeError,
    LookoutError,
    NoWorkersFound,
    ProtocolVersionMismatch,
    StepRefused,
    WorkerErrorReply,
    WorkerTimeout,
)

register_envs()

if TYPE_CHECKING:
    from lookout.client.vec_env import ZenohVecEnv, spaces_from_spec

__all__ = [
    "PROTOCOL_VERSION",
    "AccessRefused",
    "CapacityShort",
    "DecodeError",
    "LookoutError",
    "NoWorkersFound",
    "ProtocolVersionMismatch",
    "StepRefused",
    "WorkerErrorReply",
    "WorkerTimeout",
    "ZenohVecEnv",
    "spaces_from_spec",
]


def __getattr__(name: str) -> Any:
    if name in ("ZenohVecEnv", "spaces_from_spec"):
        from lookout.client import vec_env

        return getattr(vec_env, name)
    raise AttributeError(f"module 'lookout' has no attribute {name!r}")
