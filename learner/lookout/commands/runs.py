"""A run folder of ``lookout train`` (its ``model.zip``, ``checkpoints/`` and ``run.json``): which
checkpoint a command that takes a run (``export``, ``train --resume``) loads, and its record."""

from __future__ import annotations

import json
import logging
from pathlib import Path

from lookout.wire.errors import LookoutError

log = logging.getLogger("lookout.runs")


class RunError(LookoutError):
    """A run folder or checkpoint that cannot be used; the message names the path."""


def resolve_checkpoint(run_or_checkpoint: str | Path) -> tuple[Path, dict | None]:
    """The checkpoint ``.zip`` and the run record (``run.json`` contents, or None).

    A folder means its ``model.zip`` (else its newest ``checkpoints/*.zip``); a file is the
    checkpoint, and ``run.json`` is looked for beside it and one folder up (``checkpoints/``).
    """
    path = Path(run_or_checkpoint)
    if path.is_dir():
        zips = sorted((path / "checkpoints").glob("*.zip"), key=lambda p: p.stat().st_mtime)
        checkpoint = path / "model.zip" if (path / "model.zip").is_file() else (zips[-1] if zips else None)
        if checkpoint is None:
            raise RunError(f"{path} holds no model.zip and no checkpoints/*.zip: is it a run folder?")
        if checkpoint.parent != path:
            log.warning(">> [run] %s has no model.zip; exporting the newest checkpoint %s", path, checkpoint.name)
        search = [path]
    elif path.is_file():
        checkpoint, search = path, [path.parent, path.parent.parent]
    else:
        raise RunError(f"{path} does not exist: pass a run folder or a checkpoint .zip")
    for folder in search:
        record = folder / "run.json"
        if record.is_file():
            try:
                return checkpoint, json.loads(record.read_text())
            except json.JSONDecodeError as err:
                raise RunError(f"{record} is not valid JSON: {err}") from err
    return checkpoint, None
