"""Fixtures of the cross-component tests under ``tests/``: the learner tests' own fixtures
(``worker``, the worker-binary rule, free ports) loaded from ``learner/tests/conftest.py`` under
a name of their own (both files are called ``conftest``), so they are shared, not copied."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]


def _learner_test_helpers():
    path = REPO_ROOT / "learner" / "tests" / "conftest.py"
    spec = importlib.util.spec_from_file_location("lookout_learner_conftest", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


helpers = _learner_test_helpers()
worker = helpers.worker
