"""Env overrides as TOML text."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from lookout.client.overrides import overrides_toml, to_toml


def test_nested_dicts_round_trip_through_toml() -> None:
    value = {
        "episode_steps": 50,
        "preset": "position_demo",
        "reward": {"ball_visible": 2.0, "demonstration": -1.0},
        "camera": {"noise": {"enabled": True, "sigma": np.float32(0.25)}},
        "list": [1, 2, 3],
        "odd key": "quote \" and \n newline",
    }
    back = tomllib.loads(to_toml(value))
    value["camera"]["noise"]["sigma"] = 0.25
    assert back == value


def test_none_and_strings() -> None:
    assert overrides_toml(None) == ""
    assert overrides_toml("episode_steps = 5\n") == "episode_steps = 5\n"
    with pytest.raises(ValueError, match="not valid TOML"):
        overrides_toml("episode_steps = = 5")
    with pytest.raises(TypeError):
        overrides_toml(5)  # type: ignore[arg-type]
