//! `lookout-soccer-worker`: the generic lookout worker serving the soccer simulation, and the
//! tools of its `lookout-worker` binary. The simulation itself is `lookout_sim`; the worker
//! machinery (sessions, Zenoh, shutdown) is `lookout_worker`; this crate is what joins them:
//! how a worker serves the soccer world ([`SoccerServer`], through `lookout_env_api`'s
//! traits) and what the binary's tools measure and print.
//!
//! # Layout
//! - [`SoccerServer`] (`served`): presets, profiles and scripted policies of the soccer world
//!   as a worker advertises them; its sessions, attributes, frames and baseline games.
//! - [`bench()`] (`bench`): simulation throughput; [`evaluate_all_baselines`],
//!   [`baseline_table`], [`render_frame`] (`baseline_report`): the baselines on seeded games.
//! - [`cli`]: the `lookout-worker` command line (the daemon's flags, `--game-log-dir`, the
//!   tool subcommands); `tools`: the `bench` and `baselines` subcommands
//!   ([`BenchArgs`], [`BaselinesArgs`]). `loadgen` is `lookout_client`'s.
//!
//! # Example
//! ```
//! use lookout_soccer_worker::{bench, BenchOptions};
//!
//! let report = bench(&BenchOptions {
//!     preset: "pattern_base".into(),
//!     profile: lookout_sim::Profile::Thesis,
//!     envs: 2,
//!     seconds: 0.01,
//!     threads: 1,
//! })?;
//! assert_eq!(report.env_steps, 2 * report.vector_steps);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod baseline_report;
mod bench;
pub mod cli;
mod served;
mod tools;

pub use crate::{
    baseline_report::{
        evaluate_all as evaluate_all_baselines, render_frame, table as baseline_table, BaselineResult,
    },
    bench::{run as bench, BenchOptions, BenchReport},
    served::SoccerServer,
    tools::{BaselinesArgs, BenchArgs, ToolError},
};
