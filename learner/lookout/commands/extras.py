"""The optional dependencies of the commands (the ``lookout`` wheel's extras), imported so
that a missing one says which extra installs it instead of ending in a traceback."""

from __future__ import annotations

import importlib
from types import ModuleType

from lookout.wire.errors import LookoutError

#: The extra of ``learner/pyproject.toml`` that installs each optional module.
EXTRA_OF = {"onnx": "export", "matplotlib": "report", "imageio": "report"}


class ExtraMissing(LookoutError, ImportError):
    """An optional dependency of a command is not installed; names the extra that installs it."""


def optional_import(module: str, command: str) -> ModuleType:
    """``module`` imported for ``command``, or :class:`ExtraMissing` naming its extra."""
    top = module.partition(".")[0]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name is None or err.name.partition(".")[0] != top:
            raise  # the module is there but something it imports is not: not an extra's problem
        extra = EXTRA_OF[top]
        raise ExtraMissing(
            f"{command} needs {top}, which this installation lacks: pip install 'lookout[{extra}]'"
        ) from err
