"""The learner's wire codec (``lookout._wire``, the Rust ``lookout-proto`` compiled for Python)
against the golden byte files of ``proto/golden/`` (values as listed in
``proto/golden/README.md``), and its behaviour on truncated, garbage and wrong-version input."""

from __future__ import annotations

import re

import numpy as np
import pytest

from lookout import wire
from lookout.wire import errors

from lookout_test_support import GOLDEN_DIR, REPO_ROOT

LEARNER = "learner-1"
SESSION = 42


def golden(name: str) -> bytes:
    return (GOLDEN_DIR / f"{name}.bin").read_bytes()


def ramp(n: int, start: float, step: float) -> np.ndarray:
    return (start + step * np.arange(n)).astype(np.float32)


def byte_run(n: int, start: int) -> np.ndarray:
    return ((start + np.arange(n)) % 256).astype(np.uint8)


#: The two metrics of the golden messages, one of each direction.
METRICS = [
    wire.MetricSpec("upright_fraction", "upright", "1", wire.Better.Higher, True),
    wire.MetricSpec("mean_offset_m", "offset", "m", wire.Better.Lower, False),
]

SPEC = wire.EnvSpec(
    preset="balance",
    profile="default",
    spaces=wire.Spaces(
        obs_dim=4,
        obs_parts=[wire.ObsPart("cart", 2), wire.ObsPart("pole", 2)],
        map_shape=(2, 3, 4),
        action_dim=2,
        action_low=-1.0,
        action_high=1.0,
    ),
    episode_steps=500,
    dt_s=0.0625,
    metrics=METRICS,
    config_toml='preset = "balance"\n',
)

#: The capability of every golden message: the bytes 0xA0 ... 0xAF.
CAPABILITY = bytes(range(0xA0, 0xB0))

#: The two sides of the golden messages' key exchange (proto/golden/README.md).
LEARNER_HANDSHAKE = wire.Handshake.from_secret(b"\x11" * 32)
WORKER_HANDSHAKE = wire.Handshake.from_secret(b"\x22" * 32)
LEARNER_KEY = LEARNER_HANDSHAKE.learner_key(WORKER_HANDSHAKE.share)
WORKER_KEY = WORKER_HANDSHAKE.worker_key(LEARNER_HANDSHAKE.share)

# --------------------------------------------------------------------------- learner-sent
REQUESTS = {
    "control_request_open": wire.OpenRequest(
        LEARNER, SESSION, "pattern_base", "[reward]\nscale = 2.0\n", "default", 1234, [0, 1, 2], [0, 5, 7],
        LEARNER_HANDSHAKE.share,
    ),
    "control_request_reset": wire.ResetRequest(LEARNER, SESSION, CAPABILITY, 99, "{}"),
    "control_request_close": wire.CloseRequest(LEARNER, SESSION, CAPABILITY),
    "control_request_get_attr": wire.GetAttrRequest(LEARNER, SESSION, CAPABILITY, "render_mode", [0, 2]),
    "control_request_set_attr": wire.SetAttrRequest(LEARNER, SESSION, CAPABILITY, "difficulty", "0.5", []),
    "control_request_render": wire.RenderRequest(LEARNER, SESSION, CAPABILITY, [1], 20),
    "control_request_evaluate": wire.EvaluateRequest(
        LEARNER, SESSION, "position_base", "metrics.coverage_cells_per_m = 1\n", "default", 3, [0, 5], "entropy"
    ),
}


@pytest.mark.parametrize("name", sorted(REQUESTS))
def test_control_requests_encode_to_the_golden_bytes(name: str) -> None:
    assert wire.encode(REQUESTS[name]) == golden(name)


@pytest.mark.parametrize("name", sorted(REQUESTS))
def test_control_requests_decode_back(name: str) -> None:
    assert wire.decode(golden(name), wire.MessageKind.ControlRequest) == REQUESTS[name]


