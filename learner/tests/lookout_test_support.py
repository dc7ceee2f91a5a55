"""Helpers of the learner tests that test modules import by name: a module of its own name,
so ``from lookout_test_support import free_port`` cannot pick up another folder's
``conftest.py`` when pytest collects ``learner/tests`` and ``tests/`` in one run."""

from __future__ import annotations

import os
import socket
import subprocess
import uuid
from pathlib import Path

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parents[1]
#: ``$LOOKOUT_GOLDEN_DIR`` checks against freshly blessed files before they land in proto/.
GOLDEN_DIR = Path(os.environ.get("LOOKOUT_GOLDEN_DIR", REPO_ROOT / "proto" / "golden"))
WORKER_ENV_VAR = "LOOKOUT_WORKER"


def free_port() -> int:
    """A TCP port that was free a moment ago on 127.0.0.1."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def free_udp_port() -> int:
    """A UDP port (for a ``quic/`` endpoint) that was free a moment ago on 127.0.0.1, and free
    for TCP too (a test may check that nothing listens there on TCP)."""
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as udp, socket.socket() as tcp:
            udp.bind(("127.0.0.1", 0))
            port = udp.getsockname()[1]
            try:
                tcp.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port


def unique_namespace(prefix: str = "t") -> str:
    return f"{prefix}-{uuid.uuid4().hex[:10]}"


def loopback_config(endpoints: list[str]) -> dict:
    """The learner's Zenoh config for tests: peer, no multicast, connect to ``endpoints``."""
    return {"mode": "peer", "scouting": {"multicast": {"enabled": False}}, "connect": {"endpoints": endpoints}}


def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGTERM, then SIGKILL when ``proc`` has not exited within ``timeout_s``; waits for it."""
    if proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def worker_binary() -> Path | None:
    """``$LOOKOUT_WORKER``, else ``target/release/lookout-worker``, else the debug build."""
    explicit = os.environ.get(WORKER_ENV_VAR)
    if explicit:
        return Path(explicit)
    for profile in ("release", "debug"):
        path = REPO_ROOT / "target" / profile / "lookout-worker"
        if path.is_file() and os.access(path, os.X_OK):
            return path
    return None


def has_daemon_mode(binary: Path) -> bool:
    """Whether ``lookout-worker --help`` shows the daemon's ``--namespace`` flag."""
    try:
        out = subprocess.run([str(binary), "--help"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return out.returncode == 0 and "--namespace" in out.stdout


def skip_reason() -> str | None:
    binary = worker_binary()
    if binary is None:
        return "no lookout-worker binary: run `cargo build --release -p lookout-soccer-worker` (or set $LOOKOUT_WORKER)"
    if not has_daemon_mode(binary):
        return f"{binary} has no daemon mode yet (`lookout-worker --help` lists no --namespace)"
    return None


def _record_metrics_tool():
    """``learner/tools/name_record_metrics.py``, which holds the soccer workers' metric list."""
    import importlib.util

    path = REPO_ROOT / "learner" / "tools" / "name_record_metrics.py"
    spec = importlib.util.spec_from_file_location("name_record_metrics", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_TOOL = _record_metrics_tool()
#: The metrics the soccer workers name in their eval files (``SOCCER_METRICS`` of
#: ``sim-server/soccer-worker/src/served.rs``, then the field coverage and return every
#: evaluation adds), as records: what synthetic eval files of the report and results tests
#: carry; the list the record tool writes into old files.
SOCCER_EVAL_METRICS = _TOOL.records([*_TOOL.SOCCER_METRICS, _TOOL.FIELD_COVERAGE, _TOOL.EPISODE_RETURN])
