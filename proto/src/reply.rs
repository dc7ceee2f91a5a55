//! Control-plane replies: one [`ControlReply`] answers each
//! [`ControlRequest`](crate::ControlRequest).

use serde::{Deserialize, Serialize};

use crate::control::Capability;
use crate::error::{DecodeError, ErrorCode};
use crate::spec::{EnvSpec, MetricSpec, ObservationBatch};
use crate::seal::KeyShare;
use crate::text;

/// The answer to a control request. Wire: `u32` variant index (Opened 0, Reset 1, Closed 2,
/// Attr 3, AttrSet 4, Rendered 5, Error 6, Evaluated 7), then the payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ControlReply {
    /// The session is open; here are its spaces.
    Opened(OpenReply),
    /// The session was reset; here are the first observations of every env.
    Reset(ObservationBatch),
    /// The session is closed and its slots are free.
    Closed,
    /// The attribute values asked for.
    Attr(AttrReply),
    /// The attribute was written.
    AttrSet,
    /// The rendered images.
    Rendered(RenderReply),
    /// The request failed; nothing changed on the worker.
    Error(ErrorReply),
    /// The metrics of the games an `EvaluateRequest` asked for.
    Evaluated(EvaluateReply),
}

/// Payload of `ControlReply::Opened`.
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
pub struct OpenReply {
    /// The session id of the request, echoed.
    pub session_id: u64,
    /// The session's capability: every later request on it and every step carries it.
    pub capability: Capability,
    /// The worker's fresh X25519 share of the session's key exchange: with the learner's it
    /// makes the session's key (`seal::Handshake`). The `Opened` reply is sealed with that key
    /// and sequence number 0.
    pub worker_share: KeyShare,
    /// The session's spaces and resolved configuration.
    pub spec: EnvSpec,
}

/// Payload of `ControlReply::Attr`.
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
pub struct AttrReply {
    /// One JSON value per requested slot, in the order of the request's `slots`.
    #[serde(deserialize_with = "text::strings")]
    pub values_json: Vec<String>,
}

/// Payload of `ControlReply::Rendered`: one RGB image per requested slot.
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
pub struct RenderReply {
    /// Image width, pixels.
    pub width_px: u32,
    /// Image height, pixels.
    pub height_px: u32,
    /// `K x height_px x width_px x 3` bytes (RGB, row-major), K = the number of requested
    /// slots, in the request's order.
    pub frames: Vec<u8>,
}

/// Payload of `ControlReply::Evaluated`: one result per requested game, in request order.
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
pub struct EvaluateReply {
    /// The preset the games were played with (the request's, or the env's default for its
    /// scripted policies when the request named none).
    #[serde(deserialize_with = "text::string")]
    pub preset: String,
    /// The profile they were played in, by its own name (the request's, resolved, or the
    /// env's default).
    #[serde(deserialize_with = "text::string")]
    pub profile: String,
    /// Resolution of every game's coverage grid, cells per metre; 0 when coverage was not
    /// counted.
    pub coverage_cells_per_m: u32,
    /// Rows (along y) of every game's coverage grid; 0 when coverage was not counted.
    pub coverage_rows: u32,
    /// Columns (along x) of every game's coverage grid; 0 when coverage was not counted.
    pub coverage_cols: u32,
    /// What each game's `metrics` are, in order.
    pub metrics: Vec<MetricSpec>,
    /// The games.
    pub games: Vec<GameResult>,
}

/// The metrics of one evaluated game (one full episode).
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(module = "lookout._wire", frozen, eq, new = "from_fields", from_py_object)
)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GameResult {
    /// The game (env index of episode 0).
    pub game: u64,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Steps played.
    pub length: u32,
    /// The game's metric values, one per entry of the reply's `metrics`, in order.
    pub metrics: Vec<f64>,
    /// Mean over steps of the fraction of the field's cells in view; 0 when coverage was not
    /// counted.
    pub field_coverage: f64,
    /// Steps each field cell spent in view, `coverage_rows x coverage_cols` row-major (row = y);
    /// empty when coverage was not counted.
    pub coverage_counts: Vec<u32>,
}

/// Payload of `ControlReply::Error`.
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
pub struct ErrorReply {
    /// What kind of failure, for programs.
    pub code: ErrorCode,
    /// What went wrong and what to do, for people.
    #[serde(deserialize_with = "text::string")]
    pub message: String,
}

impl EvaluateReply {
    /// Checks what a decoded reply says of its metrics: a valid list
    /// ([`MetricSpec::check_all`]) and one value per metric in every game.
    pub fn check_metrics(&self) -> Result<(), DecodeError> {
        let malformed = |what: String| DecodeError::Malformed(format!("EvaluateReply with {what}"));
        MetricSpec::check_all(&self.metrics).map_err(malformed)?;
        match self.games.iter().find(|g| g.metrics.len() != self.metrics.len()) {
            Some(g) => Err(malformed(format!(
                "game {} of {} metric values ({} metrics named)",
                g.game,
                g.metrics.len(),
                self.metrics.len()
            ))),
            None => Ok(()),
        }
    }
}

impl From<&DecodeError> for ErrorReply {
    /// The reply a worker sends when a request does not decode: the code and the error text.
    fn from(err: &DecodeError) -> ErrorReply {
        ErrorReply {
            code: err.into(),
            message: err.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode, HEADER_LEN};

    #[test]
    fn unit_replies_are_a_bare_variant_index() {
        assert_eq!(&encode(&ControlReply::Closed)[HEADER_LEN..], &[2, 0, 0, 0]);
        assert_eq!(&encode(&ControlReply::AttrSet)[HEADER_LEN..], &[4, 0, 0, 0]);
    }

    #[test]
    fn error_codes_are_u32_in_declaration_order() {
        let reply = ControlReply::Error(ErrorReply {
            code: ErrorCode::Internal,
            message: String::new(),
        });
        let bytes = encode(&reply);
        assert_eq!(&bytes[HEADER_LEN..HEADER_LEN + 8], &[6, 0, 0, 0, 7, 0, 0, 0]);
        assert_eq!(decode::<ControlReply>(&bytes), Ok(reply));
    }

    #[test]
    fn a_version_mismatch_becomes_a_named_error_reply() {
        let reply = ErrorReply::from(&DecodeError::VersionMismatch { ours: 1, theirs: 2 });
        assert_eq!(reply.code, ErrorCode::VersionMismatch);
        assert!(
            reply.message.contains("v1") && reply.message.contains("v2"),
            "{}",
            reply.message
        );
        assert_eq!(ErrorCode::from(&DecodeError::Truncated), ErrorCode::BadRequest);
    }
}
