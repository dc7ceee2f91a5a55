//! The data plane: one [`StepRequest`] per session per vector step, answered by one
//! [`StepReply`] (or a [`StepError`]). Fixed-size fields come first and arrays last, so
//! numpy reads the arrays in place (see "Finding the arrays" in the crate docs).

use serde::{Deserialize, Serialize};

use crate::control::Capability;
use crate::error::{DecodeError, ErrorCode};
use crate::kind::MessageKind;
use crate::text;

/// The actions of every env of a session for one vector step, published on
/// [`keyexpr::step_actions`](crate::keyexpr::step_actions).
///
/// Wire: `session_id` at offset 7, `seq` at 15, `capability` at 23, `actions` count at 39,
/// data at 47.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct StepRequest {
    /// The session.
    pub session_id: u64,
    /// Sequence number, strictly increasing per session (the learner starts at 1 and adds 1
    /// per step). The reply echoes it; the worker counts and drops a request whose `seq` is
    /// not above the last one it stepped, so a duplicate or late message is never used. It is
    /// looked at only once the capability matched: a forged request moves nothing.
    pub seq: u64,
    /// The session's capability; a request without the right one is counted and dropped
    /// without a reply (its sender is not the session's owner).
    pub capability: Capability,
    /// Actions, `num_envs x action_dim`, row-major (env after env).
    pub actions: Vec<f32>,
}

/// The outcome of one vector step of a session, published on
/// [`keyexpr::step_results`](crate::keyexpr::step_results). Envs whose episode ended were
/// reset in the same step: `obs` holds their first new observation, `terminal_obs` their last
/// one.
///
/// Wire: `session_id` at offset 7, `seq` at 15, `num_envs` at 23, `step_time_us` at 27, then
/// the arrays in field order from offset 31 (`rewards` count at 31, data at 39), each a `u64`
/// count and its elements; `episodes` elements are [`EpisodeEnd::WIRE_LEN`] bytes each,
/// `episode_metrics` elements 8.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct StepReply {
    /// The session.
    pub session_id: u64,
    /// The `seq` of the request this answers.
    pub seq: u64,
    /// Envs in the session (K).
    pub num_envs: u32,
    /// Wall time the worker spent stepping the envs of this request, microseconds
    /// (diagnostics: separates simulation cost from transport cost).
    pub step_time_us: u32,
    /// Reward of each env for this step, `num_envs`.
    pub rewards: Vec<f32>,
    /// 1 where the env's episode terminated this step (a terminal state), else 0; `num_envs`.
    pub terminated: Vec<u8>,
    /// 1 where the env's episode was truncated this step (time limit), else 0; `num_envs`.
    pub truncated: Vec<u8>,
    /// One entry per env whose episode ended this step (terminated or truncated), by slot.
    pub episodes: Vec<EpisodeEnd>,
    /// The metric values of each ended episode, `episodes.len() x metrics`, same order, where
    /// `metrics` is the length of the session's [`EnvSpec::metrics`](crate::EnvSpec::metrics)
    /// (which names them).
    pub episode_metrics: Vec<f64>,
    /// The last observation of each ended episode, `episodes.len() x obs_dim`, same order.
    pub terminal_obs: Vec<f32>,
    /// The last map of each ended episode, `episodes.len() x C x R x W`; empty without maps.
    pub terminal_maps: Vec<u8>,
    /// Observations after the step (after the auto-reset for ended envs),
    /// `num_envs x obs_dim`.
    pub obs: Vec<f32>,
    /// Maps after the step, `num_envs x C x R x W`; empty without maps.
    pub maps: Vec<u8>,
}

/// Statistics of an episode that ended (SB3 `infos[i]["episode"]`); its metric values travel
/// beside it, in [`StepReply::episode_metrics`].
///
/// Fixed-size on the wire ([`EpisodeEnd::WIRE_LEN`] = 17 bytes, fields in order, no padding):
/// numpy dtype `[("slot", "<u4"), ("length", "<u4"), ("episode_return", "<f8"),
/// ("worker_lost", "u1")]` ([`EpisodeEnd::WIRE_FIELDS`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct EpisodeEnd {
    /// Session-local slot (0 ..< K) of the env.
    pub slot: u32,
    /// Steps in the episode.
    pub length: u32,
    /// Sum of the episode's rewards (undiscounted).
    pub episode_return: f64,
    /// True when the episode was cut short because its worker was lost (set by the learner
    /// side when it synthesises the ending; a worker always sends false).
    pub worker_lost: bool,
}

