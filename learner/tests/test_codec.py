"""The Python wire codec against the golden byte files of ``proto/golden/`` (values as listed in
``proto/golden/README.md``), and its behaviour on truncated, garbage and wrong-version input."""

from __future__ import annotations

import re

import numpy as np
import pytest

from lookout.wire import codec, errors
from lookout.wire import messages as m

from lookout_test_support import GOLDEN_DIR, REPO_ROOT
from fake_worker import encode_control_reply, encode_goodbye, encode_step_error, encode_step_reply, encode_worker_info

LEARNER = "learner-1"
SESSION = 42


def golden(name: str) -> bytes:
    return (GOLDEN_DIR / f"{name}.bin").read_bytes()


def ramp(n: int, start: float, step: float) -> np.ndarray:
    return (start + step * np.arange(n)).astype(np.float32)


def byte_run(n: int, start: int) -> np.ndarray:
    return ((start + np.arange(n)) % 256).astype(np.uint8)


SPEC = m.EnvSpec(
    preset="pattern_base",
    profile="default",
    obs_dim=4,
    obs_parts=[m.ObsPart("ball", 2), m.ObsPart("robots", 2)],
    map_shape=(2, 3, 4),
    action_dim=2,
    action_low=-1.0,
    action_high=1.0,
    episode_steps=500,
    dt_s=0.0625,
    config_toml='preset = "pattern_base"\n',
)

#: The capability of every golden message: the bytes 0xA0 ... 0xAF.
CAPABILITY = bytes(range(0xA0, 0xB0))

# --------------------------------------------------------------------------- learner-sent
REQUESTS = {
    "control_request_open": m.OpenRequest(
        LEARNER, SESSION, "pattern_base", "[reward]\nscale = 2.0\n", "default", 1234, [0, 1, 2], [0, 5, 7]
    ),
    "control_request_reset": m.ResetRequest(LEARNER, SESSION, CAPABILITY, 99, "{}"),
    "control_request_close": m.CloseRequest(LEARNER, SESSION, CAPABILITY),
    "control_request_get_attr": m.GetAttrRequest(LEARNER, SESSION, CAPABILITY, "render_mode", [0, 2]),
    "control_request_set_attr": m.SetAttrRequest(LEARNER, SESSION, CAPABILITY, "difficulty", "0.5", []),
    "control_request_render": m.RenderRequest(LEARNER, SESSION, CAPABILITY, [1], 20),
    "control_request_evaluate": m.EvaluateRequest(
        LEARNER, SESSION, "position_base", "metrics.coverage_cells_per_m = 1\n", "default", 3, [0, 5], "entropy"
    ),
}


@pytest.mark.parametrize("name", sorted(REQUESTS))
def test_control_requests_encode_to_the_golden_bytes(name: str) -> None:
    assert codec.encode_control_request(REQUESTS[name]) == golden(name)


@pytest.mark.parametrize("name", sorted(REQUESTS))
def test_control_requests_decode_back(name: str) -> None:
    assert codec.decode_control_request(golden(name)) == REQUESTS[name]


def test_step_request_encodes_to_the_golden_bytes() -> None:
    actions = ramp(6, -0.5, 0.25)
    assert codec.encode_step_request(SESSION, 7, actions, CAPABILITY) == golden("step_request")
    decoded = codec.decode_step_request(golden("step_request"))
    assert (decoded.session_id, decoded.seq, decoded.capability) == (SESSION, 7, CAPABILITY)
    np.testing.assert_array_equal(decoded.actions, actions)


def test_step_request_encoder_reuses_its_buffer_and_casts() -> None:
    enc = codec.StepRequestEncoder(SESSION, CAPABILITY, 6)
    enc.encode(1, np.zeros((3, 2)))
    actions64 = ramp(6, -0.5, 0.25).astype(np.float64).reshape(3, 2)
    out = enc.encode(7, actions64)
    assert out is enc.buf
    assert bytes(out) == golden("step_request")
    # a non-contiguous slice of a bigger batch works too
    big = np.zeros((5, 4))
    big[1:4, ::2] = actions64
    assert bytes(enc.encode(7, big[1:4, ::2])) == golden("step_request")


def test_learner_info() -> None:
    info = m.LearnerInfo(
        LEARNER, "0.1.0", 1, "gpu-box", 4242, "pattern_base", 12,
        [m.LearnerSession("w-0", SESSION, 8), m.LearnerSession("w-1", 43, 4)],
        987654, 2048.75, 2, 1, 3, 60.5,
    )
    assert codec.encode_learner_info(info) == golden("learner_info")
    assert codec.decode_learner_info(golden("learner_info")) == info


# --------------------------------------------------------------------------- worker-sent
def test_worker_info() -> None:
    info = codec.decode_worker_info(golden("worker_info"))
    assert info == m.WorkerInfo(
        "w-0", "0.1.0", 1, "host-a", 2, 64, 61, ["pattern_base", "fast"], 1, 123456789, 500000.5, 3, 2, 5, 12.25
    )
    assert encode_worker_info(info) == golden("worker_info")