def test_step_request_encodes_to_the_golden_bytes() -> None:
    actions = ramp(6, -0.5, 0.25)
    assert wire.encode(wire.StepRequest(SESSION, 7, CAPABILITY, actions)) == golden("step_request")
    decoded = wire.decode(golden("step_request"), wire.MessageKind.StepRequest)
    assert (decoded.session_id, decoded.seq, decoded.capability) == (SESSION, 7, CAPABILITY)
    np.testing.assert_array_equal(decoded.actions, actions)


def test_step_request_encoder_writes_each_step_of_a_session_sealed() -> None:
    enc = wire.StepRequestEncoder(SESSION, CAPABILITY, 6, LEARNER_KEY)
    enc.encode(1, np.zeros((3, 2), np.float32))
    assert enc.encode(7, ramp(6, -0.5, 0.25).reshape(3, 2)) == golden("sealed_step_request")
    # a non-contiguous slice of a bigger float32 batch works too
    big = np.zeros((5, 4), np.float32)
    big[1:4, ::2] = ramp(6, -0.5, 0.25).reshape(3, 2)
    assert enc.encode(7, big[1:4, ::2]) == golden("sealed_step_request")
    assert golden("sealed_step_request")[: -wire.SEAL_LEN] == golden("step_request")


def test_step_request_encoder_refuses_the_wrong_count_and_type() -> None:
    enc = wire.StepRequestEncoder(SESSION, CAPABILITY, 6, LEARNER_KEY)
    with pytest.raises(ValueError, match="steps 6 action values, got 5"):
        enc.encode(1, np.zeros(5, np.float32))
    with pytest.raises(BufferError):
        enc.encode(1, np.zeros(6, np.float64))
    with pytest.raises(ValueError, match="capability is 16 bytes, got 3"):
        wire.StepRequestEncoder(SESSION, b"abc", 6, LEARNER_KEY)


def test_sealed_goldens_open_with_the_other_sides_key_only() -> None:
    request, seq = WORKER_KEY.open(golden("sealed_step_request"), wire.MessageKind.StepRequest)
    assert (seq, request) == (7, wire.decode(golden("step_request"), wire.MessageKind.StepRequest))
    assert WORKER_KEY.open(golden("sealed_control_request_close")) == (REQUESTS["control_request_close"], 3)
    assert LEARNER_KEY.open(golden("sealed_control_reply_closed"), wire.MessageKind.ControlReply) == (wire.Closed(), 3)
    assert WORKER_KEY.seal(golden("control_reply_closed"), 3) == golden("sealed_control_reply_closed")
    _, fault, _ = read_golden_reply(golden("sealed_step_reply"), 7, *batch_of(3))
    assert fault is None
    for key, name in ((LEARNER_KEY, "sealed_step_request"), (WORKER_KEY, "sealed_step_reply")):
        with pytest.raises(errors.Unauthenticated, match="not authenticated by its session's key"):
            key.open(golden(name))  # reflected: sealed for the other direction
    flipped = bytearray(golden("sealed_step_reply"))
    flipped[40] ^= 1
    for payload, seq in ((golden("sealed_step_reply"), 8), (bytes(flipped), 7), (golden("step_reply"), 7)):
        batch = batch_of(3)
        with pytest.raises(errors.Unauthenticated):  # a replay of another step's reply, an altered one, an unsealed one
            read_golden_reply(payload, seq, *batch)
        assert_untouched(batch)


#: The golden step reply, decoded (session 42, step 7, 3 envs; slot 1's episode ended).
GOLDEN_REPLY = wire.decode((GOLDEN_DIR / "step_reply.bin").read_bytes(), wire.MessageKind.StepReply)
#: What the batch arrays hold before a reply is read into them.
UNWRITTEN_OBS, UNWRITTEN_MAP = -7.0, 9


def batch_of(n: int) -> tuple[dict, np.ndarray, np.ndarray]:
    """Batch arrays of ``n`` envs for ``SPEC`` (observations, rewards, flags), none written."""
    obs = {"vec": np.full((n, 4), UNWRITTEN_OBS, np.float32), "map": np.full((n, 2, 3, 4), UNWRITTEN_MAP, np.uint8)}
    return obs, np.full(n, UNWRITTEN_OBS, np.float32), np.zeros((2, n), np.uint8)


