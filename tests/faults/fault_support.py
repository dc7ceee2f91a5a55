"""Helpers of the fault tests that the test modules import by name (``from conftest import``
would find whichever ``conftest`` module pytest loaded last): the learner tests' small helpers,
loaded from ``learner/tests/conftest.py`` under a name of their own, and bounded waiting."""

from __future__ import annotations

import importlib.util
import time
from collections.abc import Callable
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
#: Episode length of every test env, steps: several episodes end in a short run.
EPISODE_STEPS = 50
ENV_OVERRIDES = {"episode_steps": EPISODE_STEPS}


def _learner_test_helpers():
    """``learner/tests/conftest.py`` as a module of its own name, so its helpers are shared,
    not copied."""
    path = REPO_ROOT / "learner" / "tests" / "conftest.py"
    spec = importlib.util.spec_from_file_location("lookout_fault_test_helpers", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


helpers = _learner_test_helpers()
loopback_config = helpers.loopback_config


def wait_for(condition: Callable[[], object], timeout_s: float, what: str, period_s: float = 0.02) -> float:
    """Polls ``condition`` until it is true; returns the ``time.time()`` it became so, or fails
    the test after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() >= deadline:
            pytest.fail(f"{what}: not within {timeout_s} s")
        time.sleep(period_s)
    return time.time()
