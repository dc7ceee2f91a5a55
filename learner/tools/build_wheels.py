"""Builds the wheels of ``make wheels`` into ``dist/``: the binaries from the workspace's release
build, with no compile of their own, and the learner by maturin.

- ``lookout-<v>-cp311-abi3-manylinux_2_<N>_<arch>.whl``: the learner with its codec extension
  ``lookout._wire`` (``maturin build --release``, which compiles ``proto/python`` and tags the
  wheel with the newest glibc it needs; abi3: one wheel for every CPython from 3.11);
- ``lookout_worker-<v>-py3-none-<platform>.whl``: ``lookout-worker`` and ``lookout-router``;
- ``lookout_deploy-<v>-py3-none-<platform>.whl``: ``lookout-deploy``.

The binary wheels are assembled by hand, as the wheel format (PEP 427) lays them out: the
binaries, stripped of debug info, in ``<name>-<v>.data/scripts/`` (pip installs them executable
into the environment's ``bin/``, where :func:`lookout.client.local_workers.find_worker_binary`
looks), ``METADATA``, ``WHEEL`` (``Root-Is-Purelib: false``) and a ``RECORD`` of sha256 hashes.
maturin's ``bindings = "bin"`` would compile the workspace a second time; this reuses
``target/release``. The platform tag is ``manylinux_2_<N>_<arch>``, N the newest ``GLIBC_2.N``
symbol version the binaries need (they link only libc, libm, libgcc_s and the loader, which the
manylinux policy allows); ``--plain-linux`` tags ``linux_<arch>`` instead.

    python learner/tools/build_wheels.py [--target target/release] [--out dist]
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: The dynamic libraries the manylinux policy lets a wheel's binaries link.
MANYLINUX_LIBS = {"libc.so.6", "libm.so.6", "libgcc_s.so.1", "libpthread.so.0", "libdl.so.2", "librt.so.1", "ld-linux-x86-64.so.2", "ld-linux-aarch64.so.1", "linux-vdso.so.1"}


@dataclass(frozen=True)
class BinaryWheel:
    """A wheel that carries release binaries as scripts."""

    name: str
    binaries: tuple[str, ...]
    summary: str


WHEELS = (
    BinaryWheel("lookout-worker", ("lookout-worker", "lookout-router"), "The lookout rollout worker daemon (lookout-worker) and a plain Zenoh router (lookout-router), prebuilt."),
    BinaryWheel("lookout-deploy", ("lookout-deploy",), "lookout-deploy: the ONNX head-behaviour policy runtime (tract), prebuilt."),
)


class WheelError(RuntimeError):
    """A binary is missing or links what a wheel cannot carry."""


def version() -> str:
    """The learner's version, which the binary wheels share (``lookout[worker]`` pins it)."""
    return tomllib.loads((REPO / "learner" / "pyproject.toml").read_text())["project"]["version"]


def needed_glibc(binary: Path) -> int:
    """N of the newest ``GLIBC_2.N`` symbol version in the binary's dynamic string table."""
    versions = [int(v) for v in re.findall(rb"GLIBC_2\.(\d+)", binary.read_bytes())]
    return max(versions, default=17)


def check_libraries(binary: Path) -> None:
    """Raises when the binary links a library outside the manylinux policy."""
    if shutil.which("ldd") is None:
        return
    out = subprocess.run(["ldd", str(binary)], capture_output=True, text=True, check=True).stdout
    linked = {Path(line.split()[0]).name for line in out.splitlines() if line.strip()}
    extra = sorted(linked - MANYLINUX_LIBS)
    if extra:
        raise WheelError(f"{binary.name} links {', '.join(extra)}, which a manylinux wheel cannot assume on the host")


def platform_tag(binaries: list[Path], plain_linux: bool) -> str:
    arch = platform.machine()
    if plain_linux:
        return f"linux_{arch}"
    return f"manylinux_2_{max(needed_glibc(b) for b in binaries)}_{arch}"


def _record_line(arcname: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{arcname},sha256={digest},{len(data)}"


def write_wheel(out_dir: Path, wheel: BinaryWheel, target: Path, plain_linux: bool) -> Path:
    """Assembles one binary wheel in ``out_dir`` and returns its path."""
    sources = [target / b for b in wheel.binaries]
    missing = [str(s) for s in sources if not s.is_file()]
    if missing:
        raise WheelError(f"missing {', '.join(missing)}: run `make build` (cargo build --release --workspace) first")
    v, dist = version(), wheel.name.replace("-", "_")
    tag = f"py3-none-{platform_tag(sources, plain_linux)}"
    path = out_dir / f"{dist}-{v}-{tag}.whl"
    info = f"{dist}-{v}.dist-info"
    metadata = (
        f"Metadata-Version: 2.1\nName: {wheel.name}\nVersion: {v}\nSummary: {wheel.summary}\n"
        "License: MIT\nRequires-Python: >=3.8\n"
    ).encode()
    wheel_file = f"Wheel-Version: 1.0\nGenerator: lookout build_wheels.py\nRoot-Is-Purelib: false\nTag: {tag}\n".encode()
    records = []
    with tempfile.TemporaryDirectory() as tmp, zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=6) as zf:
        for source in sources:
            check_libraries(source)
            stripped = Path(tmp) / source.name
            shutil.copy2(source, stripped)
            if shutil.which("strip"):
                subprocess.run(["strip", "--strip-debug", str(stripped)], check=True)
            data = stripped.read_bytes()
            arcname = f"{dist}-{v}.data/scripts/{source.name}"
            entry = zipfile.ZipInfo(arcname, date_time=(2020, 1, 1, 0, 0, 0))
            entry.external_attr = (0o100755 << 16)
            entry.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(entry, data)
            records.append(_record_line(arcname, data))
        for name, data in (("METADATA", metadata), ("WHEEL", wheel_file)):
            zf.writestr(f"{info}/{name}", data)
            records.append(_record_line(f"{info}/{name}", data))
        records.append(f"{info}/RECORD,,")
        zf.writestr(f"{info}/RECORD", "\n".join(records) + "\n")
    return path


def learner_wheel(out_dir: Path) -> Path:
    """The ``lookout`` wheel, built by maturin from ``learner/`` (it leaves nothing there; the
    extension compiles into ``proto/python/target``)."""
    for old in out_dir.glob("lookout-*.whl"):
        old.unlink()
    subprocess.run(
        [sys.executable, "-m", "maturin", "build", "--quiet", "--release", "--out", str(out_dir)], cwd=REPO / "learner", check=True
    )
    (built,) = out_dir.glob("lookout-*.whl")
    return built


def build(out_dir: Path, target: Path, plain_linux: bool = False, learner: bool = True) -> list[Path]:
    """Every wheel of the module docs in ``out_dir``; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [write_wheel(out_dir, w, target, plain_linux) for w in WHEELS]
    return ([learner_wheel(out_dir)] if learner else []) + paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=Path, default=REPO / "target" / "release", help="where the release binaries are")
    parser.add_argument("--out", type=Path, default=REPO / "dist", help="where the wheels go")
    parser.add_argument("--plain-linux", action="store_true", help="tag linux_<arch> instead of manylinux_2_<N>_<arch>")
    args = parser.parse_args(argv)
    try:
        paths = build(args.out, args.target, args.plain_linux)
    except WheelError as err:
        print(f">> [wheels] error: {err}", file=sys.stderr)
        return 1
    for p in paths:
        print(f">> [wheels] {p} ({p.stat().st_size / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
