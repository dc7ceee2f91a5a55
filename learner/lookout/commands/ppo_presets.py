"""PPO hyperparameter presets: the thesis' table 5.3 and a wall-time preset for small CPUs.

``thesis``: 8 envs x 4096 steps per rollout, batch 32, 20 epochs — faithful, but on a 2-core
machine one update takes about 43 s (1.8 h per 5 M steps, the learner's update dominates).
``fast``: the same network and discounting with 64 envs x 512 steps per rollout (the same
32768-sample rollout), batch 2048 and 5 epochs, which cuts update time by ~30x on a small CPU.
``deploy``: ``fast`` with the policy's Gaussian started narrow (std 0.37 in action units, not 1)
and no entropy bonus, so that training cannot lean on the noise: the action mean, which
``lookout-deploy`` plays, is what it learns to make good.
All use separate 64-64 policy and value MLPs with ReLU, as the thesis does.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import torch


@dataclass(frozen=True)
class PpoPreset:
    """PPO settings; ``num_envs`` is the default env count of the preset."""

    name: str
    num_envs: int
    n_steps: int
    batch_size: int
    n_epochs: int
    learning_rate: float = 2.5e-4
    clip_range: float = 0.2
    gamma: float = 0.99
    gae_lambda: float = 0.95
    ent_coef: float = 0.001
    net_arch: tuple[int, ...] = (64, 64)
    activation: str = "relu"
    #: The policy's initial log standard deviation (SB3's default, 0: std 1).
    log_std_init: float = 0.0
    extra: dict = field(default_factory=dict)

    def ppo_kwargs(self) -> dict:
        """Keyword arguments for ``stable_baselines3.PPO``."""
        activation = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh}[self.activation]
        layers = list(self.net_arch)
        policy_kwargs = dict(net_arch=dict(pi=layers, vf=layers), activation_fn=activation)
        if self.log_std_init != 0.0:
            policy_kwargs["log_std_init"] = self.log_std_init
        return dict(
            n_steps=self.n_steps,
            batch_size=self.batch_size,
            n_epochs=self.n_epochs,
            learning_rate=self.learning_rate,
            clip_range=self.clip_range,
            gamma=self.gamma,
            gae_lambda=self.gae_lambda,
            ent_coef=self.ent_coef,
            policy_kwargs=policy_kwargs,
            **self.extra,
        )

    def record(self) -> dict:
        """The preset as plain data, for run records."""
        return asdict(self)


PRESETS = {
    "thesis": PpoPreset(name="thesis", num_envs=8, n_steps=4096, batch_size=32, n_epochs=20),
    "fast": PpoPreset(name="fast", num_envs=64, n_steps=512, batch_size=2048, n_epochs=5, learning_rate=3e-4),
    "deploy": PpoPreset(
        name="deploy", num_envs=64, n_steps=512, batch_size=2048, n_epochs=5, learning_rate=3e-4, ent_coef=0.0, log_std_init=-1.0,
    ),
}


def preset(name: str) -> PpoPreset:
    """A preset by name, with an error listing the valid ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown PPO preset {name!r}; available: {', '.join(PRESETS)}") from None
