"""Fixtures of the deployment tests: the learner tests' ``worker`` factory, loaded from
``learner/tests/conftest.py`` under a name of its own (both files are called ``conftest``)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def _learner_test_helpers():
    path = REPO_ROOT / "learner" / "tests" / "conftest.py"
    spec = importlib.util.spec_from_file_location("lookout_deploy_test_helpers", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


worker = _learner_test_helpers().worker
