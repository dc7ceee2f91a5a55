"""Pinning torch's CPU kernels and threads, so that the same training gives the same weights
on every host that can run the pinned kernels.

Torch runs one of several builds of its vectorised kernels (ATen's ``DispatchStub``:
``default``, ``avx2``, ``avx512`` on x86), the widest the CPU has, chosen when it first runs
an operation; oneDNN (the convolutions of the ``*_maps`` presets' CNN) likewise picks its
instruction set on first use. Kernels of other widths add in other orders, so one training
gives other weights on an AVX-512 host than on an AVX2 one (measured in docs/operations.md,
"Reproducible training"). :func:`pin_capability` sets ``ATEN_CPU_CAPABILITY`` and
``ONEDNN_MAX_CPU_ISA`` before that first operation and checks that torch took it; a CPU that
lacks the pinned width is refused (torch would die of an illegal instruction). MKL, which
does the matrix products, reads ``MKL_CBWR`` when torch loads, before any flag is parsed:
export it before the command to pin MKL too (its effect is documented there).

``--torch-capability`` (every command that learns or plays a policy) and the grid keys
``torch_capability`` / ``torch_threads`` (``lookout experiment``) call :func:`apply_pins`; the
records name what torch ran (:mod:`lookout.commands.provenance`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from lookout.commands.provenance import CAPABILITY_CPU_FLAGS, cpu_flags

#: The flag that pins the kernels, as error messages name it.
CAPABILITY_FLAG = "--torch-capability"


@dataclass(frozen=True)
class Capability:
    """One pinnable kernel width: what ATen and oneDNN are told, and what torch then reports."""

    #: ``ATEN_CPU_CAPABILITY``, also the flag's value.
    aten: str
    #: ``torch.backends.cpu.get_cpu_capability()`` once pinned.
    reported: str
    #: ``ONEDNN_MAX_CPU_ISA``: the oneDNN instruction set of the same width.
    onednn_isa: str


#: The kernel widths a run can pin, narrowest first.
CAPABILITIES = {
    "default": Capability("default", "DEFAULT", "SSE41"),
    "avx2": Capability("avx2", "AVX2", "AVX2"),
    "avx512": Capability("avx512", "AVX512", "AVX512_CORE"),
}
assert CAPABILITIES.keys() == CAPABILITY_CPU_FLAGS.keys()


class TorchPinError(RuntimeError):
    """A pin this process cannot honour; the message says which flag to change."""


def pin_capability(name: str) -> None:
    """Makes torch (and oneDNN) run the kernels of width ``name`` (a :data:`CAPABILITIES`
    key); :class:`TorchPinError` when the CPU lacks them or torch already chose others (the
    environment is then left as it was)."""
    import torch

    capability = CAPABILITIES[name]
    check_cpu_runs(name)
    saved = {var: os.environ.get(var) for var in ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA")}
    os.environ.update(ATEN_CPU_CAPABILITY=capability.aten, ONEDNN_MAX_CPU_ISA=capability.onednn_isa)
    running = torch.backends.cpu.get_cpu_capability()
    if running != capability.reported:
        restore(saved)
        raise TorchPinError(
            f"{CAPABILITY_FLAG} {name}: torch already runs its {running} kernels in this process (it chose them at its "
            f"first operation); set ATEN_CPU_CAPABILITY={capability.aten} and ONEDNN_MAX_CPU_ISA={capability.onednn_isa} "
            "in the environment before starting Python"
        )


def check_cpu_runs(name: str) -> None:
    """:class:`TorchPinError` unless this CPU has the flags of kernel width ``name`` (any CPU
    runs ``default``; others need ``/proc/cpuinfo`` to tell)."""
    flags = cpu_flags()
    needed = CAPABILITY_CPU_FLAGS[name]
    if flags is None and needed:
        raise TorchPinError(f"{CAPABILITY_FLAG} {name}: cannot read this CPU's flags (no /proc/cpuinfo) to check it has them; pin default")
    missing = needed - (flags or set())
    if missing:
        runs = [other for other, flags_of in CAPABILITY_CPU_FLAGS.items() if flags_of <= flags]
        raise TorchPinError(
            f"{CAPABILITY_FLAG} {name}: this CPU cannot run torch's {name} kernels (/proc/cpuinfo lacks "
            f"{' '.join(sorted(missing))}); pin one it can, e.g. {CAPABILITY_FLAG} {runs[-1]} (it runs: {', '.join(runs)})"
        )


def restore(saved: dict[str, str | None]) -> None:
    """Sets each environment variable back to its ``saved`` value (None: unset)."""
    for var, value in saved.items():
        if value is None:
            os.environ.pop(var, None)
        else:
            os.environ[var] = value


def apply_pins(threads: int | None, capability: str | None) -> None:
    """The pins of a command: its kernels (``capability``, :func:`pin_capability`), then at
    most ``threads`` CPU threads in torch's operations (its OpenMP and MKL pools); None leaves
    torch's choice."""
    if capability is not None:
        pin_capability(capability)
    if threads is not None:
        import torch

        torch.set_num_threads(threads)
