"""Where a training's wall time goes: :class:`TimingCallback` splits it into rollout (collecting
env steps) and update (gradient steps), for the run record (``lookout train``) and the
benchmark (``lookout bench``)."""

from __future__ import annotations

import time

from stable_baselines3.common.callbacks import BaseCallback


class TimingCallback(BaseCallback):
    """Logs rollout (collection) time and update (gradient) time separately, per iteration and
    in total, as ``time/rollout_s``, ``time/update_s`` and ``time/rollout_fraction``."""

    def __init__(self) -> None:
        super().__init__()
        self.rollout_s = 0.0
        self.update_s = 0.0
        self._rollout_start: float | None = None
        self._update_start: float | None = None

    def _on_rollout_start(self) -> None:
        now = time.perf_counter()
        if self._update_start is not None:
            self.update_s += now - self._update_start
        self._rollout_start = now

    def _on_rollout_end(self) -> None:
        now = time.perf_counter()
        self.rollout_s += now - self._rollout_start
        self._update_start = now
        total = self.rollout_s + self.update_s
        self.logger.record("time/rollout_s", self.rollout_s)
        self.logger.record("time/update_s", self.update_s)
        self.logger.record("time/rollout_fraction", self.rollout_s / total if total else 1.0)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        if self._update_start is not None:
            self.update_s += time.perf_counter() - self._update_start
            self._update_start = None

    def summary(self) -> dict:
        """Totals for the run record."""
        total = self.rollout_s + self.update_s
        return {
            "rollout_s": self.rollout_s,
            "update_s": self.update_s,
            "rollout_fraction": self.rollout_s / total if total else None,
        }