def assert_untouched(batch: tuple[dict, np.ndarray, np.ndarray]) -> None:
    obs, rewards, flags = batch
    assert (obs["vec"] == UNWRITTEN_OBS).all() and (obs["map"] == UNWRITTEN_MAP).all()
    assert (rewards == UNWRITTEN_OBS).all() and not flags.any()


def read_golden_reply(payload: bytes, seq: int, obs: dict, rewards: np.ndarray, flags: np.ndarray, rows=0, envs: int = 3):
    reader = wire.StepReplyReader(LEARNER_KEY, SESSION, envs, SPEC)
    return reader.read_into(payload, seq, rows, obs["vec"], obs["map"], rewards, flags)


def sealed_reply(**changes) -> bytes:
    return WORKER_KEY.seal(wire.encode(wire.replace(GOLDEN_REPLY, **changes)), 7)


@pytest.mark.parametrize("rows", [1, np.array([4, 0, 2], np.int64)], ids=["contiguous", "scattered"])
def test_a_step_reply_is_read_into_its_sessions_rows_of_the_batch_only(rows) -> None:
    obs, rewards, flags = batch = batch_of(5)
    step_time_us, fault, ended = read_golden_reply(golden("sealed_step_reply"), 7, *batch, rows=rows)
    at = np.arange(1, 4) if isinstance(rows, int) else rows
    assert (step_time_us, fault) == (GOLDEN_REPLY.step_time_us, None)
    np.testing.assert_array_equal(obs["vec"][at], np.reshape(GOLDEN_REPLY.obs, (3, 4)))
    np.testing.assert_array_equal(obs["map"][at], np.frombuffer(GOLDEN_REPLY.maps, np.uint8).reshape(3, 2, 3, 4))
    np.testing.assert_array_equal(rewards[at], GOLDEN_REPLY.rewards)
    terminated, truncated = flags.view(bool)
    assert terminated[at].tolist() == [False, True, False] and not truncated.any()
    others = np.setdiff1d(np.arange(5), at)
    assert (obs["vec"][others] == UNWRITTEN_OBS).all() and (rewards[others] == UNWRITTEN_OBS).all()
    assert ended is not None and ended.episodes["slot"].tolist() == [1]  # the ended episode, for the infos
    np.testing.assert_array_equal(ended.episode_metrics, [0.875, 0.4375])


def test_a_step_reply_without_ended_episodes_gives_no_view() -> None:
    payload = sealed_reply(terminated=bytes(3), episodes=[], episode_metrics=[], terminal_obs=[], terminal_maps=b"")
    assert read_golden_reply(payload, 7, *batch_of(3))[1:] == (None, None)


@pytest.mark.parametrize(
    ("changes", "envs", "fault"),
    [
        ({"session_id": 43}, 3, "names session 43, step 7"),
        ({"seq": 6}, 3, "names session 42, step 6"),
        ({}, 4, "does not match the session's 4 envs"),
        ({"rewards": [1.0, 2.0]}, 3, "does not match the session's 3 envs"),
        ({"episodes": [wire.EpisodeEnd(3, 17, 3.5, False)]}, 3, "does not match the session's 3 envs"),
        ({"episode_metrics": [0.5]}, 3, "does not match the session's 3 envs"),
        ({"obs": [float("nan")] + [0.0] * 11}, 3, "holds a NaN or infinite observation or reward"),
        ({"rewards": [1.0, float("inf"), 0.0]}, 3, "holds a NaN or infinite observation or reward"),
        ({"terminal_obs": [0.0, float("-inf"), 0.0, 0.0]}, 3, "holds a NaN or infinite observation or reward"),
        ({"episode_metrics": [float("nan"), 0.0]}, 3, "holds a NaN or infinite observation or reward"),
    ],
)
def test_an_authentic_step_reply_that_cannot_be_used_is_a_fault_and_writes_nothing(changes, envs, fault) -> None:
    batch = batch_of(5)
    assert fault in read_golden_reply(sealed_reply(**changes), 7, *batch, envs=envs)[1]
    assert_untouched(batch)


