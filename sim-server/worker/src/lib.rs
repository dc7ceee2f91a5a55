//! The lookout rollout worker: hosts env slots of any environment for any number of learners
//! over Zenoh. What it serves comes in through the [`EnvServer`] and [`ServedEnvs`] traits of
//! `lookout_env_api` (re-exported here); the worker knows no environment of its own. The
//! `lookout-worker` binary serves the simulation of `lookout-sim`, `lookout-cartpole-worker` a
//! CartPole.
//!
//! # Serve your own environment
//! Implement [`EnvServer`] and [`ServedEnvs`] for it, then call [`serve`] from `main`: you get
//! discovery, sessions, learner liveliness, step sequencing, bounded attribute stores, the
//! named errors, graceful shutdown and the Python learner's `ZenohVecEnv`. The
//! `lookout-cartpole` crate is the template (about 200 lines).
//!
//! A learner finds workers by their liveliness tokens, asks each for its [`WorkerInfo`]
//! (capacity, free slots, presets), opens sessions of K env slots on the control queryable,
//! and then steps each session with one `StepRequest` per vector step on the data plane. The
//! protocol (keys and messages) is `lookout_proto`'s; this module serves it.
//!
//! # Sessions
//! A session is owned by (`learner_id`, `session_id`): every control request carries both, and
//! so does every step key (`.../session/<lid>/<sid>/actions`). Another learner's session, or a
//! closed one, is `UnknownSession`. When a learner's liveliness token disappears, all its
//! sessions are freed once it has stayed away for [`Settings::learner_return_grace`] (a token
//! that returns sooner keeps them); a learner that never declared a token loses its sessions
//! after [`Settings::learner_grace`]. Step requests carry a `seq` that must rise: a duplicate or late
//! request is refused (`StepError`) and counted in `dropped_messages`, never stepped.
//!
//! # Threading
//! Steps run inside the Zenoh subscriber callback: the callback decodes the request, locks the
//! session, steps its `VecEnv`, encodes the reply into the session's reused buffer and
//! publishes it with `.wait()`. Sessions step in parallel when their requests arrive on
//! different links (a mutex per session, none across them). Sessions of fewer than
//! [`Settings::parallel_min_envs`] envs (default 128) step serially on the callback thread;
//! larger ones fan out over the worker's rayon pool (`--threads`).
//!
//! Why (release build, loopback, `lookout-worker loadgen`, the 2-core development VM): a
//! dedicated stepping thread fed by a channel was within noise of the callback (best p50 at
//! 8 envs 57 vs 51 us, 64 envs 594k vs 608k env steps/s) and costs a thread hand-off, so the
//! callback stays. Waking pool threads is what hurts: 64 envs of `pattern_base` step in 27 us
//! on the callback thread and in 47-71 us through the 2-thread pool, 8 envs in 4 us against
//! 50-60 us. Control requests run on tokio's blocking threads (opens build envs, renders paint
//! frames), info queries and liveliness events on tokio tasks.
//!
//! # Layout
//! - [`run`] (`zenoh_io`): the Zenoh declarations, callbacks and tasks; the only file here
//!   that imports `zenoh`.
//! - `service`, `steps`: request handling independent of Zenoh, behind a small `Transport`
//!   trait (control plane and liveliness; data plane).
//! - `table`: who owns which session, free slots, learner liveliness.
//! - `session`, `attrs`: one session's envs, attributes and renders.
//! - [`Settings`] (`settings`), [`RequestError`]/[`StepRejection`]/[`WorkerError`] (`error`),
//!   `stats` (counters, log rate limit), `shutdown` (the tasks' shutdown listener).
//! - `test_env` (tests only): a tiny environment the unit tests serve, so they need no real
//!   simulation.
//! - [`cli`]: the daemon's flags, shared by every worker binary. (The Rust learner-side
//!   client and the load generator are the `lookout-client` crate.)
//!
//! # Example
//! ```no_run
//! use std::sync::Arc;
//! use clap::Parser;
//!
//! #[derive(Parser)]
//! struct Args {
//!     #[command(flatten)]
//!     serve: lookout_worker::cli::ServeArgs,
//! }
//!
//! /// Serves `server` (your environment's `EnvServer`) with the flags of the command line.
//! fn serve_from_main(server: Arc<dyn lookout_worker::EnvServer>) -> Result<(), lookout_worker::ServeError> {
//!     lookout_worker::serve(server, &Args::parse().serve)
//! }
//! ```
//!
//! [`WorkerInfo`]: lookout_proto::WorkerInfo
#![deny(missing_docs)]

mod attrs;
pub mod cli;
mod error;
mod evaluations;
mod limits;
mod service;
mod session;
mod settings;
mod shutdown;
mod stats;
mod steps;
mod table;
#[cfg(test)]
mod test_env;
mod zenoh_io;

use std::sync::Arc;

pub use lookout_env_api::{EnvError, EnvServer, ResetStart, ServedEnvs, StepOutputs, StepThreads};

pub use self::{
    error::{RequestError, StepRejection, WorkerError},
    settings::{
        cores, default_capacity, default_worker_id, host_name, Settings, DEFAULT_LEARNER_GRACE,
        DEFAULT_LEARNER_RETURN_GRACE, DEFAULT_PARALLEL_MIN_ENVS, SLOTS_PER_CORE,
    },
    zenoh_io::run,
};

/// Why [`serve`] stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServeError {
    /// A namespace or worker id that is not a valid key segment.
    #[error(transparent)]
    Settings(#[from] lookout_proto::KeyError),
    /// The Zenoh flags do not make a configuration.
    #[error(transparent)]
    Zenoh(#[from] lookout_node::ZenohConfigError),
    /// The Zenoh session could not be opened.
    #[error("cannot open the Zenoh session (check --mode, --connect, --listen and --config): {0}")]
    Open(String),
    /// The tokio runtime could not start.
    #[error("cannot start the async runtime: {0}")]
    Runtime(std::io::Error),
    /// The worker could not start or serve.
    #[error(transparent)]
    Worker(#[from] WorkerError),
}

/// Runs a worker daemon serving `server`'s envs, configured by `args`, until SIGINT or SIGTERM
/// (then it says goodbye to its learners and frees every session). Blocks; starts its own
/// tokio runtime.
pub fn serve(server: Arc<dyn EnvServer>, args: &cli::ServeArgs) -> Result<(), ServeError> {
    let settings = args.settings()?;
    let config = zenoh::Config::try_from(&args.zenoh)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(ServeError::Runtime)?;
    runtime.block_on(async move {
        let session = zenoh::open(config).await.map_err(|err| ServeError::Open(err.to_string()))?;
        run(session, settings, server, lookout_node::shutdown_signal()).await?;
        Ok(())
    })
}
