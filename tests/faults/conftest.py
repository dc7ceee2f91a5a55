"""Fixtures of the fault-injection tests: ``ZenohVecEnv`` learners with short episodes on the
real ``lookout-worker`` processes of the ``worker`` factory (``learner/tests/conftest.py``,
which ``tests/conftest.py`` shares), a probe that reads the workers' info replies, and the
fault table.

Test files, by group:
- ``test_worker_faults.py``: during SB3 training, a worker SIGKILLed; SIGSTOPped and noticed by
  its lease, or (long lease) by the step timeout, then SIGCONTed; the only worker SIGSTOPped
  and SIGCONTed; restarted under the same id; and ``close()`` with a stopped worker.
- ``test_learner_faults.py``: a learner process SIGKILLed (and SIGSTOPped) mid-step: the worker
  frees its slots.
- ``test_garbage_burst.py``: malformed messages on every key of a worker and of the learner
  during PPO: the same run as without them, and every message counted.

Helper modules: ``fault_support.py`` (shared helpers, bounded waits), ``fault_ledger.py``
(step accounting from what SB3 gets), ``fault_table.py`` (the table and its markdown),
``learner_proc.py`` (the learner process that gets killed).

Every test adds a row to the fault table; the rows are printed at the end of the session and
written to ``$LOOKOUT_FAULT_TABLE`` (JSON, plus a ``.md`` sibling) when that is set. Every
process a test starts is stopped at teardown, failed test or not.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from .fault_support import ENV_OVERRIDES
from lookout_test_support import loopback_config
from .fault_table import TABLE_ENV_VAR, FaultTable, markdown
from lookout import ZenohVecEnv
from lookout.client.transport import Transport, make_config
from lookout.wire import WorkerInfo

_TABLE = FaultTable()


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "worker: needs a built `lookout-worker` with a daemon mode (skipped otherwise)")


@pytest.fixture(scope="session")
def fault_table() -> FaultTable:
    """The session's fault table: ``fault_table.record(fault, learner_saw, detection_s,
    env_steps_lost, notes)``."""
    return _TABLE


def pytest_terminal_summary(terminalreporter) -> None:
    if not _TABLE.rows:
        return
    terminalreporter.section("fault table")
    terminalreporter.write(markdown(_TABLE.document()))
    target = os.environ.get(TABLE_ENV_VAR)
    if target:
        _TABLE.write(Path(target))
        terminalreporter.write_line(f"written to {target} and {Path(target).with_suffix('.md')}")


@pytest.fixture
def open_env(worker) -> Iterator[Callable[..., ZenohVecEnv]]:
    """``make(num_envs, **kwargs)``: a ``ZenohVecEnv`` on the ``worker`` factory's workers with
    ``EPISODE_STEPS``-step episodes; closed at teardown, before the workers stop."""
    envs: list[ZenohVecEnv] = []

    def make(num_envs: int, **kwargs) -> ZenohVecEnv:
        kwargs.setdefault("env_overrides", ENV_OVERRIDES)
        env = ZenohVecEnv(
            num_envs, namespace=worker.namespace, zenoh_config=loopback_config(worker.endpoints), **kwargs
        )
        envs.append(env)
        return env

    yield make
    for env in envs:
        env.close()


@pytest.fixture
def info_probe(worker) -> Iterator[Callable[[], dict]]:
    """``infos()``: the ``WorkerInfo`` of every worker that answers, by worker id, asked by a
    learner-less Zenoh session of its own."""
    probes: list[Transport] = []

    def infos() -> dict:
        if not probes:
            config = make_config(loopback_config(worker.endpoints))
            probes.append(Transport(worker.namespace, f"probe-{os.getpid()}", config))
        return {w.worker_id: w for w in probes[0].worker_infos(1.0) if isinstance(w, WorkerInfo)}

    yield infos
    for probe in probes:
        probe.close()


@pytest.fixture
def learner_log(caplog) -> Callable[[str], logging.LogRecord]:
    """``first(needle)``: the first ``lookout`` log record (info and up) containing ``needle``;
    fails when there is none."""
    caplog.set_level(logging.INFO, logger="lookout")

    def first(needle: str) -> logging.LogRecord:
        for record in caplog.records:
            if record.name.startswith("lookout") and needle in record.getMessage():
                return record
        seen = "\n".join(r.getMessage() for r in caplog.records if r.name.startswith("lookout"))
        pytest.fail(f"the learner logged nothing with {needle!r}; it logged:\n{seen}")

    return first
