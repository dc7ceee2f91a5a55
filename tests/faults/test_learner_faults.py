"""A learner process killed (SIGKILL) or hung (SIGSTOP) while it steps: the worker notices
the learner's liveliness token go and frees its slots, measured from the worker's info
replies. The learner is ``learner_proc.py`` in a child process, stepping 8 envs as fast as it
can, so the signal lands while a step is in flight or being answered."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from .fault_support import wait_for
from lookout_test_support import loopback_config
from lookout.client.transport import DEFAULT_LEASE_MS

pytestmark = pytest.mark.worker

LEARNER = Path(__file__).resolve().parent / "learner_proc.py"
NUM_ENVS = 8
#: Longest the child may take to import SB3, find the worker and reset, seconds.
START_TIMEOUT_S = 60.0
#: Vector steps the child takes before the signal.
STEPS_BEFORE = 50
#: The lease the learner announces (``lookout.client.transport.DEFAULT_LEASE_MS``), seconds.
LEARNER_LEASE_S = DEFAULT_LEASE_MS / 1000


class Child:
    """``learner_proc.py`` with its stdout lines collected by a thread."""

    def __init__(self, namespace: str, endpoints: list[str], stderr_path: Path) -> None:
        self._stderr = stderr_path.open("w")
        args = [sys.executable, str(LEARNER), namespace, json.dumps(loopback_config(endpoints)), str(NUM_ENVS)]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=self._stderr, text=True)
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line.strip())

    def steps(self) -> int:
        """Vector steps the child reported done."""
        done = [int(line.split()[1]) for line in self.lines if line.startswith("steps ")]
        return done[-1] if done else 0

    def learner_id(self) -> str | None:
        return next((line.split()[1] for line in self.lines if line.startswith("ready ")), None)

    def kill(self) -> None:
        """SIGKILL (also ends a stopped process) and the last lines."""
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        self._reader.join(timeout=5)
        self._stderr.close()


@pytest.fixture
def child(worker, tmp_path: Path):
    """``start()``: a learner child on the ``worker`` factory's workers; killed at teardown."""
    children: list[Child] = []

    def start() -> Child:
        c = Child(worker.namespace, worker.endpoints, tmp_path / f"learner{len(children)}.stderr")
        children.append(c)
        return c

    yield start
    for c in children:
        c.kill()


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGSTOP], ids=["SIGKILL", "SIGSTOP"])
def test_a_learner_killed_mid_step_has_its_slots_freed(worker, child, info_probe, fault_table, sig) -> None:
    w = worker(capacity=NUM_ENVS)
    learner = child()
    wait_for(lambda: learner.steps() >= STEPS_BEFORE or learner.proc.poll() is not None, START_TIMEOUT_S,
             "the learner child steps")
    assert learner.proc.poll() is None, f"the learner child exited: {learner.lines}"
    assert info_probe()[w.worker_id].free_slots == 0
    signalled_at = time.time()
    learner.proc.send_signal(sig)
    freed_at = wait_for(
        lambda: getattr(info_probe().get(w.worker_id), "free_slots", -1) == w.capacity, 10.0,
        "the worker frees the learner's slots", period_s=0.01,
    )
    steps_seen = learner.steps()
    info = info_probe()[w.worker_id]
    learner.kill()
    w.stop()
    worker_log = w.proc.stdout.read() if w.proc.stdout else ""
    freed_line = next((line for line in worker_log.splitlines() if "learner gone, its sessions freed" in line), "")
    gone_line = next((line for line in worker_log.splitlines() if "learner token gone" in line), "")
    grace = re.search(r"grace_s\S*=\S*?([0-9.]+)", strip_ansi(gone_line))
    grace_s = float(grace.group(1)) if grace else 0.0
    detection_s = freed_at - signalled_at
    unseen_env_steps = info.env_steps_total - steps_seen * NUM_ENVS
    assert learner.learner_id() in freed_line, worker_log
    assert info.sessions == 0
    assert 0 <= unseen_env_steps <= NUM_ENVS, "at most the one step in flight"
    token_gone_s = 0.0 if sig == signal.SIGKILL else LEARNER_LEASE_S
    assert grace_s + token_gone_s <= detection_s < grace_s + token_gone_s + 2.0
    how = "the kernel closes its TCP link" if sig == signal.SIGKILL else "its 1 s Zenoh lease runs out"
    fault_table.record(
        f"{sig.name} of the learner process mid-step (8 envs on 1 worker)",
        "(no learner) the worker logs `learner token gone, its sessions are freed unless it returns`, "
        f"then `learner gone, its sessions freed` {grace_s:g} s later",
        detection_s,
        unseen_env_steps,
        f"the token goes when {how}, then the worker's {grace_s:g} s return grace; detection = signal to "
        f"`free_slots` back at {w.capacity} in the worker's info reply; env_steps_lost = env steps the worker "
        f"ran that the learner never reported ({info.env_steps_total} run, {steps_seen} vector steps seen)",
    )


def strip_ansi(text: str) -> str:
    return re.sub(r"\x1b\[[0-9;]*m", "", text)
