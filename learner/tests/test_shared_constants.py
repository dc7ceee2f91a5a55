"""The constants Python shares with the Rust programs, checked against the one table both
sides read: ``proto/constants/shared.json`` (the Rust tests check their copies against it too).

- the Zenoh config a learner uses without ``--config`` (what ``lookout-worker`` uses), read
  back from the ``zenoh.Config`` object, and the lease it announces;
- the resolution of the evaluation's coverage counts;
- the ONNX metadata ``lookout export`` writes and ``lookout-deploy`` reads: the format
  version, what the ``action`` output is, and that every key deploy requires is written.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import pytest
from gymnasium import spaces

from lookout.client.transport import DEFAULT_LEASE_MS, RACY_LINK_PROTOCOLS, local_default_config, make_config
from lookout.commands.export import ACTION_OUTPUT, EXPORT_FORMAT, env_spec_of, onnx_metadata
from lookout_test_support import REPO_ROOT

SHARED = json.loads((REPO_ROOT / "proto" / "constants" / "shared.json").read_text())
LEASE_KEY = "transport/link/tx/lease"


def config_value(config, key: str):
    return json.loads(config.get_json(key))


@pytest.mark.parametrize("key", sorted(SHARED["zenoh_local_default"]))
def test_the_local_default_zenoh_config_is_the_shared_one(key: str) -> None:
    assert config_value(local_default_config(), key) == SHARED["zenoh_local_default"][key]


def test_the_learner_builds_the_local_default_with_the_shared_lease(monkeypatch) -> None:
    monkeypatch.delenv("ZENOH_CONFIG", raising=False)
    config = make_config()
    for key, value in SHARED["zenoh_local_default"].items():
        assert config_value(config, key) == value, key
    assert DEFAULT_LEASE_MS == SHARED["default_lease_ms"]
    assert config_value(config, LEASE_KEY) == SHARED["default_lease_ms"]


def tiny_spec(**extra) -> dict:
    parts = [{"name": "base_position", "dims": 2}, {"name": "ball", "dims": 3}]
    return env_spec_of(None, {"preset": "pattern_base", "obs_parts": parts, "obs_dim": 5, "action_dim": 2, **extra})


def metadata_of(spec: dict) -> dict[str, str]:
    model = SimpleNamespace(action_space=spaces.Box(-1.0, 1.0, (2,)), num_timesteps=0)
    return onnx_metadata(model, spec, ["obs"], Path("model.zip"), None, std=None)


def test_the_onnx_metadata_has_the_shared_format_and_action_output() -> None:
    table = SHARED["onnx_metadata"]
    assert EXPORT_FORMAT == table["export_format"]
    assert ACTION_OUTPUT == table["action_output"]
    meta = metadata_of(tiny_spec())
    assert meta["lookout.export_format"] == table["export_format"]
    assert meta["lookout.action_output"] == table["action_output"]


def test_the_onnx_metadata_has_every_required_key() -> None:
    table = SHARED["onnx_metadata"]
    meta = metadata_of(tiny_spec())
    assert [key for key in table["required_keys"] if key not in meta] == []
    assert [key for key in table["optional_keys"] if key in meta] == []


def test_the_onnx_metadata_has_the_optional_keys_when_the_spec_does() -> None:
    meta = metadata_of(tiny_spec(config_toml='preset = "pattern_base"\n'))
    assert [key for key in SHARED["onnx_metadata"]["optional_keys"] if key not in meta] == []


def test_the_link_protocols_warned_of_are_the_shared_ones() -> None:
    assert list(RACY_LINK_PROTOCOLS) == SHARED["racy_link_protocols"]
