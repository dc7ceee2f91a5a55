"""Step accounting for the fault tests, from what SB3 gets back and nothing else.

:class:`StepLedger` follows every env through a run: its episode number in the env's random
stream and the steps of its current episode. A completed episode must report exactly the
steps the ledger counted (``info["episode"]["l"]``), so a step that was silently lost, doubled,
or taken from another worker instance fails the run; an env whose worker was lost
(``info["lookout.worker_lost"]``) costs one env step that was never simulated and cuts its
episode. Returns are kept per ``(env, episode)``: with :func:`pattern_actions`, whose actions
depend only on the env and the step within its episode, two runs of one seed must agree on
every episode both completed, faults or not.

:class:`LedgerCallback` feeds a ledger from ``model.learn`` and runs a fault at a chosen step.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from lookout.client.infos import EPISODE, WORKER_LOST


class StepLedger:
    """Per-env accounting of one run of ``num_envs`` envs (see the module docs)."""

    def __init__(self, num_envs: int) -> None:
        self.num_envs = num_envs
        #: Steps of each env's current episode so far.
        self.steps_in_episode = np.zeros(num_envs, np.int64)
        #: Episode number of each env in its stream (0 after the first reset).
        self.episode = np.zeros(num_envs, np.int64)
        #: Return of every completed episode, by ``(env, episode)``.
        self.returns: dict[tuple[int, int], float] = {}
        #: ``(env, episode)`` of every episode cut short by a lost worker.
        self.cut: list[tuple[int, int]] = []
        #: Env steps returned for a lost worker, never simulated.
        self.lost_env_steps = 0
        #: Simulated steps of the cut episodes (kept in SB3's buffer, in no ``ep_rew_mean``).
        self.cut_episode_steps = 0
        self.vector_steps = 0
        #: ``time.time()`` when the first step with a lost env came back.
        self.first_lost_at: float | None = None

    def observe(self, dones: np.ndarray, infos: list[dict]) -> None:
        """Takes one vector step's ``dones`` and ``infos``."""
        self.vector_steps += 1
        self.steps_in_episode += 1
        for i in np.flatnonzero(dones).tolist():
            info, key = infos[i], (i, int(self.episode[i]))
            if info.get(WORKER_LOST):
                self.lost_env_steps += 1
                self.cut_episode_steps += int(self.steps_in_episode[i]) - 1
                self.cut.append(key)
                if self.first_lost_at is None:
                    self.first_lost_at = time.time()
            else:
                length = info[EPISODE]["l"]
                assert length == self.steps_in_episode[i], (
                    f"env {i} episode {key[1]}: the worker counted {length} steps, the learner "
                    f"returned {self.steps_in_episode[i]}"
                )
                self.returns[key] = info[EPISODE]["r"]
            self.episode[i] += 1
            self.steps_in_episode[i] = 0

    def same_returns_as(self, other: StepLedger) -> int:
        """Asserts equal returns on every episode both completed; returns how many."""
        common = sorted(self.returns.keys() & other.returns.keys())
        differing = [k for k in common if self.returns[k] != other.returns[k]]
        assert not differing, f"episodes with other returns: {differing[:8]} of {len(common)}"
        return len(common)


def pattern_actions(ledger: StepLedger, action_shape: tuple[int, ...]) -> np.ndarray:
    """Actions in [-1, 1] that depend only on each env's index and step within its episode."""
    dims = int(np.prod(action_shape))
    phase = 0.37 * ledger.steps_in_episode[:, None] + 1.3 * np.arange(ledger.num_envs)[:, None]
    return np.sin(phase + np.arange(dims)[None, :]).astype(np.float32).reshape(ledger.num_envs, *action_shape)


class LedgerCallback(BaseCallback):
    """Feeds ``ledger`` every step of ``model.learn`` and calls ``at[t]()`` once
    ``num_timesteps`` reaches ``t`` (after that step's results were observed)."""

    def __init__(self, ledger: StepLedger, at: dict[int, Callable[[], None]] | None = None) -> None:
        super().__init__()
        self.ledger = ledger
        self.pending = dict(sorted((at or {}).items()))

    def _on_step(self) -> bool:
        self.ledger.observe(self.locals["dones"], self.locals["infos"])
        for t in [t for t in self.pending if self.num_timesteps >= t]:
            self.pending.pop(t)()
        return True
