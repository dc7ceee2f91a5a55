//! Why the worker refuses a request: [`RequestError`] (control plane, sent back as a
//! `ControlReply::Error`) and [`StepRejection`] (data plane, published as a `StepError`).
//! Each message names the offending value and says what to do instead.

use lookout_env_api::EnvError;
use lookout_proto::{ActionError, DecodeError, ErrorCode, ErrorReply, KeyError};

/// A refused control request; nothing changed on the worker.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RequestError {
    /// The payload is not a `ControlRequest` of this protocol version.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// The learner id cannot be a key segment.
    #[error("bad learner id: {0}")]
    LearnerId(KeyError),
    /// No such session for this learner.
    #[error(
        "learner {learner_id} has no session {session_id} on worker {worker_id}: it was closed, freed \
         after the learner's liveliness token disappeared, or never opened; open a new one"
    )]
    UnknownSession {
        /// The worker.
        worker_id: String,
        /// The learner the request named.
        learner_id: String,
        /// The session the request named.
        session_id: u64,
    },
    /// The request names an open session but not with its capability: it does not come from
    /// the learner that opened it.
    #[error(
        "session {session_id} of learner {learner_id} on worker {worker_id} is not named by this \
         capability: only the learner that opened a session can act on it"
    )]
    WrongCapability {
        /// The worker.
        worker_id: String,
        /// The learner the request named.
        learner_id: String,
        /// The session the request named.
        session_id: u64,
    },
    /// The request names an open session with its capability but is not sealed with the
    /// session's key: it does not come from the learner that opened it (the capability
    /// travels in clear). Counted as forged.
    #[error(
        "session {session_id} of learner {learner_id} on worker {worker_id}: the request is not sealed \
         with the session's key (only the learner that opened a session can act on it)"
    )]
    Unsealed {
        /// The worker.
        worker_id: String,
        /// The learner the request named.
        learner_id: String,
        /// The session the request named.
        session_id: u64,
    },
    /// The session's key exchange failed (a weak share, no OS randomness).
    #[error(transparent)]
    Handshake(#[from] lookout_proto::HandshakeError),
    /// A sealed request whose control sequence number was used already: a replay.
    #[error("control seq {seq} is not above the session's last one ({last}): a replayed request, refused")]
    StaleControl {
        /// The request's control seq.
        seq: u64,
        /// The last control seq the session answered.
        last: u64,
    },
    /// The learner would hold more slots here than one learner may.
    #[error(
        "learner {learner_id} holds {held} slots on worker {worker_id} and asks for {requested} more; one \
         learner may hold at most {max} here (--max-slots-per-learner): place envs on other workers"
    )]
    LearnerQuota {
        /// The worker.
        worker_id: String,
        /// The learner.
        learner_id: String,
        /// Slots the request asked for.
        requested: usize,
        /// Slots the learner holds.
        held: u32,
        /// The quota.
        max: u32,
    },
    /// A text field is longer than the worker reads.
    #[error("{field} is {len} bytes, over the {max}-byte limit (it starts {prefix:?})")]
    TextTooLong {
        /// The field.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The limit.
        max: usize,
        /// Its first bytes.
        prefix: String,
    },
    /// A slot list longer than the session, or with a slot twice.
    #[error("the slot list has {got} entries for a session of {num_envs} envs, or names a slot twice; name each slot once")]
    SlotList {
        /// Entries in the request.
        got: usize,
        /// Envs in the session.
        num_envs: usize,
    },
    /// The reply would not fit in one message.
    #[error("the reply would be over {max} bytes; ask for fewer slots")]
    ReplyTooLarge {
        /// The limit.
        max: usize,
    },
    /// Too many control requests in flight.
    #[error("worker {worker_id} has {in_flight} control requests in flight, its limit; retry shortly")]
    Busy {
        /// The worker.
        worker_id: String,
        /// Requests in flight.
        in_flight: usize,
    },
    /// The learner already has a session of this id here.
    #[error(
        "learner {learner_id} already has a session {session_id} on worker {worker_id}; close it first \
         or open under another session id"
    )]
    DuplicateSession {
        /// The worker.
        worker_id: String,
        /// The learner.
        learner_id: String,
        /// The session id in use.
        session_id: u64,
    },
    /// Not enough free env slots.
    #[error(
        "worker {worker_id} has {free} free slots, {requested} requested; open fewer envs here or place \
         them on another worker"
    )]
    CapacityExhausted {
        /// The worker.
        worker_id: String,
        /// Slots the request asked for.
        requested: usize,
        /// Slots free right now.
        free: u32,
    },
    /// An open request without envs.
    #[error("an open request needs at least one env index in env_indices")]
    NoEnvs,
    /// `first_episodes` does not match `env_indices`.
    #[error("first_episodes has {got} entries for {envs} envs: give one per env, or none for all 0")]
    FirstEpisodes {
        /// Entries given.
        got: usize,
        /// Envs requested.
        envs: usize,
    },
    /// A slot index beyond the session.
    #[error("slot {slot} is out of range: the session has {num_envs} envs (slots 0 to {last})", last = num_envs - 1)]
    SlotOutOfRange {
        /// The slot asked for.
        slot: u32,
        /// Envs in the session.
        num_envs: usize,
    },
    /// `set_attr` on a built-in attribute.
    #[error("attribute `{name}` is read-only (built-ins: {built_ins}); set_attr takes any other name")]
    ReadOnlyAttribute {
        /// The attribute.
        name: String,
        /// The session's built-in attributes, comma-separated.
        built_ins: String,
    },
    /// `get_attr` of an attribute nobody set.
    #[error(
        "slot {slot} has no attribute `{name}`: built-ins are {built_ins}; any other name exists \
         once set_attr has set it"
    )]
    UnknownAttribute {
        /// The attribute.
        name: String,
        /// The slot that lacks it.
        slot: u32,
        /// The session's built-in attributes, comma-separated.
        built_ins: String,
    },
    /// An attribute value or reset options that are not JSON.
    #[error("{what} is not valid JSON: {problem}")]
    BadJson {
        /// Which field.
        what: &'static str,
        /// The parser's message.
        problem: String,
    },
    /// The user attribute store would grow beyond its limits.
    #[error("{0}")]
    AttributeLimit(String),
    /// Reset options the envs do not understand.
    #[error("reset options must be a JSON object; lookout envs take no reset options, got {0}")]
    UnsupportedOptions(String),
    /// A render scale out of range.
    #[error("px_per_m must be in 1..={max}, got {got}")]
    PxPerM {
        /// The scale asked for.
        got: u32,
        /// The largest allowed.
        max: u32,
    },
    /// A render request for envs that do not render.
    #[error("these envs do not render frames (their render_mode is null)")]
    NoFrames,
    /// The frames would not fit in one message.
    #[error(
        "{frames} frames of {width_px} x {height_px} px are {bytes} bytes, over the {max} byte message \
         limit; render fewer slots or use a smaller px_per_m"
    )]
    FramesTooLarge {
        /// Frames asked for.
        frames: usize,
        /// Frame width.
        width_px: u32,
        /// Frame height.
        height_px: u32,
        /// Bytes they would take.
        bytes: usize,
        /// The limit.
        max: usize,
    },
    /// An evaluation of no games, or of more than one request may hold.
    #[error(
        "an evaluate request plays 1 to {max} games, got {games}; split the games over several requests"
    )]
    GameCount {
        /// Games asked for.
        games: usize,
        /// The most one request plays.
        max: usize,
    },
    /// The environment refused or failed (its message and code, unchanged).
    #[error(transparent)]
    Env(#[from] EnvError),
    /// Zenoh refused a declaration the request needs.
    #[error("worker transport error: {0}")]
    Transport(String),
}

