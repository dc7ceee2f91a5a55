//! [`DecodeError`]: everything that can be wrong with bytes received from the network.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::kind::MessageKind;

/// The largest payload (and the largest length inside one) a peer accepts, bytes (64 MiB).
/// A message longer than this encodes, but its receiver refuses it with
/// [`DecodeError::TooLarge`].
pub const MAX_MESSAGE_BYTES: usize = 64 * 1024 * 1024;

/// Why a byte string is not the expected lookout message.
///
/// Every variant is an expected condition on untrusted input: a worker answers a bad control
/// request with an error reply built from this (see [`ErrorCode::from`](crate::ErrorCode)),
/// and counts and drops a bad data-plane message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The bytes end before the message does (a cut-off payload or a length prefix that
    /// points past the end).
    #[error("message truncated: the payload ends before the message does")]
    Truncated,
    /// The payload does not start with [`MAGIC`](crate::MAGIC).
    #[error(
        "not a lookout message: the payload does not start with the magic bytes \"LKT\\0\" \
         (is something else publishing under the lookout/ keys?)"
    )]
    BadMagic,
    /// The sender speaks another protocol version.
    #[error(
        "protocol version mismatch: this peer speaks v{ours}, the message is v{theirs} \
         (run the same lookout release on the learner and every worker)"
    )]
    VersionMismatch {
        /// [`PROTOCOL_VERSION`](crate::PROTOCOL_VERSION) of this build.
        ours: u16,
        /// The version in the message's header.
        theirs: u16,
    },
    /// The header's kind byte names no message of this protocol version.
    #[error(
        "unknown message kind byte {byte} (this peer knows kinds {first} to {last})",
        byte = .0,
        first = MessageKind::ALL[0].as_u8(),
        last = MessageKind::ALL[MessageKind::ALL.len() - 1].as_u8()
    )]
    UnknownKind(u8),
    /// The payload holds a different message than the one asked for.
    #[error("wrong message kind: expected {expected}, found {found} (is it on the right key?)")]
    WrongKind {
        /// The kind the caller decoded for.
        expected: MessageKind,
        /// The kind in the header.
        found: MessageKind,
    },
    /// The body is not a valid encoding of the message (bad enum index, bad bool, invalid
    /// UTF-8, ...); the string says what bincode found.
    #[error("malformed message body: {0}")]
    Malformed(String),
    /// The payload, or a length inside it, exceeds [`MAX_MESSAGE_BYTES`].
    #[error(
        "message too large: the payload or a length inside it exceeds the {MAX_MESSAGE_BYTES}-byte limit"
    )]
    TooLarge,
    /// A sealed message whose tag is not its session's (forged, altered, reflected, or of
    /// another session), or a session message without a seal. See the `seal` module.
    #[error(
        "message not authenticated by its session's key (forged, altered or reflected by another \
         peer on the network, or of another session): dropped"
    )]
    Unauthenticated,
    /// A complete message was decoded but bytes remain after it.
    #[error("{extra} trailing bytes after a complete message (sender and receiver disagree on the layout)")]
    TrailingBytes {
        /// How many bytes were left over.
        extra: usize,
    },
}

impl DecodeError {
    /// Maps bincode's error onto ours.
    pub(crate) fn from_bincode(err: bincode::error::DecodeError) -> DecodeError {
        use bincode::error::DecodeError as B;
        match err {
            B::UnexpectedEnd { .. } => DecodeError::Truncated,
            B::LimitExceeded | B::OutsideUsizeRange(_) => DecodeError::TooLarge,
            // serde's own complaints (an enum index out of range, ...) without bincode's wrapper
            B::OtherString(text) => DecodeError::Malformed(text),
            B::Utf8 { inner } => DecodeError::Malformed(format!("a string is not valid UTF-8 ({inner})")),
            B::InvalidBooleanValue(value) => {
                DecodeError::Malformed(format!("invalid bool value {value} (expected 0 or 1)"))
            }
            other => DecodeError::Malformed(other.to_string()),
        }
    }
}

/// Why a worker refused a request. Wire: `u32` in declaration order (BadRequest 0 ..
/// Internal 7, Busy 8).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(module = "lookout._wire", frozen, eq, eq_int, hash, from_py_object)
)]
pub enum ErrorCode {
    /// The request could not be decoded, or its contents are inconsistent (e.g. the wrong
    /// number of actions, a slot index out of range).
    BadRequest,
    /// The request was written for another protocol version.
    VersionMismatch,
    /// No session with this id is open for this learner.
    UnknownSession,
    /// The worker has fewer free slots than the session needs.
    CapacityExhausted,
    /// The worker does not offer the requested preset.
    UnknownPreset,
    /// The configuration overrides or the profile do not resolve to a valid configuration.
    InvalidConfig,
    /// The env has no attribute of that name (or it cannot be set to that value).
    UnknownAttribute,
    /// The worker failed on its side; the message says how.
    Internal,
    /// The worker has as many control requests in flight as it allows; retry shortly.
    Busy,
}

impl ErrorCode {
    /// The code's name, e.g. `"UnknownSession"`.
    pub fn name(self) -> &'static str {
        match self {
            ErrorCode::BadRequest => "BadRequest",
            ErrorCode::VersionMismatch => "VersionMismatch",
            ErrorCode::UnknownSession => "UnknownSession",
            ErrorCode::CapacityExhausted => "CapacityExhausted",
            ErrorCode::UnknownPreset => "UnknownPreset",
            ErrorCode::InvalidConfig => "InvalidConfig",
            ErrorCode::UnknownAttribute => "UnknownAttribute",
            ErrorCode::Busy => "Busy",
            ErrorCode::Internal => "Internal",
        }
    }
}

impl fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl From<&DecodeError> for ErrorCode {
    /// The code a worker replies with when a request does not decode.
    fn from(err: &DecodeError) -> ErrorCode {
        match err {
            DecodeError::VersionMismatch { .. } => ErrorCode::VersionMismatch,
            _ => ErrorCode::BadRequest,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn version_mismatch_names_both_versions() {
        let text = DecodeError::VersionMismatch { ours: 1, theirs: 2 }.to_string();
        assert!(
            text.starts_with("protocol version mismatch: this peer speaks v1, the message is v2"),
            "{text}"
        );
    }

    #[test]
    fn bincode_errors_map_onto_variants() {
        use bincode::error::DecodeError as B;
        assert_eq!(
            DecodeError::from_bincode(B::UnexpectedEnd { additional: 3 }),
            DecodeError::Truncated
        );
        assert_eq!(DecodeError::from_bincode(B::LimitExceeded), DecodeError::TooLarge);
        assert!(matches!(
            DecodeError::from_bincode(B::InvalidBooleanValue(7)),
            DecodeError::Malformed(text) if text.contains('7')
        ));
    }
}