def test_batch_arrays_the_reader_cannot_write_are_refused() -> None:
    payload = golden("sealed_step_reply")
    obs, rewards, flags = batch_of(5)
    frozen = obs["vec"].copy()
    frozen.flags.writeable = False
    cases = [
        (dict(obs, vec=np.zeros((5, 3), np.float32)), rewards, flags, 0, "batch arrays of 5 envs"),
        (dict(obs, vec=frozen), rewards, flags, 0, "obs must be a writable"),
        (dict(obs, vec=np.zeros((5, 8), np.float32)[:, ::2]), rewards, flags, 0, "obs must be a writable"),
        (obs, obs["vec"].reshape(-1)[:5], flags, 0, "overlap"),
        (obs, rewards, flags, 3, "rows 3..6 are outside the batch of 5"),
        (obs, rewards, flags, np.array([0, 5, 1], np.int64), "3 row indices below 5"),
    ]
    for case_obs, case_rewards, case_flags, rows, match in cases:
        with pytest.raises(ValueError, match=re.escape(match)):
            read_golden_reply(payload, 7, case_obs, case_rewards, case_flags, rows=rows)


def test_an_opened_reply_gives_the_key_only_sealed_with_it() -> None:
    sealed = WORKER_KEY.seal(golden("control_reply_opened"), 0)
    opened, key = LEARNER_HANDSHAKE.opened(sealed)
    assert opened == wire.decode(golden("control_reply_opened"), wire.MessageKind.ControlReply)
    assert key.seal(b"x", 1) == LEARNER_KEY.seal(b"x", 1), "the same key as the samples' exchange makes"
    with pytest.raises(errors.Unauthenticated):
        LEARNER_HANDSHAKE.opened(golden("control_reply_opened"))
    with pytest.raises(errors.Unauthenticated):
        LEARNER_HANDSHAKE.opened(WORKER_KEY.seal(golden("control_reply_opened"), 1))
    with pytest.raises(errors.Unauthenticated):
        wire.Handshake().opened(sealed)


def test_learner_info() -> None:
    info = wire.LearnerInfo(
        LEARNER, "0.1.0", 1, "gpu-box", 4242, "pattern_base", 12,
        [wire.LearnerSession("w-0", SESSION, 8), wire.LearnerSession("w-1", 43, 4)],
        987654, 2048.75, 2, 1, 3, 60.5,
    )
    assert wire.encode(info) == golden("learner_info")
    assert wire.decode(golden("learner_info"), wire.MessageKind.LearnerInfo) == info


# --------------------------------------------------------------------------- worker-sent
def test_worker_info() -> None:
    info = wire.decode(golden("worker_info"), wire.MessageKind.WorkerInfo)
    assert info == wire.WorkerInfo(
        "w-0", "0.1.0", 1, "host-a", 2, 64, 61, ["pattern_base", "fast"], ["thesis", "game"], "game", ["entropy"],
        "[metrics]\ncoverage_cells_per_m = 4\n", 1, 123456789, 500000.5, 3, 2, 5, 12.25
    )
    assert wire.encode(info) == golden("worker_info")


def test_control_reply_opened() -> None:
    reply = wire.decode(golden("control_reply_opened"), wire.MessageKind.ControlReply)
    assert reply == wire.OpenReply(SESSION, CAPABILITY, WORKER_HANDSHAKE.share, SPEC)
    assert reply.spec.map_len == 24
    assert wire.encode(reply) == golden("control_reply_opened")