impl EpisodeEnd {
    /// Encoded size of one `EpisodeEnd`, bytes: 2 x 4 + 8 + 1.
    pub const WIRE_LEN: usize = 17;

    /// The fields of one encoded `EpisodeEnd` in wire order, with their numpy type codes: what
    /// a reader that views a [`StepReply`]'s `episodes` in place (a numpy structured array)
    /// lays over the bytes.
    pub const WIRE_FIELDS: [(&'static str, &'static str); 4] = [
        ("slot", "<u4"),
        ("length", "<u4"),
        ("episode_return", "<f8"),
        ("worker_lost", "u1"),
    ];
}

/// Where the arrays of an encoded [`StepReply`] lie, found without decoding it: the fixed
/// fields and, for each array in field order, the offset of its first element and its element
/// count. A reader hands these to `numpy.frombuffer` to view the payload in place.
///
/// [`StepReplyLayout::read`] accepts exactly the byte strings [`decode::<StepReply>`](crate::decode)
/// accepts (a test holds it to that); a cut-off reply is `Truncated` for both, and bytes wrong in
/// two ways may be named by the other of the two.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepReplyLayout {
    /// `StepReply::session_id`.
    pub session_id: u64,
    /// `StepReply::seq`.
    pub seq: u64,
    /// `StepReply::num_envs`.
    pub num_envs: u32,
    /// `StepReply::step_time_us`.
    pub step_time_us: u32,
    /// (offset of the first element, element count) of `rewards`, `terminated`, `truncated`,
    /// `episodes`, `episode_metrics`, `terminal_obs`, `terminal_maps`, `obs`, `maps`, in that
    /// order.
    pub arrays: [(usize, usize); 9],
}

impl StepReplyLayout {
    /// Offset of the first array's count.
    pub const ARRAYS_AT: usize = 31;
    /// Bytes per element of each array, in field order.
    pub const ELEMENT_BYTES: [usize; 9] = [4, 1, 1, EpisodeEnd::WIRE_LEN, 8, 4, 1, 4, 1];

    /// The layout of `bytes`, an encoded `StepReply`, checked as `decode` checks it: header
    /// (and the size limit), every array inside the payload, no trailing bytes, `worker_lost`
    /// 0 or 1.
    pub fn read(bytes: &[u8]) -> Result<StepReplyLayout, DecodeError> {
        let header = crate::peek_header(bytes)?;
        if header.kind != MessageKind::StepReply {
            return Err(DecodeError::WrongKind {
                expected: MessageKind::StepReply,
                found: header.kind,
            });
        }
        let fixed = bytes.get(..Self::ARRAYS_AT).ok_or(DecodeError::Truncated)?;
        let mut arrays = [(0, 0); 9];
        let mut at = Self::ARRAYS_AT;
        for (span, size) in arrays.iter_mut().zip(Self::ELEMENT_BYTES) {
            let count = le_u64(bytes, at).ok_or(DecodeError::Truncated)?;
            let start = at + 8;
            // A count the rest of the payload cannot hold is a truncation, as decode reads it.
            let len = usize::try_from(count)
                .ok()
                .and_then(|n| n.checked_mul(size))
                .filter(|&len| len <= bytes.len() - start)
                .ok_or(DecodeError::Truncated)?;
            *span = (start, len / size);
            at = start + len;
        }
        if at != bytes.len() {
            return Err(DecodeError::TrailingBytes {
                extra: bytes.len() - at,
            });
        }
        let (episodes_at, episodes) = arrays[3];
        let worker_lost = (0..episodes).map(|k| bytes[episodes_at + (k + 1) * EpisodeEnd::WIRE_LEN - 1]);
        if let Some(bad) = worker_lost.into_iter().find(|&b| b > 1) {
            return Err(DecodeError::Malformed(format!(
                "invalid bool value in EpisodeEnd.worker_lost: {bad} (expected 0 or 1)"
            )));
        }
        Ok(StepReplyLayout {
            session_id: le_u64(fixed, 7).expect("within the fixed prefix"),
            seq: le_u64(fixed, 15).expect("within the fixed prefix"),
            num_envs: u32::from_le_bytes(fixed[23..27].try_into().expect("4 bytes")),
            step_time_us: u32::from_le_bytes(fixed[27..31].try_into().expect("4 bytes")),
            arrays,
        })
    }
}

