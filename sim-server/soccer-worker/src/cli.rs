//! The command line of `lookout-worker`, so the binary stays a few lines: clap definitions,
//! their conversion to validated [`crate::worker::Settings`] and `zenoh::Config`, and
//! the tool subcommands.
//!
//! `lookout-worker [FLAGS]` serves env slots (the daemon); `lookout-worker bench`,
//! `baselines` and `loadgen` are tools.
//!
//! # Layout
//! - [`Args`], [`Command`], [`ServeArgs`] (this file).
//! - [`ZenohArgs`] (`zenoh_args`): the shared Zenoh flags and `TryFrom<&ZenohArgs> for Config`.
//! - [`LogArgs`] (`logging`): `--log-level`, `--log-json`.
//! - [`BenchArgs`], [`BaselinesArgs`], [`LoadgenArgs`] (`tools`): the tool subcommands.

mod logging;
mod tools;
mod zenoh_args;

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use lookout_proto::{keyexpr, KeyError};

pub use self::{
    logging::{LogArgs, LogError},
    tools::{BaselinesArgs, BenchArgs, LoadgenArgs, ToolError},
    zenoh_args::{Mode, ZenohArgs, ZenohConfigError, DEFAULT_LEASE_MS},
};
use crate::worker::{self, Settings};

/// `lookout-worker`: serves lookout simulation env slots over Zenoh (no subcommand), or runs
/// a tool.
#[derive(Parser, Debug)]
#[command(name = "lookout-worker", version, args_conflicts_with_subcommands = true)]
pub struct Args {
    /// The daemon's flags (when no subcommand is given).
    #[command(flatten)]
    pub serve: ServeArgs,
    /// Logging, for every command.
    #[command(flatten)]
    pub log: LogArgs,
    /// A tool instead of the daemon.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The tools.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Simulation throughput: env-steps/s in total and per core.
    Bench(BenchArgs),
    /// The baselines (entropy, static pattern, random) on seeded games.
    Baselines(BaselinesArgs),
    /// Load on the workers of a namespace: vector steps/s, env steps/s, round-trip latency.
    Loadgen(LoadgenArgs),
}

/// The daemon's flags.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct ServeArgs {
    /// Namespace of every key: workers and learners meet only within one.
    #[arg(long, default_value = keyexpr::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Worker id [default: HOSTNAME-PID].
    #[arg(long)]
    pub id: Option<String>,
    /// Env slots offered [default: 64 per thread].
    #[arg(long)]
    pub capacity: Option<u32>,
    /// Threads stepping the envs [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Sessions with fewer envs step on the thread that received the request instead of
    /// waking the stepping threads (cheaper for small sessions).
    #[arg(long, default_value_t = worker::DEFAULT_PARALLEL_MIN_ENVS)]
    pub parallel_min_envs: usize,
    /// A directory whose game logs learners may name in their configuration
    /// (`motion.game_logs`, e.g. for `lookout eval --game-log`); repeatable. Without it the
    /// worker loads no files a learner names.
    #[arg(long, value_name = "DIR")]
    pub game_log_dir: Vec<PathBuf>,
    /// Zenoh network.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// Daemon flags that do not make valid settings.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// A namespace or worker id that is not a valid key segment.
    #[error(transparent)]
    Key(#[from] KeyError),
    /// A `--game-log-dir` that is not a readable directory.
    #[error("--game-log-dir {}: {source}", path.display())]
    GameLogDir {
        /// The directory given.
        path: PathBuf,
        /// Why it cannot be used.
        source: std::io::Error,
    },
}

impl ServeArgs {
    /// The validated worker settings.
    pub fn settings(&self) -> Result<Settings, SettingsError> {
        let id = self.id.clone().unwrap_or_else(worker::default_worker_id);
        let mut settings = Settings::new(&self.namespace, &id)?;
        settings.game_log_dirs = self
            .game_log_dir
            .iter()
            .map(|path| {
                path.canonicalize().map_err(|source| SettingsError::GameLogDir {
                    path: path.clone(),
                    source,
                })
            })
            .collect::<Result<_, _>>()?;
        settings.threads = self.threads.unwrap_or(settings.threads).max(1);
        settings.capacity = self
            .capacity
            .unwrap_or_else(|| worker::default_capacity(settings.threads));
        settings.parallel_min_envs = self.parallel_min_envs;
        Ok(settings)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_subcommand_is_the_daemon() {
        let args = Args::try_parse_from(["lookout-worker", "--namespace", "ns", "--threads", "3"]).unwrap();
        assert!(args.command.is_none());
        let settings = args.serve.settings().unwrap();
        assert_eq!((settings.namespace.as_str(), settings.threads), ("ns", 3));
        assert_eq!(settings.capacity, 3 * worker::SLOTS_PER_CORE);
    }

    #[test]
    fn subcommands_and_bad_namespaces() {
        let args = Args::try_parse_from(["lookout-worker", "loadgen", "--envs", "8", "--log-level", "debug"])
            .unwrap();
        assert!(matches!(args.command, Some(Command::Loadgen(_))));
        assert_eq!(args.log.log_level, "debug");
        let args = Args::try_parse_from(["lookout-worker", "--namespace", "a/b"]).unwrap();
        assert!(args.serve.settings().unwrap_err().to_string().contains("a/b"));
        assert!(
            Args::try_parse_from(["lookout-worker", "--version"]).is_err(),
            "prints the version"
        );
    }
}
