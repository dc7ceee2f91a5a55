"""A learner's env-step throughput, measured without work on its step path.

``ZenohVecEnv`` adds each vector step's env count to :attr:`StepMeter.env_steps_total` (one
integer add, nothing else). The transport's watchdog thread calls :meth:`StepMeter.sample`
every few tens of milliseconds, off that path, and the learner's info queryable reports
:meth:`StepMeter.env_steps_per_s`: the rate over the last :data:`RATE_WINDOW_S` (as a worker
reports its own, ``sim-server/worker/src/stats.rs``, but over a longer window, because a
learner alternates rollouts with PPO updates that take no steps).
"""

from __future__ import annotations

from collections import deque

#: The reported rate covers the last this many seconds (plus up to one sample period).
RATE_WINDOW_S = 5.0
#: Time between two kept samples, seconds.
SAMPLE_PERIOD_S = 0.5


class StepMeter:
    """Env steps since the start, and their rate over the last :data:`RATE_WINDOW_S`."""

    __slots__ = ("env_steps_total", "_samples")

    def __init__(self, now_s: float) -> None:
        #: Env steps taken (one vector step of N envs counts N); only ever increased.
        self.env_steps_total = 0
        self._samples: deque[tuple[float, int]] = deque([(now_s, 0)])  # (monotonic s, total)

    def sample(self, now_s: float) -> None:
        """Keeps ``(now_s, env_steps_total)`` when :data:`SAMPLE_PERIOD_S` passed since the
        last kept sample, and forgets those no longer needed for the window."""
        samples = self._samples
        if now_s - samples[-1][0] < SAMPLE_PERIOD_S:
            return
        samples.append((now_s, self.env_steps_total))
        while len(samples) > 2 and samples[1][0] <= now_s - RATE_WINDOW_S:
            samples.popleft()

    def env_steps_per_s(self, now_s: float) -> float:
        """Env steps per second from the oldest kept sample (about :data:`RATE_WINDOW_S` ago,
        or the start when that is more recent) to ``now_s``."""
        t0_s, steps0 = self._samples[0]
        elapsed_s = now_s - t0_s
        return (self.env_steps_total - steps0) / elapsed_s if elapsed_s > 0 else 0.0