fn le_u64(bytes: &[u8], at: usize) -> Option<u64> {
    bytes
        .get(at..at.checked_add(8)?)?
        .try_into()
        .ok()
        .map(u64::from_le_bytes)
}

/// Offset of `seq` in an encoded [`StepRequest`] (header 7 + `session_id` 8).
pub const STEP_SEQ_OFFSET: usize = 15;

/// The `seq` an encoded [`StepRequest`] claims, read without decoding it (0 when the payload
/// is too short), so the refusal of a request that does not decode can still name its seq.
pub fn peek_step_seq(payload: &[u8]) -> u64 {
    payload
        .get(STEP_SEQ_OFFSET..STEP_SEQ_OFFSET + 8)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u64::from_le_bytes)
}

/// Why a batch of actions cannot be stepped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ActionError {
    /// Not `envs x dims` values.
    #[error("expected {expected} actions ({envs} envs x {dims}), got {got}")]
    Count {
        /// `envs x dims`.
        expected: usize,
        /// Envs of the batch.
        envs: usize,
        /// Action values per env.
        dims: usize,
        /// Values that arrived.
        got: usize,
    },
    /// A NaN or infinite value.
    #[error("action {index} of env slot {slot} is not a finite number")]
    NonFinite {
        /// The env's slot.
        slot: usize,
        /// The component.
        index: usize,
    },
}

/// The rule of every action batch (a [`StepRequest`]'s `actions`, a vector env's step):
/// `envs x dims` finite values, row-major.
pub fn check_actions(actions: &[f32], envs: usize, dims: usize) -> Result<(), ActionError> {
    let expected = envs * dims;
    if actions.len() != expected {
        return Err(ActionError::Count {
            expected,
            envs,
            dims,
            got: actions.len(),
        });
    }
    match actions.iter().position(|a| !a.is_finite()) {
        Some(i) => Err(ActionError::NonFinite {
            slot: i / dims.max(1),
            index: i % dims.max(1),
        }),
        None => Ok(()),
    }
}