impl RequestError {
    /// The code a learner can branch on.
    pub fn code(&self) -> ErrorCode {
        match self {
            RequestError::Decode(err) => ErrorCode::from(err),
            RequestError::UnknownSession { .. }
            | RequestError::WrongCapability { .. }
            | RequestError::Unsealed { .. } => ErrorCode::UnknownSession,
            RequestError::LearnerQuota { .. } => ErrorCode::CapacityExhausted,
            RequestError::Busy { .. } => ErrorCode::Busy,
            RequestError::CapacityExhausted { .. } => ErrorCode::CapacityExhausted,
            RequestError::ReadOnlyAttribute { .. } | RequestError::UnknownAttribute { .. } => {
                ErrorCode::UnknownAttribute
            }
            RequestError::Env(err) => err.code,
            RequestError::Transport(_) => ErrorCode::Internal,
            _ => ErrorCode::BadRequest,
        }
    }

    /// The error reply sent back (its message at most [`MAX_ERROR_BYTES`]).
    pub fn to_reply(&self) -> ErrorReply {
        ErrorReply {
            code: self.code(),
            message: clip(&self.to_string(), MAX_ERROR_BYTES),
        }
    }
}

/// Longest error message a reply or a log line carries, bytes: an error about a long input
/// quotes only its start.
pub const MAX_ERROR_BYTES: usize = 512;

