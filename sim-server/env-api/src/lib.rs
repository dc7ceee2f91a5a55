//! The contract between a `lookout-worker` and the environments it serves.
//!
//! A worker knows no environment of its own: it serves whatever implements [`EnvServer`] (which opens
//! sessions of envs from an `OpenRequest`) and [`ServedEnvs`] (one session's vector of envs:
//! spaces, reset, step, outputs, attributes, frames). Discovery, sessions, ownership, step
//! sequencing, fault tolerance and the wire format are the worker's; the spaces and the
//! numbers inside them are the environment's. The `lookout-worker` binary implements these
//! traits for the simulation of `lookout-sim`, `lookout-cartpole` for a CartPole, and a user's own Rust environment
//! implements them to get the same worker and the same Python `ZenohVecEnv`
//! (`lookout_worker::serve`).
//!
//! What the worker guarantees before calling in, so an implementation need not check again:
//! actions are `num_envs x action_dim` finite values (`lookout_proto::check_actions`), slots
//! are in range, reset options are empty, the render scale is in range and the frames fit in
//! one message.
//!
//! # Example
//! ```
//! use lookout_env_api::{EnvError, ServedEnvs};
//! # fn check(envs: &mut dyn ServedEnvs) -> Result<(), EnvError> {
//! envs.reset(lookout_env_api::ResetStart::Next)?;
//! let actions = vec![0.0; envs.num_envs() * envs.action_dim()];
//! envs.step(&actions)?;
//! assert_eq!(envs.outputs().rewards.len(), envs.num_envs());
//! # Ok(()) }
//! ```
//!
//! Observations are normalised: every value of `obs` is in [0, 1] (the learner's observation
//! space is `Box(0, 1)`); maps are bytes.
#![deny(missing_docs)]

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

pub use {rayon, serde_json};

use lookout_proto::{EnvSpec, EpisodeEnd, ErrorCode, EvaluateReply, EvaluateRequest, OpenRequest};
use rayon::ThreadPool;

/// Why an environment refused a request, with the code a learner branches on. The message
/// names the offending value and says what to do instead; the worker sends it back as is.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{message}")]
pub struct EnvError {
    /// The code of the error reply (`InvalidConfig`, `UnknownPreset`, `BadRequest`, ...).
    pub code: ErrorCode,
    /// What went wrong, in words.
    pub message: String,
}

impl EnvError {
    /// An error of `code` saying `message`.
    pub fn new(code: ErrorCode, message: impl Into<String>) -> EnvError {
        EnvError {
            code,
            message: message.into(),
        }
    }

    /// A request this environment does not support (`BadRequest`), e.g. an evaluation of an
    /// environment without scripted policies.
    pub fn unsupported(what: &str, env: &str) -> EnvError {
        EnvError::new(ErrorCode::BadRequest, format!("{env} environments do not support {what}"))
    }
}

/// Where the worker's threads come from: sessions of at least `parallel_min_envs` envs may
/// step on `pool`; smaller ones step on the caller's thread.
#[derive(Clone)]
pub struct StepThreads {
    /// The worker's stepping pool (`--threads` threads).
    pub pool: Arc<ThreadPool>,
    /// Sessions with fewer envs step serially (`--parallel-min-envs`).
    pub parallel_min_envs: usize,
}

/// Opens the sessions of one kind of environment; one per worker, shared by its threads.
pub trait EnvServer: Send + Sync + 'static {
    /// The names a learner may open (listed in the worker's `WorkerInfo`).
    fn presets(&self) -> Vec<String>;

    /// The profiles a request may name (listed in the worker's `WorkerInfo`); none by default.
    fn profiles(&self) -> Vec<String> {
        Vec::new()
    }

    /// The profile a request with an empty `profile` gets (listed in the worker's
    /// `WorkerInfo`, so a learner need not know it); empty for an environment without
    /// profiles.
    fn default_profile(&self) -> String {
        String::new()
    }

    /// The scripted policies [`evaluate`](Self::evaluate) plays (listed in the worker's
    /// `WorkerInfo`); none by default.
    fn scripted_policies(&self) -> Vec<String> {
        Vec::new()
    }

    /// Builds the envs of `request` (`request.env_indices.len() >= 1`, checked by the worker),
    /// not yet reset. Env `i` of the session is env index `request.env_indices[i]` of run
    /// `request.run_seed`: the same (seed, index, episode) must give the same episode on any
    /// worker.
    fn open(&self, request: &OpenRequest, threads: &StepThreads) -> Result<Box<dyn ServedEnvs>, EnvError>;

    /// Plays `request.games` with a scripted policy (`ControlRequest::Evaluate`, at most
    /// `lookout_proto::MAX_EVALUATE_GAMES` of them, checked by the worker) on `pool` (the
    /// worker's low-priority evaluation threads). An implementation bounds the steps one
    /// request may cost and stops soon after `cancel` is set (its learner is gone), with an
    /// error. Environments without scripted policies keep this default, which refuses.
    fn evaluate(
        &self,
        request: &EvaluateRequest,
        pool: &ThreadPool,
        cancel: &AtomicBool,
    ) -> Result<EvaluateReply, EnvError> {
        let _ = (request, pool, cancel);
        Err(EnvError::unsupported("scripted-policy evaluation", &self.name()))
    }

    /// Configuration overrides (TOML) a learner adds to an evaluation's sessions and requests
    /// (listed in the worker's `WorkerInfo`): what only evaluations measure; none by default.
    fn evaluation_overrides(&self) -> String {
        String::new()
    }

    /// What this environment is called in messages (e.g. `cartpole`).
    fn name(&self) -> String;
}

