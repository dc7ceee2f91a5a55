//! The simulation library's error type.

use crate::config::ConfigError;
use crate::motion::GameLogError;

/// Why a simulation call failed. Every message names the problem and the offending input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A game log could not be used.
    #[error(transparent)]
    GameLog(#[from] GameLogError),
    /// A vector env needs at least one env.
    #[error("a vector env needs at least one env")]
    NoEnvs,
    /// The action batch breaks the rule of every batch ([`lookout_proto::check_actions`]).
    #[error(transparent)]
    Action(#[from] lookout_proto::ActionError),
    /// A picture could not be written.
    #[error("{0}")]
    Render(String),
    /// The work was cancelled (its requester went away).
    #[error("cancelled: the learner that asked for it is gone")]
    Cancelled,
    /// A per-env list has the wrong length.
    #[error("expected one first-episode index per env ({expected}), got {got}")]
    EpisodeCount {
        /// num_envs.
        expected: usize,
        /// What arrived.
        got: usize,
    },
}