/// A step request the worker refused (malformed actions, unknown session, wrong action count),
/// published on [`keyexpr::step_errors`](crate::keyexpr::step_errors) so the learner fails
/// fast instead of timing out.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct StepError {
    /// The session the request named.
    pub session_id: u64,
    /// The `seq` of the refused request.
    pub seq: u64,
    /// What kind of failure.
    pub code: ErrorCode,
    /// What went wrong and what to do.
    #[serde(deserialize_with = "text::string")]
    pub message: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode};

    fn u64_at(bytes: &[u8], at: usize) -> usize {
        u64::from_le_bytes(bytes[at..at + 8].try_into().unwrap()) as usize
    }

    #[test]
    fn step_request_actions_start_at_offset_47() {
        let request = StepRequest {
            session_id: 1,
            seq: 2,
            capability: Capability([9; 16]),
            actions: vec![0.5, 1.5],
        };
        let bytes = encode(&request);
        assert_eq!(&bytes[23..39], &[9; 16]);
        assert_eq!(u64_at(&bytes, 39), 2);
        assert_eq!(&bytes[47..51], &0.5f32.to_le_bytes());
        assert_eq!(bytes.len(), 55);
        assert_eq!(decode::<StepRequest>(&bytes), Ok(request));
    }

    #[test]
    fn an_action_batch_is_envs_times_dims_finite_values() {
        assert_eq!(check_actions(&[0.0; 8], 2, 4), Ok(()));
        let count = check_actions(&[0.0; 3], 2, 4).unwrap_err();
        assert_eq!(count.to_string(), "expected 8 actions (2 envs x 4), got 3");
        let mut nan = [0.0; 8];
        nan[5] = f32::NAN;
        assert_eq!(
            check_actions(&nan, 2, 4),
            Err(ActionError::NonFinite { slot: 1, index: 1 })
        );
    }

    #[test]
    fn the_seq_is_read_without_decoding() {
        let bytes = encode(&StepRequest {
            session_id: 3,
            seq: 0x0102_0304_0506_0708,
            capability: Capability([0; 16]),
            actions: vec![1.0],
        });
        assert_eq!(peek_step_seq(&bytes), 0x0102_0304_0506_0708);
        assert_eq!(peek_step_seq(&bytes[..STEP_SEQ_OFFSET + 7]), 0);
    }

    #[test]
    fn step_reply_arrays_follow_each_other_from_offset_31() {
        let end = EpisodeEnd {
            slot: 1,
            length: 2,
            episode_return: 0.5,
            worker_lost: true,
        };
        let reply = StepReply {
            session_id: 1,
            seq: 2,
            num_envs: 2,
            step_time_us: 3,
            rewards: vec![1.0, 2.0],
            terminated: vec![0, 1],
            truncated: vec![0, 0],
            episodes: vec![end],
            episode_metrics: vec![0.25, 0.75],
            terminal_obs: vec![9.0],
            terminal_maps: vec![],
            obs: vec![4.0, 5.0],
            maps: vec![],
        };
        let bytes = encode(&reply);
        // Walk the arrays as a numpy reader does: (element size, expected count).
        let arrays = [
            (4, 2),
            (1, 2),
            (1, 2),
            (EpisodeEnd::WIRE_LEN, 1),
            (8, 2),
            (4, 1),
            (1, 0),
            (4, 2),
            (1, 0),
        ];
        let mut at = 31;
        for (size, count) in arrays {
            assert_eq!(u64_at(&bytes, at), count, "array at offset {at}");
            at += 8 + size * count;
        }
        assert_eq!(at, bytes.len());
        // the last byte of the one EpisodeEnd is worker_lost
        assert_eq!(bytes[31 + 16 + 10 + 10 + 8 + EpisodeEnd::WIRE_LEN - 1], 1);
        assert_eq!(decode::<StepReply>(&bytes), Ok(reply));
    }

    #[test]
    fn the_episode_fields_lie_where_the_encoding_puts_them() {
        let size = |code: &str| code[code.len() - 1..].parse::<usize>().unwrap();
        let sizes: Vec<usize> = EpisodeEnd::WIRE_FIELDS
            .iter()
            .map(|(_, code)| size(code))
            .collect();
        assert_eq!(sizes.iter().sum::<usize>(), EpisodeEnd::WIRE_LEN);
        let end = EpisodeEnd {
            slot: 3,
            length: 4,
            episode_return: 5.0,
            worker_lost: true,
        };
        let reply = StepReply {
            session_id: 1,
            seq: 2,
            num_envs: 1,
            step_time_us: 0,
            rewards: vec![],
            terminated: vec![],
            truncated: vec![],
            episodes: vec![end],
            episode_metrics: vec![],
            terminal_obs: vec![],
            terminal_maps: vec![],
            obs: vec![],
            maps: vec![],
        };
        let bytes = encode(&reply);
        let layout = StepReplyLayout::read(&bytes).unwrap();
        let (mut at, count) = layout.arrays[3];
        assert_eq!(count, 1);
        for ((name, code), value) in EpisodeEnd::WIRE_FIELDS.iter().zip(3..) {
            let field = &bytes[at..at + size(code)];
            let read = match *code {
                "<u4" => u32::from_le_bytes(field.try_into().unwrap()) as u64,
                "<f8" => f64::from_le_bytes(field.try_into().unwrap()) as u64,
                _ => field[0] as u64,
            };
            let want = if *name == "worker_lost" { 1 } else { value };
            assert_eq!(read, want, "{name} at offset {at}");
            at += size(code);
        }
    }

    #[test]
    fn step_error_round_trips() {
        let err = StepError {
            session_id: 1,
            seq: 2,
            code: ErrorCode::UnknownSession,
            message: "m".into(),
        };
        assert_eq!(decode::<StepError>(&encode(&err)), Ok(err));
    }
}