def test_control_reply_reset() -> None:
    reply = wire.decode(golden("control_reply_reset"), wire.MessageKind.ControlReply)
    assert isinstance(reply, wire.ObservationBatch)
    assert (reply.session_id, reply.num_envs) == (SESSION, 3)
    assert reply.obs.dtype == np.float32 and not reply.obs.flags.writeable, "a numpy array, not a list of floats"
    np.testing.assert_array_equal(reply.obs, ramp(12, 0.0, 0.25))
    assert reply.maps == byte_run(72, 0).tobytes()
    assert wire.encode(reply) == golden("control_reply_reset")


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("control_reply_closed", wire.Closed()),
        ("control_reply_attr_set", wire.AttrSet()),
        ("control_reply_attr", wire.AttrReply(["null", '"rgb_array"'])),
        ("control_reply_error", wire.ErrorReply(wire.ErrorCode.CapacityExhausted, "worker w-0 has 0 free slots, 3 requested")),
    ],
)
def test_small_control_replies(name: str, value: wire.ControlReply) -> None:
    assert wire.decode(golden(name), wire.MessageKind.ControlReply) == value
    assert wire.encode(value) == golden(name)


def test_error_reply_names_its_code() -> None:
    reply = wire.decode(golden("control_reply_error"), wire.MessageKind.ControlReply)
    assert reply.code.name == "CapacityExhausted" and reply.code == 3


def test_control_reply_rendered() -> None:
    reply = wire.decode(golden("control_reply_rendered"), wire.MessageKind.ControlReply)
    assert isinstance(reply, wire.RenderReply)
    assert (reply.width_px, reply.height_px) == (4, 2)
    assert reply.frames == (10 * np.arange(24, dtype=np.uint8)).tobytes()
    assert wire.encode(reply) == golden("control_reply_rendered")


def test_control_reply_evaluated() -> None:
    reply = wire.decode(golden("control_reply_evaluated"), wire.MessageKind.ControlReply)
    assert reply == wire.EvaluateReply("balance", "default", 4, 1, 2, METRICS, [wire.GameResult(5, 12.5, 400, [0.75, 0.125], 0.0625, [7, 0])])
    assert reply.games[0].coverage_counts.dtype == np.uint32 and reply.games[0].coverage_counts.tolist() == [7, 0]
    assert reply.games[0].metrics.dtype == np.float64 and reply.games[0].metrics.tolist() == [0.75, 0.125]
    assert [m.better for m in reply.metrics] == [wire.Better.Higher, wire.Better.Lower]
    assert wire.encode(reply) == golden("control_reply_evaluated")


def test_a_reply_whose_metrics_do_not_add_up_is_malformed() -> None:
    short = wire.EvaluateReply("balance", "default", 0, 0, 0, METRICS, [wire.GameResult(5, 1.0, 4, [0.75], 0.0, [])])
    with pytest.raises(errors.Malformed, match="game 5 of 1 metric values .2 metrics named."):
        wire.decode(wire.encode(short), wire.MessageKind.ControlReply)
    bad_name = wire.replace(SPEC, metrics=[wire.MetricSpec("Upright", "upright", "1", wire.Better.Higher, True)])
    with pytest.raises(errors.Malformed, match='metric name "Upright"'):
        wire.decode(wire.encode(wire.OpenReply(SESSION, CAPABILITY, WORKER_HANDSHAKE.share, bad_name)), wire.MessageKind.ControlReply)


def test_step_reply() -> None:
    r = wire.decode_step_reply(golden("step_reply"))
    assert (r.session_id, r.seq, r.num_envs, r.step_time_us) == (SESSION, 7, 3, 250)
    np.testing.assert_array_equal(r.rewards, [1.0, -0.5, 0.25])
    np.testing.assert_array_equal(r.terminated, [0, 1, 0])
    np.testing.assert_array_equal(r.truncated, [0, 0, 0])
    assert r.episodes.dtype == wire.EPISODE_DTYPE and r.episodes.shape == (1,)
    assert r.episodes[0].tolist() == (1, 17, 3.5, 0)
    np.testing.assert_array_equal(r.episode_metrics, [0.875, 0.4375])
    assert r.episode_metrics.dtype == np.float64
    np.testing.assert_array_equal(r.terminal_obs, ramp(4, 10.0, 0.5))
    np.testing.assert_array_equal(r.terminal_maps, byte_run(24, 200))
    np.testing.assert_array_equal(r.obs, ramp(12, -1.0, 0.25))
    np.testing.assert_array_equal(r.maps, byte_run(72, 0))
    assert not r.obs.flags.writeable and r.obs.base is not None, "hot-path arrays are views of the payload, not copies"
    assert wire.encode(wire.decode(golden("step_reply"))) == golden("step_reply")


