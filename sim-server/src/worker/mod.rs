//! The `lookout-worker` daemon: hosts env slots for any number of learners over Zenoh.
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
//! sessions are freed at once; a learner that never declared a token loses its sessions after
//! [`Settings::learner_grace`]. Step requests carry a `seq` that must rise: a duplicate or late
//! request is refused (`StepError`) and counted in `dropped_messages`, never stepped.
//!
//! # Threading
//! Steps run inside the Zenoh subscriber callback: the callback decodes the request, locks the
//! session, steps its `VecEnv` on the worker's rayon pool (`--threads`), encodes the reply
//! into the session's reused buffer and publishes it with `.wait()`. Sessions step in parallel
//! when their requests arrive on different links (a mutex per session, none across them).
//! This was measured against a dedicated stepping thread fed by a channel; see the crate
//! README's worker section for the numbers. Control requests run on tokio's blocking
//! threads, info queries and liveliness events on tokio tasks.
//!
//! # Layout
//! - [`run`] (`zenoh_io`): the Zenoh declarations, callbacks and tasks; the only file here
//!   that imports `zenoh`.
//! - `service`: request handling independent of Zenoh, behind a small `Transport` trait.
//! - `table`: who owns which session, free slots, learner liveliness.
//! - `session`, `attrs`, `spec`: one session's envs, attributes, renders and spaces.
//! - [`Settings`] (`settings`), [`RequestError`]/[`StepRejection`]/[`WorkerError`] (`error`),
//!   `stats` (counters, log rate limit), [`shutdown_signal`] (`shutdown`).
//!
//! # Example
//! ```no_run
//! use lookout_sim::worker::{self, Settings};
//!
//! # async fn serve() -> Result<(), Box<dyn std::error::Error>> {
//! let session = zenoh::open(zenoh::Config::default()).await?;
//! let settings = Settings::new("default", "worker-a")?;
//! worker::run(session, settings, worker::shutdown_signal()).await?;
//! # Ok(())
//! # }
//! ```
//!
//! [`WorkerInfo`]: lookout_proto::WorkerInfo

mod attrs;
mod error;
mod service;
mod session;
mod settings;
mod shutdown;
mod spec;
mod stats;
mod table;
mod zenoh_io;

pub use self::{
    error::{RequestError, StepRejection, WorkerError},
    settings::{
        cores, default_capacity, default_worker_id, host_name, Settings, DEFAULT_LEARNER_GRACE,
        DEFAULT_PARALLEL_MIN_ENVS, SLOTS_PER_CORE,
    },
    shutdown::shutdown_signal,
    zenoh_io::run,
};
