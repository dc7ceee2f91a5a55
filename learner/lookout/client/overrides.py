"""Env configuration overrides as the TOML text a worker merges over a preset.

``OpenRequest.config_overrides`` is TOML; the learner accepts ``None``, a TOML string (passed
through, checked to parse), or a nested ``dict`` (``{"reward": {"scale": 2.0},
"episode_steps": 50}``) written out here. The worker validates keys and values against the
simulation's configuration and answers ``InvalidConfig`` naming the dotted key.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping
from typing import Any


def overrides_toml(overrides: None | str | Mapping[str, Any]) -> str:
    """The TOML text for ``overrides`` (``""`` for none)."""
    if overrides is None:
        return ""
    if isinstance(overrides, str):
        try:
            tomllib.loads(overrides)
        except tomllib.TOMLDecodeError as err:
            raise ValueError(f"env_overrides is not valid TOML: {err}") from None
        return overrides
    if isinstance(overrides, Mapping):
        return to_toml(overrides)
    raise TypeError(f"env_overrides must be None, a TOML string or a dict, not {type(overrides).__name__}")


def to_toml(table: Mapping[str, Any]) -> str:
    """Writes a nested mapping as TOML: scalars and lists first, then sub-tables."""
    lines: list[str] = []
    _write_table(table, (), lines)
    return "\n".join(lines) + ("\n" if lines else "")


def _write_table(table: Mapping[str, Any], path: tuple[str, ...], lines: list[str]) -> None:
    scalars = [(k, v) for k, v in table.items() if not isinstance(v, Mapping)]
    tables = [(k, v) for k, v in table.items() if isinstance(v, Mapping)]
    if path and scalars:
        lines.append(f"[{'.'.join(_key(p) for p in path)}]")
    for key, value in scalars:
        lines.append(f"{_key(key)} = {_value(value)}")
    for key, sub in tables:
        _write_table(sub, (*path, key), lines)


def _key(key: str) -> str:
    key = str(key)
    if key and all(c.isalnum() and c.isascii() or c in "_-" for c in key):
        return key
    return json.dumps(key)


def _value(value: Any) -> str:
    if hasattr(value, "item") and not isinstance(value, (list, tuple)):
        value = value.item()  # numpy scalar
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        items = value.tolist() if hasattr(value, "tolist") else value
        return "[" + ", ".join(_value(v) for v in items) + "]"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} as a TOML value")
