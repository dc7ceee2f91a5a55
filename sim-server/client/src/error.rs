//! What can go wrong talking to workers: [`ClientError`]. Every variant names the worker and
//! the request, and its message says what to check.

use std::time::Duration;

use lookout_proto::{DecodeError, ErrorCode, KeyError};

/// A failed client call.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ClientError {
    /// A namespace or learner id that cannot be a key segment.
    #[error("bad namespace or learner id: {0}")]
    Id(#[from] KeyError),
    /// The session's key exchange could not start (no OS randomness).
    #[error("{0}")]
    Handshake(String),
    /// Zenoh refused an operation (open, declare, put, get).
    #[error("zenoh failed to {doing}: {cause}")]
    Zenoh {
        /// What the client was doing.
        doing: String,
        /// Zenoh's error.
        cause: String,
    },
    /// The worker did not answer in time.
    #[error("worker {worker} did not answer the {what} within {after:?}: is it overloaded, hung or gone?")]
    Timeout {
        /// The worker asked.
        worker: String,
        /// The request.
        what: &'static str,
        /// The timeout.
        after: Duration,
    },
    /// Nobody answered: no such worker in the namespace, or it is unreachable.
    #[error(
        "no worker {worker} answered the {what} in namespace {namespace}: is it running, in this namespace, \
         and reachable (--connect / --listen)?"
    )]
    NoReply {
        /// The worker asked.
        worker: String,
        /// The request.
        what: &'static str,
        /// The namespace asked in.
        namespace: String,
    },
    /// The worker refused the request (a `ControlReply::Error` or a `StepError`).
    #[error("worker {worker} refused the {what} ({code}): {message}")]
    Refused {
        /// The worker.
        worker: String,
        /// The request.
        what: &'static str,
        /// The worker's error code.
        code: ErrorCode,
        /// The worker's explanation.
        message: String,
    },
    /// The worker's answer does not decode (a version mismatch names both versions).
    #[error("worker {worker} sent a {what} this client cannot read: {source}")]
    Decode {
        /// The worker.
        worker: String,
        /// The message.
        what: &'static str,
        /// Why it does not decode.
        source: DecodeError,
    },
    /// Zenoh delivered an error reply instead of the worker's answer.
    #[error("the {what} to worker {worker} failed in Zenoh: {message}")]
    ReplyError {
        /// The worker.
        worker: String,
        /// The request.
        what: &'static str,
        /// The error payload, as text.
        message: String,
    },
    /// The worker answered with another reply than the request calls for.
    #[error("worker {worker} answered the {what} with {got}, expected {expected}")]
    Unexpected {
        /// The worker.
        worker: String,
        /// The request.
        what: &'static str,
        /// The reply expected.
        expected: &'static str,
        /// The reply received.
        got: &'static str,
    },
    /// Fewer workers than needed showed up in time.
    #[error(
        "found {found} of {wanted} workers in namespace {namespace} after {after:?}: start more \
         `lookout-worker`s, or check --namespace and --connect"
    )]
    NotEnoughWorkers {
        /// Workers wanted.
        wanted: usize,
        /// Workers found.
        found: usize,
        /// The namespace searched.
        namespace: String,
        /// How long the search took.
        after: Duration,
    },
}

impl ClientError {
    /// A Zenoh failure while `doing` something.
    pub(crate) fn zenoh(doing: impl Into<String>, cause: impl std::fmt::Display) -> ClientError {
        ClientError::Zenoh {
            doing: doing.into(),
            cause: cause.to_string(),
        }
    }
}
