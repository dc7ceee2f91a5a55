"""The PPO presets: the ``deploy`` preset is ``fast`` with a narrow initial Gaussian and no
entropy bonus, and the other presets' keyword arguments stay what their runs were trained with."""

from __future__ import annotations

import pytest
import torch
from stable_baselines3 import PPO

from lookout.commands.ppo_presets import preset


def test_deploy_is_fast_with_a_narrow_gaussian_and_no_entropy_bonus():
    fast, deploy = preset("fast").ppo_kwargs(), preset("deploy").ppo_kwargs()
    assert deploy["ent_coef"] == 0.0 and deploy["policy_kwargs"]["log_std_init"] == -1.0
    same = {k: v for k, v in deploy.items() if k not in ("ent_coef", "policy_kwargs")}
    assert same == {k: v for k, v in fast.items() if k not in ("ent_coef", "policy_kwargs")}
    assert {k: v for k, v in deploy["policy_kwargs"].items() if k != "log_std_init"} == fast["policy_kwargs"]


@pytest.mark.parametrize("name", ["thesis", "fast"])
def test_the_older_presets_leave_the_initial_std_to_sb3(name):
    assert "log_std_init" not in preset(name).ppo_kwargs()["policy_kwargs"]


def test_the_deploy_policy_starts_with_std_0_37():
    import gymnasium as gym
    import numpy as np

    env = gym.make("Pendulum-v1")
    kwargs = preset("deploy").ppo_kwargs() | {"n_steps": 64, "batch_size": 64}
    model = PPO("MlpPolicy", env, seed=0, **kwargs)
    std = torch.exp(model.policy.log_std).detach().numpy()
    assert np.allclose(std, np.exp(-1.0)), std
