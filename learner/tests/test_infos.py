"""SB3 info dicts built from a decoded StepReply (the golden one: 3 envs, env 1 terminated)."""

from __future__ import annotations

import numpy as np

from lookout.client import infos
from lookout import wire

from lookout_test_support import GOLDEN_DIR
from test_codec import SPEC, ramp


def golden_reply(**changes) -> wire.StepReplyView:
    """The golden step reply as the learner sees it, with some fields changed."""
    full = wire.decode((GOLDEN_DIR / "step_reply.bin").read_bytes(), wire.MessageKind.StepReply)
    return wire.decode_step_reply(wire.encode(wire.replace(full, **changes)))


def test_ended_episode_gets_terminal_obs_episode_and_metrics() -> None:
    out = infos.new_infos(5)
    env_indices = np.array([2, 3, 4])  # the session hosts global envs 2..4
    infos.fill_episode_ends(out, golden_reply(), env_indices, SPEC, elapsed_s=1.2345678)
    ended = out[3]  # slot 1 -> global env 3
    assert ended["TimeLimit.truncated"] is False  # terminated, not truncated
    term = ended["terminal_observation"]
    np.testing.assert_array_equal(term["vec"], ramp(4, 10.0, 0.5))
    assert term["map"].shape == (2, 3, 4) and term["map"].dtype == np.uint8
    assert term["map"].ravel()[0] == 200
    assert term["vec"].flags.writeable and term["vec"].flags.owndata is False  # rows of one owned copy
    assert ended["episode"] == {"r": 3.5, "l": 17, "t": 1.234568}
    assert ended["lookout.metrics"] == {"upright_fraction": 0.875, "mean_offset_m": 0.4375}, "named by the spec"
    assert "lookout.worker_lost" not in ended
    for i in (0, 1, 2, 4):
        assert out[i] == {"TimeLimit.truncated": False}


def test_truncation_sets_time_limit_truncated() -> None:
    reply = golden_reply(terminated=bytes([0, 0, 0]), truncated=bytes([0, 1, 0]))
    out = infos.new_infos(3)
    infos.fill_episode_ends(out, reply, np.arange(3), SPEC, 0.0)
    assert out[1]["TimeLimit.truncated"] is True


def test_box_spec_gives_array_terminal_observation() -> None:
    reply = golden_reply(terminal_maps=b"")
    box = wire.replace(SPEC, spaces=wire.replace(SPEC.spaces, map_shape=None))
    out = infos.new_infos(3)
    infos.fill_episode_ends(out, reply, np.arange(3), box, 0.0)
    np.testing.assert_array_equal(out[1]["terminal_observation"], ramp(4, 10.0, 0.5))


def test_lost_worker_envs_are_truncated_with_their_last_obs() -> None:
    last = np.arange(12, dtype=np.float32).reshape(3, 4)
    out = infos.new_infos(3)
    infos.fill_worker_lost(out, np.array([0, 2]), last)
    for i in (0, 2):
        assert out[i]["TimeLimit.truncated"] is True
        assert out[i]["lookout.worker_lost"] is True
        assert "episode" not in out[i]
        np.testing.assert_array_equal(out[i]["terminal_observation"], last[i])
    assert out[1] == {"TimeLimit.truncated": False}
    last[0, 0] = 99.0  # the terminal observation is a copy
    assert out[0]["terminal_observation"][0] == 0.0


def test_lost_worker_dict_obs() -> None:
    last = {"vec": np.zeros((2, 4), np.float32), "map": np.ones((2, 2, 3, 4), np.uint8)}
    out = infos.new_infos(2)
    infos.fill_worker_lost(out, np.array([1]), last)
    assert set(out[1]["terminal_observation"]) == {"vec", "map"}
    assert out[1]["terminal_observation"]["map"].shape == (2, 3, 4)
