"""The wheels of ``make wheels`` on a host without Rust: built from ``target/release`` by
``learner/tools/build_wheels.py``, installed into a fresh virtual environment with no index
(``--no-deps --no-index``; the dependencies come from the test's own environment through a
``.pth`` line, so nothing is downloaded), and run on a ``PATH`` without cargo from outside the
checkout: ``lookout workers start`` serves from the wheel's ``lookout-worker``, a short
``lookout train`` and ``lookout eval`` use it, the auto-start finds it even with the venv's
``bin/`` off ``PATH``, and the wheel's ``lookout-deploy`` plays the exported policy."""

from __future__ import annotations

import importlib.util
import os
import shutil
import signal
import site
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

from lookout_test_support import REPO_ROOT, free_port, unique_namespace

TARGET = REPO_ROOT / "target" / "release"
BINARIES = ("lookout-worker", "lookout-router", "lookout-deploy")

pytestmark = pytest.mark.skipif(
    not all((TARGET / b).is_file() for b in BINARIES), reason="needs the release binaries (make build)"
)


def build_wheels_module():
    spec = importlib.util.spec_from_file_location("build_wheels", REPO_ROOT / "learner" / "tools" / "build_wheels.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    """``(run, venv, wheels)``: ``run(*command, path=...)`` runs in the fresh venv's world."""
    root = tmp_path_factory.mktemp("fresh")
    wheels = build_wheels_module().build(root / "dist", TARGET)
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = venv / "bin" / "python"
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps", "--no-index", *map(str, wheels)],
        check=True,
    )
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"], capture_output=True, text=True, check=True).stdout.strip()
    # torch, SB3, zenoh, ... from this environment; `lookout` itself only from the wheel.
    Path(purelib, "deps-of-the-test-env.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("LOOKOUT_WORKER", "VIRTUAL_ENV", "PYTHONPATH")}
    with_bin = f"{venv / 'bin'}:/usr/bin:/bin"
    assert shutil.which("cargo", path=with_bin) is None, "the test PATH has no cargo"
    work = root / "work"
    work.mkdir()

    def run(*command: str, path: str = with_bin, timeout: float = 120) -> str:
        done = subprocess.run(command, cwd=work, env={**env, "PATH": path}, capture_output=True, text=True, timeout=timeout)
        assert done.returncode == 0, f"{' '.join(command)} exited {done.returncode}\n{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
        return done.stdout + done.stderr

    run.popen = lambda *command: subprocess.Popen(command, cwd=work, env={**env, "PATH": with_bin}, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    run.work = work
    return run, venv, wheels


def test_the_wheels_are_tagged_and_carry_the_binaries(fresh) -> None:
    _, venv, wheels = fresh
    names = sorted(w.name for w in wheels)
    assert names[0].startswith("lookout-0.1.0-cp311-abi3-manylinux_2_") and names[0].endswith(".whl")
    with zipfile.ZipFile(next(w for w in wheels if w.name.startswith("lookout-"))) as zf:
        assert "lookout/_wire.abi3.so" in zf.namelist(), "the codec extension ships in the learner's wheel"
    assert names[1].startswith("lookout_deploy-0.1.0-py3-none-manylinux_2_") and names[2].startswith("lookout_worker-0.1.0-py3-none-manylinux_2_")
    with zipfile.ZipFile(next(w for w in wheels if w.name.startswith("lookout_worker"))) as zf:
        assert {"lookout_worker-0.1.0.data/scripts/lookout-worker", "lookout_worker-0.1.0.data/scripts/lookout-router"} <= set(zf.namelist())
        assert "Root-Is-Purelib: false" in zf.read("lookout_worker-0.1.0.dist-info/WHEEL").decode()
    for binary in BINARIES:
        assert os.access(venv / "bin" / binary, os.X_OK)
    for wheel in wheels:
        print(f"{wheel.name}: {wheel.stat().st_size / 1e6:.1f} MB")


def test_a_fresh_venv_serves_trains_and_evaluates_without_rust(fresh) -> None:
    run, venv, _ = fresh
    lookout = str(venv / "bin" / "lookout")
    started = time.perf_counter()
    found = run(str(venv / "bin" / "python"), "-c", "from lookout.client.local_workers import find_worker_binary, repo_root; print(repo_root(), find_worker_binary(build=False))", path="/usr/bin:/bin")
    assert found.split() == ["None", str(venv / "bin" / "lookout-worker")], "found beside the venv's python, off PATH too"
    (run.work / "short.toml").write_text("episode_steps = 30\n")
    namespace, endpoint = unique_namespace("wheel"), f"tcp/127.0.0.1:{free_port()}"
    zenoh = ["--namespace", namespace, "--connect", endpoint]
    daemons = run.popen(lookout, "workers", "start", "--count", "1", "--namespace", namespace, "--listen", endpoint)
    try:
        listed = ""
        for _ in range(20):
            done = subprocess.run([lookout, "workers", "list", *zenoh, "--wait-s", "2"], cwd=run.work, capture_output=True, text=True)
            if done.returncode == 0:
                listed = done.stdout
                break
        assert listed, "the daemon answers `lookout workers list`"
        run(lookout, "train", "--env", "pattern_base", "--algo", "a2c", "--steps", "256", "--envs", "2", "--env-overrides", "short.toml",
            "--local-workers", "0", "--no-progress", "--runs-dir", "runs", "--run-name", "fresh", *zenoh)
        out = run(lookout, "eval", "--model", "runs/fresh", "--episodes", "2", "--local-workers", "0", "--out", "eval", *zenoh)
        assert "fresh" in out
        run(lookout, "export", "runs/fresh", "--out", "policy.onnx")
    finally:
        daemons.send_signal(signal.SIGTERM)
        assert daemons.wait(timeout=20) == 0, daemons.stdout.read()[-2000:]
    deployed = run(str(venv / "bin" / "lookout-deploy"), "eval", "--model", "policy.onnx", "--episodes", "2", "--env-overrides", "short.toml")
    assert deployed.strip()
    # No worker answers in this namespace: train starts one from the wheel, venv bin/ off PATH.
    run(lookout, "train", "--env", "pattern_base", "--algo", "a2c", "--steps", "64", "--envs", "2", "--env-overrides", "short.toml",
        "--no-progress", "--runs-dir", "runs", "--run-name", "auto", "--namespace", unique_namespace("auto"), path="/usr/bin:/bin")
    assert (run.work / "runs" / "auto" / "model.zip").is_file()
    print(f"fresh venv: workers start, train, eval, export, deploy eval, auto-start train in {time.perf_counter() - started:.0f} s")


def test_a_prefix_install_puts_the_daemon_where_the_systemd_unit_runs_it(fresh, tmp_path: Path) -> None:
    _, venv, wheels = fresh
    worker_wheel = next(w for w in wheels if w.name.startswith("lookout_worker"))
    prefix = tmp_path / "usr-local"
    subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(venv / "bin" / "python"), "install", "--quiet", "--no-deps", "--no-index",
         "--ignore-installed", "--prefix", str(prefix), str(worker_wheel)],
        check=True,
    )
    unit = (REPO_ROOT / "deploy" / "systemd" / "lookout-worker.service").read_text()
    (exec_start,) = [line for line in unit.splitlines() if line.startswith("ExecStart=")]
    assert exec_start.split("=", 1)[1].split()[0] == "/usr/local/bin/lookout-worker"
    daemon = prefix / "bin" / "lookout-worker"
    assert os.access(daemon, os.X_OK)
    assert "--namespace" in subprocess.run([str(daemon), "--help"], capture_output=True, text=True, check=True).stdout
