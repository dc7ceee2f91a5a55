"""Where a result came from, in one JSON-able dict that every record carries under
``"provenance"``: ``run.json`` (``lookout train``, and each cell of ``lookout experiment``), the
eval files (``lookout eval``) and ``report.json`` / ``report.md`` (``lookout report``).

- ``code``: the git commit of the lookout checkout this package was imported from, whether its
  files differed from that commit (``dirty``: changed tracked files or untracked ones that are
  not ignored) and, when they did, a SHA-256 of the differences (two dirty runs with the same
  hash ran the same code); ``"unknown"`` when the package is not a git checkout's
  ``learner/lookout`` (a wheel install) or git is missing.
- ``command``: ``sys.argv``, shell-quoted (:func:`shlex.join`): what to type to run it again.
- ``machine``: host, CPU model (``/proc/cpuinfo``), the torch kernel widths the CPU can run
  (:func:`cpu_capabilities`), cores, the kernels torch runs (``torch.backends.cpu.
  get_cpu_capability()``, pinned by ``--torch-capability``: :mod:`lookout.commands.torch_pin`),
  its intra- and inter-op threads, and the environment variables that steer them.
- ``versions``: of everything that shapes a run (:func:`versions`).

:func:`policy_sha256` names a policy's weights, so two records say whether they trained or
evaluated the same network to the bit.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

#: What a fact is recorded as when it cannot be found out.
UNKNOWN = "unknown"
#: Environment variables that change which kernels torch, MKL and oneDNN run, or on how many threads.
KERNEL_ENV_VARS = ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA", "MKL_CBWR", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: The CPU flags (``/proc/cpuinfo``) each of torch's x86 kernel widths needs, as ATen checks them
#: before it picks the width itself (``aten/src/ATen/native/DispatchStub.cpp``).
CAPABILITY_CPU_FLAGS = {
    "default": frozenset(),
    "avx2": frozenset({"avx2", "fma"}),
    "avx512": frozenset({"avx512f", "avx512bw", "avx512vl", "avx512dq", "fma"}),
}
#: How long one git command may take, s.
GIT_TIMEOUT_S = 10.0


def provenance() -> dict:
    """The code, command, machine and versions of this process (see the module docs)."""
    return {"code": code(), "command": command_line(), "machine": machine(), "versions": versions()}


# --------------------------------------------------------------------------- code
def source_checkout() -> Path | None:
    """The git checkout whose ``learner/lookout`` this package is, or None (a wheel install,
    or a copy outside any checkout)."""
    package = Path(__file__).resolve().parents[1]
    root = package.parents[1]
    if package != root / "learner" / "lookout" or not (root / ".git").exists():
        return None
    return root


def git(root: Path, *args: str) -> bytes | None:
    """The stdout of ``git -C root args``, or None when git is missing or fails."""
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, timeout=GIT_TIMEOUT_S)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout if done.returncode == 0 else None


def code() -> dict:
    """``{"commit", "dirty", "diff_sha256"}`` of the checkout this package runs from, each
    :data:`UNKNOWN` when it is none; ``diff_sha256`` (None for a clean tree) hashes
    ``git diff HEAD`` and the untracked files that are not ignored, names and contents."""
    root = source_checkout()
    commit = git(root, "rev-parse", "HEAD") if root else None
    if commit is None:
        return {"commit": UNKNOWN, "dirty": UNKNOWN, "diff_sha256": UNKNOWN}
    diff = git(root, "diff", "HEAD", "--no-ext-diff", "--binary")
    untracked = git(root, "ls-files", "--others", "--exclude-standard", "-z")
    if diff is None or untracked is None:
        return {"commit": commit.decode().strip(), "dirty": UNKNOWN, "diff_sha256": UNKNOWN}
    digest = hashlib.sha256(diff)
    for name in sorted(filter(None, untracked.split(b"\0"))):
        digest.update(b"\0" + name + b"\0")
        digest.update(untracked_bytes(root / os.fsdecode(name)))
    dirty = bool(diff or untracked)
    return {"commit": commit.decode().strip(), "dirty": dirty, "diff_sha256": digest.hexdigest() if dirty else None}


def untracked_bytes(path: Path) -> bytes:
    """The contents of an untracked file (empty when it cannot be read, e.g. a socket)."""
    try:
        return path.read_bytes()
    except OSError:
        return b""


def command_line() -> str:
    """``sys.argv`` as one shell-quoted string."""
    return shlex.join(sys.argv)


# --------------------------------------------------------------------------- machine
def cpuinfo_field(name: str) -> str | None:
    """The first ``name : value`` of ``/proc/cpuinfo`` (None off Linux, or when absent)."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        return None
    return next((line.split(":", 1)[1].strip() for line in lines if line.split(":", 1)[0].strip() == name), None)


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what ``platform`` says, else :data:`UNKNOWN`."""
    return cpuinfo_field("model name") or platform.processor() or UNKNOWN


def cpu_flags() -> set[str] | None:
    """The CPU's feature flags (``/proc/cpuinfo``), None when they cannot be read."""
    flags = cpuinfo_field("flags")
    return None if flags is None else set(flags.split())