/// Where the episodes of a reset start.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResetStart<'a> {
    /// Every env restarts its stream at episode 0 of a new run seed.
    Reseed(u64),
    /// Env `i` starts episode `episodes[i]` (one per env, checked by the worker).
    Episodes(&'a [u64]),
    /// Every env starts its next episode.
    Next,
}

/// What the last reset or step left in a session, one row per env in slot order.
#[derive(Debug, Clone, Copy)]
pub struct StepOutputs<'a> {
    /// `num_envs x obs_dim` observations (after auto-reset: the new episode's first).
    pub obs: &'a [f32],
    /// `num_envs x map_len` feature maps, or empty.
    pub maps: &'a [u8],
    /// One reward per env (0 after a reset).
    pub rewards: &'a [f32],
    /// Per env: the episode ended in a terminal state.
    pub terminated: &'a [bool],
    /// Per env: the episode was cut (time limit).
    pub truncated: &'a [bool],
    /// The last observations of the episodes that ended, in slot order.
    pub terminal_obs: &'a [f32],
    /// The last maps of the episodes that ended, or empty.
    pub terminal_maps: &'a [u8],
}

/// One session's vector of envs: N envs of one configuration, auto-resetting when an
/// episode ends.
pub trait ServedEnvs: Send + 'static {
    /// The spaces and configuration the learner is told about.
    fn spec(&self) -> &EnvSpec;

    /// Envs in the session.
    fn num_envs(&self) -> usize;

    /// Action values per env.
    fn action_dim(&self) -> usize {
        self.spec().spaces.action_dim as usize
    }

    /// Starts new episodes.
    fn reset(&mut self, start: ResetStart<'_>) -> Result<(), EnvError>;

    /// Steps every env with its row of `actions`; an env whose episode ends resets itself.
    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError>;

    /// The outputs of the last reset or step.
    fn outputs(&self) -> StepOutputs<'_>;

    /// Appends the wire summaries of the episodes the last step ended to `ends`, in slot
    /// order, and their metric values to `metrics`: for each, one value per entry of
    /// `spec().metrics`, in that order.
    fn finished_episodes(&self, ends: &mut Vec<EpisodeEnd>, metrics: &mut Vec<f64>);

    /// The environment's own read-only attributes, in the order error messages list them
    /// (the worker adds `preset`, `profile`, `config`, `spec` and `render_mode`).
    fn attribute_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// The JSON value of the environment's attribute `name` of env `slot`; `None` when
    /// `name` is not one of [`attribute_names`](Self::attribute_names).
    fn attribute(&self, name: &str, slot: usize) -> Option<serde_json::Value> {
        let _ = (name, slot);
        None
    }

    /// The (width, height) of a frame at `px_per_m`, or `None` when the envs do not render.
    fn frame_size_px(&self, px_per_m: u32) -> Option<(u32, u32)> {
        let _ = px_per_m;
        None
    }

    /// Appends one RGB frame (`width x height x 3` bytes, rows top down) of env `slot` at
    /// `px_per_m` to `frames`; called only when [`frame_size_px`](Self::frame_size_px) is
    /// `Some`.
    fn render(&mut self, slot: usize, px_per_m: u32, frames: &mut Vec<u8>) -> Result<(), EnvError> {
        let _ = (slot, px_per_m, frames);
        Err(EnvError::unsupported("rendering", "these"))
    }
}