/// `text` cut to at most `max` bytes at a character boundary, saying how long it was.
pub fn clip(text: &str, max: usize) -> String {
    if text.len() <= max {
        return text.to_owned();
    }
    format!("{}... ({} bytes)", prefix(text, max), text.len())
}

/// The longest start of `text` of at most `max_bytes` bytes that ends at a character boundary.
pub(crate) fn prefix(text: &str, max_bytes: usize) -> &str {
    let end = (0..=max_bytes.min(text.len()))
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0);
    &text[..end]
}

/// A refused step request: counted as dropped, and published as a `StepError` when the key
/// names a session.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StepRejection {
    /// The payload is not a `StepRequest` of this protocol version.
    #[error("step request does not decode: {0}")]
    Decode(#[from] DecodeError),
    /// No such session for this learner.
    #[error(
        "learner {learner_id} has no session {session_id} on this worker (closed, freed, or never \
         opened); open one before stepping"
    )]
    UnknownSession {
        /// The learner of the key.
        learner_id: String,
        /// The session of the key.
        session_id: u64,
    },
    /// Body and key disagree on the session.
    #[error("the request body names session {body} but was published on the key of session {key}")]
    SessionMismatch {
        /// Session id in the key.
        key: u64,
        /// Session id in the body.
        body: u64,
    },
    /// A duplicate or late request.
    #[error("seq {seq} is not above the last stepped seq {last}: a duplicate or late request, dropped")]
    Stale {
        /// The request's seq.
        seq: u64,
        /// The last seq stepped.
        last: u64,
    },
    /// The request does not carry the session's capability, or is not sealed with the
    /// session's key: not from its owner. Counted and dropped; no `StepError` goes to the
    /// owner, whose training it must not disturb.
    #[error("the step request is not sealed with the session's key (not from its owner)")]
    Forged,
    /// The actions break the rule of every batch (count, finiteness).
    #[error(transparent)]
    Actions(#[from] ActionError),
    /// The environment failed to step.
    #[error(transparent)]
    Env(EnvError),
}

impl StepRejection {
    /// The code of the published `StepError`.
    pub fn code(&self) -> ErrorCode {
        match self {
            StepRejection::Decode(err) => ErrorCode::from(err),
            StepRejection::UnknownSession { .. } => ErrorCode::UnknownSession,
            StepRejection::Env(err) => err.code,
            _ => ErrorCode::BadRequest,
        }
    }
}

/// Why a worker could not start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum WorkerError {
    /// Zenoh refused one of the worker's declarations.
    #[error(
        "cannot declare the {what} on `{key}`: {cause} (check the Zenoh configuration and access control)"
    )]
    Declare {
        /// What was declared.
        what: &'static str,
        /// Its key expression.
        key: String,
        /// Zenoh's error.
        cause: String,
    },
    /// The stepping thread pool could not be built.
    #[error("cannot start the stepping threads: {0} (try a smaller --threads)")]
    Pool(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_text_is_cut_at_a_character_boundary() {
        assert_eq!(prefix("abc", 8), "abc");
        assert_eq!(prefix("aé", 2), "a", "é is two bytes; half of it is not text");
        assert_eq!(clip("ééé", 3), "é... (6 bytes)");
        assert_eq!(clip("short", MAX_ERROR_BYTES), "short");
    }

    #[test]
    fn codes_follow_the_variants() {
        let version = RequestError::Decode(DecodeError::VersionMismatch { ours: 1, theirs: 2 });
        assert_eq!(version.code(), ErrorCode::VersionMismatch);
        assert!(version.to_reply().message.contains("v2"));
        let capacity = RequestError::CapacityExhausted {
            worker_id: "w".into(),
            requested: 4,
            free: 2,
        };
        assert_eq!(capacity.code(), ErrorCode::CapacityExhausted);
        assert!(capacity.to_string().contains("2 free slots, 4 requested"));
        let read_only = RequestError::ReadOnlyAttribute {
            name: "preset".into(),
            built_ins: "preset, spec".into(),
        };
        assert_eq!(read_only.code(), ErrorCode::UnknownAttribute);
        assert_eq!(
            RequestError::SlotOutOfRange { slot: 9, num_envs: 2 }.to_string(),
            "slot 9 is out of range: the session has 2 envs (slots 0 to 1)"
        );
    }

    #[test]
    fn environment_errors_keep_their_code_and_message() {
        let env = EnvError::new(ErrorCode::UnknownPreset, "unknown preset `x`");
        let err = RequestError::from(env);
        assert_eq!(err.code(), ErrorCode::UnknownPreset);
        assert_eq!(err.to_reply().message, "unknown preset `x`");
    }
}
