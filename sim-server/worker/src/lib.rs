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
//! - `session`, `attrs`, `spec`: one session's envs, attributes, renders and spaces.
//! - [`Settings`] (`settings`), [`RequestError`]/[`StepRejection`]/[`WorkerError`] (`error`),
//!   `stats` (counters, log rate limit), [`shutdown_signal`] (`shutdown`).
//!
//! # Example
//! ```no_run
//! use lookout_sim::worker::{self, Settings};
//!
//! # async fn serve() -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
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
mod steps;
mod table;
mod zenoh_io;

pub use self::{
    error::{RequestError, StepRejection, WorkerError},
    settings::{
        cores, default_capacity, default_worker_id, host_name, Settings, DEFAULT_LEARNER_GRACE,
        DEFAULT_LEARNER_RETURN_GRACE, DEFAULT_PARALLEL_MIN_ENVS, SLOTS_PER_CORE,
    },
    shutdown::shutdown_signal,
    zenoh_io::run,
};