def test_step_error_and_goodbye() -> None:
    err = wire.decode(golden("step_error"), wire.MessageKind.StepError)
    assert err == wire.StepError(SESSION, 8, wire.ErrorCode.BadRequest, "expected 6 actions (3 envs x 2), got 5")
    assert wire.encode(err) == golden("step_error")
    bye = wire.decode(golden("goodbye"), wire.MessageKind.Goodbye)
    assert bye == wire.Goodbye("w-0", "SIGTERM")
    assert wire.encode(bye) == golden("goodbye")


def test_episode_rows_are_the_rust_fields() -> None:
    text = (REPO_ROOT / "proto" / "src" / "step.rs").read_text()
    doc = text[text.index("numpy dtype") : text.index("pub struct EpisodeEnd")]
    assert re.findall(r'\("(\w+)", "([<u]\w+)"\)', doc) == wire.EPISODE_FIELDS
    assert wire.EPISODE_DTYPE.itemsize == 17


# --------------------------------------------------------------------------- bad input
def _decoder(kind):
    return lambda payload: wire.decode(payload, kind)


DECODERS = {
    "worker_info": _decoder(wire.MessageKind.WorkerInfo),
    "learner_info": _decoder(wire.MessageKind.LearnerInfo),
    "control_reply_opened": _decoder(wire.MessageKind.ControlReply),
    "control_reply_reset": _decoder(wire.MessageKind.ControlReply),
    "control_reply_attr": _decoder(wire.MessageKind.ControlReply),
    "control_reply_error": _decoder(wire.MessageKind.ControlReply),
    "control_reply_rendered": _decoder(wire.MessageKind.ControlReply),
    "control_reply_evaluated": _decoder(wire.MessageKind.ControlReply),
    "step_reply": wire.decode_step_reply,
    "step_reply_decoded": _decoder(wire.MessageKind.StepReply),
    "step_error": _decoder(wire.MessageKind.StepError),
    "goodbye": _decoder(wire.MessageKind.Goodbye),
    "control_request_open": _decoder(wire.MessageKind.ControlRequest),
    "step_request": _decoder(wire.MessageKind.StepRequest),
}


def golden_of(name: str) -> bytes:
    return golden(name.removesuffix("_decoded"))


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_every_truncation_is_refused(name: str) -> None:
    data = golden_of(name)
    for cut in range(len(data)):
        with pytest.raises(errors.Truncated):
            DECODERS[name](data[:cut])


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_trailing_bytes_are_refused(name: str) -> None:
    with pytest.raises(errors.TrailingBytes, match="2 trailing bytes"):
        DECODERS[name](golden_of(name) + b"\0\0")


def test_another_protocol_version_names_both_versions() -> None:
    data = bytearray(golden("step_reply"))
    ours = wire.PROTOCOL_VERSION
    data[4:6] = (ours + 1).to_bytes(2, "little")
    with pytest.raises(errors.ProtocolVersionMismatch) as caught:
        wire.decode_step_reply(bytes(data))
    assert (caught.value.ours, caught.value.theirs) == (ours, ours + 1)
    assert f"this peer speaks v{ours}, the message is v{ours + 1}" in str(caught.value)


def test_wrong_and_unknown_kinds_are_named() -> None:
    with pytest.raises(errors.WrongKind, match=r"expected StepReply \(kind 5\), found Goodbye \(kind 7\)"):
        wire.decode_step_reply(golden("goodbye"))
    for bad in (0, 11, 255):
        data = bytearray(golden("goodbye"))
        data[6] = bad
        with pytest.raises(errors.UnknownKind, match=f"byte {bad} \\(this peer knows kinds 1 to 10\\)"):
            wire.decode(bytes(data), wire.MessageKind.Goodbye)


