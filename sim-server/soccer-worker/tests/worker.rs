//! Wire tests of `lookout-worker`: real worker processes on loopback (each in its own
//! namespace, on its own port, multicast off), driven by `lookout_client`. Groups:
//!
//! - `helpers`: starting workers (killed on drop), connecting clients, polling with a deadline.
//! - `session`: open / reset / step / close over the wire; auto-reset and terminal
//!   observations compared bit for bit with an in-process `VecEnv`; attributes and frames;
//!   refusals (capacity, unknown preset, bad overrides, bad steps) that name the problem.
//! - `isolation`: two learners on one worker; namespaces.
//! - `lifecycle`: a SIGKILLed learner's slots are freed; SIGTERM publishes a goodbye,
//!   withdraws the token and exits 0; discovery with no flags (loopback multicast).
//! - `loadgen`: `lookout-worker loadgen` over two workers, JSON report.
//! - `robustness`: thousands of random and mutated messages on every key; another protocol
//!   version is refused naming both versions.

#[path = "worker/helpers.rs"]
mod helpers;
#[path = "worker/isolation.rs"]
mod isolation;
#[path = "worker/lifecycle.rs"]
mod lifecycle;
#[path = "worker/loadgen.rs"]
mod loadgen;
#[path = "worker/robustness.rs"]
mod robustness;
#[path = "worker/session.rs"]
mod session;