def cpu_capabilities() -> list[str] | None:
    """The torch kernel widths of :data:`CAPABILITY_CPU_FLAGS` this CPU can run, narrowest
    first; None when its flags cannot be read (no ``/proc/cpuinfo``)."""
    flags = cpu_flags()
    if flags is None:
        return None
    return [name for name, needed in CAPABILITY_CPU_FLAGS.items() if needed <= flags]


def machine() -> dict:
    """The host, its CPU and cores, the kernels and threads torch runs on it, and the
    environment variables of :data:`KERNEL_ENV_VARS` (None: unset)."""
    import torch

    return {
        "host": platform.node(),
        "os": f"{platform.system()} {platform.release()}",
        "cpu_model": cpu_model(),
        "cpu_capabilities": cpu_capabilities(),
        "cores": os.cpu_count(),
        "usable_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "torch_capability": torch.backends.cpu.get_cpu_capability(),
        "torch_threads": torch.get_num_threads(),
        "torch_interop_threads": torch.get_num_interop_threads(),
        "env": {name: os.environ.get(name) for name in KERNEL_ENV_VARS},
    }


# --------------------------------------------------------------------------- versions
def versions() -> dict:
    """Versions of everything that shapes a run (``sb3_contrib`` None when not installed,
    ``mkl`` None when torch was built without it)."""
    from importlib import metadata

    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    from lookout.version import __version__
    from lookout.wire import PROTOCOL_VERSION

    return {
        "lookout": __version__,
        "protocol": PROTOCOL_VERSION,
        "stable_baselines3": stable_baselines3.__version__,
        "sb3_contrib": installed_version("sb3-contrib"),
        "torch": torch.__version__,
        "mkl": mkl_version(),
        "gymnasium": gymnasium.__version__,
        "numpy": numpy.__version__,
        # The zenoh module has no __version__: the installed distribution's.
        "eclipse_zenoh": metadata.version("eclipse-zenoh"),
        "python": platform.python_version(),
    }


def installed_version(distribution: str) -> str | None:
    """The installed version of ``distribution``, None when it is not installed."""
    from importlib import metadata

    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def mkl_version() -> str | None:
    """The MKL torch was built with, as ``torch.__config__.show()`` names it (None: none)."""
    import torch

    if not torch.backends.mkl.is_available():
        return None
    marker = "Math Kernel Library Version "
    line = next((line for line in torch.__config__.show().splitlines() if marker in line), None)
    return line.split(marker, 1)[1].split(" for ")[0].strip() if line else UNKNOWN


# --------------------------------------------------------------------------- weights
def policy_sha256(policy) -> str:
    """SHA-256 of a torch module's weights: for each ``state_dict`` entry in name order, its
    name, dtype, shape and bytes."""
    digest = hashlib.sha256()
    for name, tensor in sorted(policy.state_dict().items()):
        value = tensor.detach().cpu().contiguous()
        digest.update(f"{name}\0{value.dtype}\0{tuple(value.shape)}\0".encode())
        digest.update(value.numpy().tobytes())
    return digest.hexdigest()