def test_control_reply_opened() -> None:
    reply = codec.decode_control_reply(golden("control_reply_opened"))
    assert reply == m.Opened(SESSION, CAPABILITY, SPEC)
    assert reply.spec.map_len == 24
    assert encode_control_reply(reply) == golden("control_reply_opened")


def test_control_reply_reset() -> None:
    reply = codec.decode_control_reply(golden("control_reply_reset"))
    assert isinstance(reply, m.ObservationBatch)
    assert (reply.session_id, reply.num_envs) == (SESSION, 3)
    assert reply.obs.dtype == np.float32 and reply.maps.dtype == np.uint8
    np.testing.assert_array_equal(reply.obs, ramp(12, 0.0, 0.25))
    np.testing.assert_array_equal(reply.maps, byte_run(72, 0))
    assert encode_control_reply(reply) == golden("control_reply_reset")


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("control_reply_closed", m.Closed()),
        ("control_reply_attr_set", m.AttrSet()),
        ("control_reply_attr", m.Attr(["null", '"rgb_array"'])),
        ("control_reply_error", m.ErrorReply(m.ErrorCode.CapacityExhausted, "worker w-0 has 0 free slots, 3 requested")),
    ],
)
def test_small_control_replies(name: str, value: m.ControlReply) -> None:
    assert codec.decode_control_reply(golden(name)) == value
    assert encode_control_reply(value) == golden(name)


def test_error_reply_names_its_code() -> None:
    reply = codec.decode_control_reply(golden("control_reply_error"))
    assert reply.code.name == "CapacityExhausted" and reply.code == 3


def test_control_reply_rendered() -> None:
    reply = codec.decode_control_reply(golden("control_reply_rendered"))
    assert isinstance(reply, m.Rendered)
    assert (reply.width_px, reply.height_px) == (4, 2)
    images = reply.images()
    assert images.shape == (1, 2, 4, 3)
    np.testing.assert_array_equal(images.ravel(), 10 * np.arange(24, dtype=np.uint8))
    assert encode_control_reply(reply) == golden("control_reply_rendered")


def test_control_reply_evaluated() -> None:
    reply = codec.decode_control_reply(golden("control_reply_evaluated"))
    assert reply == m.Evaluated(1, 2, [m.GameResult(5, 12.5, 400, 0.75, 0.125, 0.5, 0.25, 0.375, 1.5, 0.3125, 0.1875, 0.0625, np.zeros(0))])
    assert reply.games[0].coverage_counts.tolist() == [7, 0]
    assert encode_control_reply(reply) == golden("control_reply_evaluated")


def test_step_reply() -> None:
    r = codec.decode_step_reply(golden("step_reply"))
    assert (r.session_id, r.seq, r.num_envs, r.step_time_us) == (SESSION, 7, 3, 250)
    np.testing.assert_array_equal(r.rewards, [1.0, -0.5, 0.25])
    np.testing.assert_array_equal(r.terminated, [0, 1, 0])
    np.testing.assert_array_equal(r.truncated, [0, 0, 0])
    assert r.episodes.dtype == m.EPISODE_DTYPE and r.episodes.shape == (1,)
    assert r.episodes[0].tolist() == (1, 17, 3.5, 0.75, 0.125, 0.5, 0.25, 0.875, 1.5, 0.625, 0.4375, 0)
    np.testing.assert_array_equal(r.terminal_obs, ramp(4, 10.0, 0.5))
    np.testing.assert_array_equal(r.terminal_maps, byte_run(24, 200))
    np.testing.assert_array_equal(r.obs, ramp(12, -1.0, 0.25))
    np.testing.assert_array_equal(r.maps, byte_run(72, 0))
    assert not r.obs.flags.writeable, "hot-path arrays are views of the payload, not copies"
    assert encode_step_reply(r) == golden("step_reply")


def test_step_error_and_goodbye() -> None:
    err = codec.decode_step_error(golden("step_error"))
    assert err == m.StepError(SESSION, 8, m.ErrorCode.BadRequest, "expected 6 actions (3 envs x 2), got 5")
    assert encode_step_error(err) == golden("step_error")
    bye = codec.decode_goodbye(golden("goodbye"))
    assert bye == m.Goodbye("w-0", "SIGTERM")
    assert encode_goodbye(bye) == golden("goodbye")


def test_episode_dtype_matches_the_rust_docs() -> None:
    text = (REPO_ROOT / "proto" / "src" / "step.rs").read_text()
    doc = text[text.index("numpy dtype") : text.index("pub struct EpisodeEnd")]
    fields = re.findall(r'\("(\w+)", "([<u]\w+)"\)', doc)
    assert fields == [(name, m.EPISODE_DTYPE.fields[name][0].str.replace("|", "")) for name in m.EPISODE_DTYPE.names]
    assert m.EPISODE_DTYPE.itemsize == 81


