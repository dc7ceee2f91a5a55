"""Helpers of the fault tests that the test modules import by name (``from conftest import``
would find whichever ``conftest`` module pytest loaded last): episode settings and bounded
waiting. The learner tests' helpers come from ``lookout_test_support`` (``tests/conftest.py``
puts ``learner/tests`` on ``sys.path``)."""

from __future__ import annotations

import time
from collections.abc import Callable

import pytest

#: Episode length of every test env, steps: several episodes end in a short run.
EPISODE_STEPS = 50
ENV_OVERRIDES = {"episode_steps": EPISODE_STEPS}


def wait_for(condition: Callable[[], object], timeout_s: float, what: str, period_s: float = 0.02) -> float:
    """Polls ``condition`` until it is true; returns the ``time.time()`` it became so, or fails
    the test after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() >= deadline:
            pytest.fail(f"{what}: not within {timeout_s} s")
        time.sleep(period_s)
    return time.time()