def test_a_deployment_node_message_is_not_the_learners() -> None:
    for kind in (wire.MessageKind.NodeInput, wire.MessageKind.NodeOutput):
        data = bytearray(golden("goodbye"))
        data[6] = kind.value
        assert wire.peek_kind(bytes(data)) == kind
        with pytest.raises(errors.UnknownKind, match=f"{kind.name} \\(kind {kind.value}\\) is a deployment node's message"):
            wire.decode(bytes(data))


def test_garbage_is_not_a_lookout_message() -> None:
    for junk in (b"{", b'{"json": true}', b"\x00" * 64, b"LKX\x00\x01\x00\x05"):
        with pytest.raises(errors.BadMagic):
            wire.decode_step_reply(junk)


def test_hostile_lengths_are_refused_before_use() -> None:
    data = bytearray(golden("step_reply"))
    data[31:39] = (2**62).to_bytes(8, "little")  # rewards count: more than the payload holds
    with pytest.raises(errors.Truncated):
        wire.decode_step_reply(bytes(data))
    data[31:39] = (1000).to_bytes(8, "little")
    with pytest.raises(errors.Truncated):
        wire.decode_step_reply(bytes(data))
    info = bytearray(golden("worker_info"))
    info[7:15] = (2**40).to_bytes(8, "little")  # worker_id length
    with pytest.raises(errors.TooLarge):
        wire.decode(bytes(info), wire.MessageKind.WorkerInfo)


def test_bad_enum_bool_and_utf8_are_malformed() -> None:
    error = bytearray(golden("control_reply_error"))
    error[7:11] = (9).to_bytes(4, "little")  # ControlReply variant
    with pytest.raises(errors.Malformed, match="integer `9`, expected variant index 0 <= i < 8"):
        wire.decode(bytes(error), wire.MessageKind.ControlReply)
    error = bytearray(golden("control_reply_error"))
    error[11:15] = (9).to_bytes(4, "little")  # ErrorCode 9 does not exist
    with pytest.raises(errors.Malformed, match="integer `9`, expected variant index 0 <= i < 9"):
        wire.decode(bytes(error), wire.MessageKind.ControlReply)
    reply = bytearray(golden("step_reply"))
    reply[81 + wire.EPISODE_DTYPE.itemsize - 1] = 2  # EpisodeEnd.worker_lost, its last byte
    with pytest.raises(errors.Malformed, match="bool"):
        wire.decode_step_reply(bytes(reply))
    bye = bytearray(golden("goodbye"))
    bye[15] = 0xFF  # first byte of worker_id
    with pytest.raises(errors.Malformed, match="UTF-8"):
        wire.decode(bytes(bye), wire.MessageKind.Goodbye)


def test_spaces_out_of_bounds_are_refused_at_decode() -> None:
    """An ``OpenReply`` whose map shape multiplies past 2^64 (to 4 when it wraps) or whose
    observation is 2^31 floats is refused before the learner sizes anything by it."""
    for map_shape, obs_dim in (([968973220, 49477, 384773], 4), (None, 2**31)):
        spaces = wire.replace(SPEC.spaces, map_shape=map_shape, obs_dim=obs_dim, obs_parts=[wire.ObsPart("x", obs_dim)])
        spec = wire.replace(SPEC, spaces=spaces)
        with pytest.raises(errors.Malformed, match="map_shape|obs_dim"):
            wire.decode(wire.encode(wire.OpenReply(SESSION, CAPABILITY, WORKER_HANDSHAKE.share, spec)), wire.MessageKind.ControlReply)


def test_oversized_payload_is_refused() -> None:
    with pytest.raises(errors.TooLarge):
        wire.decode_step_reply(b"LKT\0\x03\x00\x05" + bytes(wire.MAX_MESSAGE_BYTES))


@pytest.mark.parametrize("name", sorted(DECODERS))
def test_random_corruption_gives_a_message_or_a_decode_error(name: str) -> None:
    rng = np.random.default_rng(0)
    data = golden_of(name)
    for _ in range(300):
        mutated = bytearray(data)
        for at in rng.integers(7, len(data), size=rng.integers(1, 4)):
            mutated[at] = int(rng.integers(0, 256))
        try:
            DECODERS[name](bytes(mutated))
        except errors.DecodeError:
            pass
