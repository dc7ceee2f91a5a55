"""What a round trip costs a synchronous vector env, as a model to hold the WAN cells against.

A ``ZenohVecEnv`` step sends every worker its actions and waits for all replies, so it lasts
as long as the slowest host:

    t_step = max over hosts h of (RTT_h + t_fixed + t_env x n_h)

with ``n_h`` the envs on host ``h``, ``t_env`` the cost of one env per step (simulation,
codec, the learner's copies) and ``t_fixed`` what a step costs whatever its size (Python, Zenoh,
the wake-ups). With ``W`` equal hosts of ``n`` envs at one RTT, throughput is
``W x n / (RTT + t_fixed + t_env x n)``. ``t_fixed`` and ``t_env`` are fitted to the RTT = 0
cells of each worker count (:func:`fit`), then the model predicts the cells with delay
(:meth:`StepModel.slowest_step_s`). The RTT hides behind the work once ``n`` is large:
:func:`envs_to_hide` is the ``n`` at which the RTT is a given share of the step.

Loss is outside the model: a lost segment costs a TCP retransmission (at least 200 ms on
Linux) to the step it hits, which shows in the p99 and the mean, not the p50.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StepModel:
    """``t_step = rtt + fixed_s + env_s x envs_per_host`` for hosts of equal size."""

    fixed_s: float
    """Cost of a step whatever its size, s."""
    env_s: float
    """Cost of one env per step on the slowest host, s."""

    def step_s(self, rtt_s: float, envs_per_host: int) -> float:
        """The predicted step time, s."""
        return rtt_s + self.fixed_s + self.env_s * envs_per_host

    def slowest_step_s(self, rtt_s: float, placement: list[int]) -> float:
        """A synchronous step over hosts holding ``placement`` envs each, at one RTT: the slowest host's, s."""
        if not placement:
            raise ValueError("a step needs at least one host, got an empty placement")
        return max(self.step_s(rtt_s, n) for n in placement)


def fit(envs_per_host: list[int], step_s: list[float]) -> StepModel:
    """Least-squares ``step_s = fixed_s + env_s x envs_per_host`` over RTT = 0 cells (at least
    two distinct env counts)."""
    if len(set(envs_per_host)) < 2 or len(envs_per_host) != len(step_s):
        raise ValueError(f"a fit needs step times at two or more env counts, got envs {envs_per_host} and {len(step_s)} times")
    env_s, fixed_s = np.polyfit(np.asarray(envs_per_host, float), np.asarray(step_s, float), 1)
    return StepModel(fixed_s=max(0.0, float(fixed_s)), env_s=max(0.0, float(env_s)))


def envs_to_hide(model: StepModel, rtt_s: float, share: float) -> int | None:
    """The fewest envs per host at which ``rtt_s`` is at most ``share`` of the step:
    ``rtt <= share x (rtt + fixed + env_s x n)``, i.e. ``n >= (rtt (1 - share) / share - fixed) / env_s``.
    None when the envs cost nothing (no count hides it)."""
    if not 0 < share < 1:
        raise ValueError(f"share must be in (0, 1), got {share}")
    need_s = rtt_s * (1 - share) / share - model.fixed_s
    if need_s <= 0:
        return 1
    if model.env_s <= 0:
        return None
    return max(1, math.ceil(need_s / model.env_s))
