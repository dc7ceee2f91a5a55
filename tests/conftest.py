"""Fixtures of the cross-component tests under ``tests/``: the learner tests' ``worker``
factory, loaded from ``learner/tests/conftest.py`` under a name of its own (both files are
called ``conftest``), and ``learner/tests`` on ``sys.path`` so test modules here import the
learner tests' helpers (``from lookout_test_support import free_port``): shared, not copied."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
LEARNER_TESTS = REPO_ROOT / "learner" / "tests"
sys.path.insert(0, str(LEARNER_TESTS))


def _learner_fixtures():
    spec = importlib.util.spec_from_file_location("lookout_learner_conftest", LEARNER_TESTS / "conftest.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_fixtures = _learner_fixtures()
worker = _fixtures.worker
#: A worker daemon child process (any worker binary taking the daemon flags), and the wait
#: until it listens: for the tests of other environments' workers.
WorkerProcess = _fixtures.WorkerProcess
wait_listening = _fixtures._wait_listening