# --------------------------------------------------------------------------- bad input
DECODERS = {
    "worker_info": codec.decode_worker_info,
    "learner_info": codec.decode_learner_info,
    "control_reply_opened": codec.decode_control_reply,
    "control_reply_reset": codec.decode_control_reply,
    "control_reply_attr": codec.decode_control_reply,
    "control_reply_error": codec.decode_control_reply,
    "control_reply_rendered": codec.decode_control_reply,
    "step_reply": codec.decode_step_reply,
    "step_error": codec.decode_step_error,
    "goodbye": codec.decode_goodbye,
    "control_request_open": codec.decode_control_request,
    "step_request": codec.decode_step_request,
}


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_every_truncation_is_refused(name: str) -> None:
    data = golden(name)
    for cut in range(len(data)):
        with pytest.raises(errors.Truncated):
            DECODERS[name](data[:cut])


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_trailing_bytes_are_refused(name: str) -> None:
    with pytest.raises(errors.TrailingBytes, match="2 trailing bytes"):
        DECODERS[name](golden(name) + b"\0\0")


def test_another_protocol_version_names_both_versions() -> None:
    data = bytearray(golden("step_reply"))
    data[4:6] = (3).to_bytes(2, "little")
    with pytest.raises(errors.ProtocolVersionMismatch) as caught:
        codec.decode_step_reply(bytes(data))
    assert (caught.value.ours, caught.value.theirs) == (2, 3)
    assert "this peer speaks v2, the message is v3" in str(caught.value)


def test_wrong_and_unknown_kinds_are_named() -> None:
    with pytest.raises(errors.WrongKind, match=r"expected StepReply \(kind 5\), found Goodbye \(kind 7\)"):
        codec.decode_step_reply(golden("goodbye"))
    for bad in (0, 11, 255):
        data = bytearray(golden("goodbye"))
        data[6] = bad
        with pytest.raises(errors.UnknownKind, match=f"byte {bad} \\(this peer knows kinds 1 to 10\\)"):
            codec.decode_goodbye(bytes(data))


def test_garbage_is_not_a_lookout_message() -> None:
    for junk in (b"{", b'{"json": true}', b"\x00" * 64, b"LKX\x00\x01\x00\x05"):
        with pytest.raises(errors.BadMagic):
            codec.decode_step_reply(junk)


def test_hostile_lengths_are_refused_before_use() -> None:
    data = bytearray(golden("step_reply"))
    data[31:39] = (2**62).to_bytes(8, "little")  # rewards count
    with pytest.raises(errors.TooLarge):
        codec.decode_step_reply(bytes(data))
    data[31:39] = (1000).to_bytes(8, "little")
    with pytest.raises(errors.Truncated):
        codec.decode_step_reply(bytes(data))
    info = bytearray(golden("worker_info"))
    info[7:15] = (2**40).to_bytes(8, "little")  # worker_id length
    with pytest.raises(errors.TooLarge):
        codec.decode_worker_info(bytes(info))


def test_bad_enum_bool_and_utf8_are_malformed() -> None:
    error = bytearray(golden("control_reply_error"))
    error[7:11] = (9).to_bytes(4, "little")  # ControlReply variant
    with pytest.raises(errors.Malformed, match="variant index 9"):
        codec.decode_control_reply(bytes(error))
    error = bytearray(golden("control_reply_error"))
    error[11:15] = (9).to_bytes(4, "little")  # ErrorCode 9 does not exist
    with pytest.raises(errors.Malformed, match="ErrorCode"):
        codec.decode_control_reply(bytes(error))
    reply = bytearray(golden("step_reply"))
    reply[81 + m.EPISODE_DTYPE.itemsize - 1] = 2  # EpisodeEnd.worker_lost, its last byte
    with pytest.raises(errors.Malformed, match="bool"):
        codec.decode_step_reply(bytes(reply))
    bye = bytearray(golden("goodbye"))
    bye[15] = 0xFF  # first byte of worker_id
    with pytest.raises(errors.Malformed, match="UTF-8"):
        codec.decode_goodbye(bytes(bye))


def test_oversized_payload_is_refused() -> None:
    with pytest.raises(errors.TooLarge):
        codec.decode_step_reply(b"LKT\0\x02\x00\x05" + bytes(codec.MAX_MESSAGE_BYTES))


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_random_corruption_gives_a_message_or_a_decode_error(name: str) -> None:
    rng = np.random.default_rng(0)
    data = golden(name)
    for _ in range(300):
        mutated = bytearray(data)
        for at in rng.integers(7, len(data), size=rng.integers(1, 4)):
            mutated[at] = int(rng.integers(0, 256))
        try:
            DECODERS[name](bytes(mutated))
        except errors.DecodeError:
            pass
