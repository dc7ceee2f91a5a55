//! Why a game log cannot be used: [`GameLogError`] names the file, [`GameLogErrorKind`] says
//! what is wrong with it.

use std::path::{Path, PathBuf};

use super::parse::BALL_NAME;

/// Why a game log cannot be used: the file concerned and what is wrong with it.
#[derive(Debug, thiserror::Error)]
#[error("game log `{}`: {kind}", path.display())]
pub struct GameLogError {
    path: PathBuf,
    /// Read by value in the tests.
    pub(super) kind: GameLogErrorKind,
}

impl GameLogError {
    /// The error for `path` (the base path for errors about the whole log).
    pub(in crate::motion) fn new(path: &Path, kind: GameLogErrorKind) -> Self {
        Self {
            path: path.to_path_buf(),
            kind,
        }
    }

    /// The file concerned (the base path for errors about the whole log).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What is wrong.
    pub fn kind(&self) -> &GameLogErrorKind {
        &self.kind
    }
}

/// What is wrong with a game log file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GameLogErrorKind {
    /// A file of the pair does not exist.
    #[error("no such file (a game log is a pair `<name>.x3d` + `<name>.json`; pass `<name>`)")]
    MissingFile,
    /// A file exists but cannot be read.
    #[error("cannot read it: {0}")]
    Read(std::io::Error),
    /// The x3d file is not well-formed XML.
    #[error("not valid XML: {0}")]
    Xml(roxmltree::Error),
    /// The JSON file is not JSON of the web-log shape.
    #[error("not a Webots web-log JSON (`{{\"frames\": [{{\"time\": ms, \"poses\": [..]}}]}}`): {0}")]
    Json(serde_json::Error),
    /// A `Transform`'s `id` attribute is not a letter followed by a number.
    #[error("Transform `{name}` has id `{id}`; expected a letter and a number, e.g. `n123`")]
    BadNodeId {
        /// The node's name.
        name: String,
        /// The id attribute as found.
        id: String,
    },
    /// A translation or rotation does not hold the expected count of finite numbers.
    #[error("object {id} has {field} `{value}`; expected {expected} space-separated numbers")]
    MalformedPose {
        /// The object id.
        id: u64,
        /// `translation` or `rotation`.
        field: &'static str,
        /// The value as found.
        value: String,
        /// How many numbers the field needs.
        expected: usize,
    },
    /// Frame times are not finite and strictly increasing.
    #[error("frame {index} has time {time_ms} ms; frame times must increase strictly")]
    BadFrameTime {
        /// The frame's index.
        index: usize,
        /// The frame's time, ms.
        time_ms: f64,
    },
    /// No ball node, or the ball is never on the field.
    #[error("no Transform named `{BALL_NAME}` with an on-field pose")]
    NoBall,
    /// Fewer robots with an on-field pose than an episode needs.
    #[error(
        "{found} robots (Transforms named `.. player ..`) with an on-field pose; \
         an episode needs {needed}"
    )]
    TooFewRobots {
        /// Usable robots found.
        found: usize,
        /// Robots an episode needs.
        needed: usize,
    },
    /// The log's common span holds fewer grid points than an episode needs.
    #[error(
        "{available_steps} grid points where the ball and all robots are on the field; \
         an episode needs {needed_steps}"
    )]
    TooShort {
        /// Grid points in the common span.
        available_steps: usize,
        /// Grid points an episode needs (its steps + 1).
        needed_steps: usize,
    },
    /// The log was loaded for another time step than the episode runs at.
    #[error(
        "loaded for a {log_dt_s} s step, but the episode runs at {dt_s} s; \
         load it with the episode's step"
    )]
    TimeStepMismatch {
        /// The step the log was loaded for, s.
        log_dt_s: f64,
        /// The episode's step, s.
        dt_s: f64,
    },
}
