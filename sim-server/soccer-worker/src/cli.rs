//! The command line of `lookout-worker`: the generic worker's daemon flags
//! (`lookout_worker::cli::ServeArgs`) plus `--game-log-dir`, and the tool subcommands.
//!
//! `lookout-worker [FLAGS]` serves soccer env slots (the daemon); `lookout-worker bench`,
//! `baselines` and `loadgen` are tools.

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use lookout_client::cli::LoadgenArgs;
use lookout_node::LogArgs;
use lookout_worker::cli::ServeArgs;

use crate::tools::{BaselinesArgs, BenchArgs};

/// `lookout-worker`: serves lookout simulation env slots over Zenoh (no subcommand), or runs
/// a tool.
#[derive(Parser, Debug)]
#[command(name = "lookout-worker", version, args_conflicts_with_subcommands = true)]
pub struct Args {
    /// The daemon's flags (when no subcommand is given).
    #[command(flatten)]
    pub serve: SoccerServeArgs,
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
    /// The baselines (entropy, static pattern, random, track-search) on seeded games.
    Baselines(BaselinesArgs),
    /// Load on the workers of a namespace: vector steps/s, env steps/s, round-trip latency.
    Loadgen(LoadgenArgs),
}

/// The daemon's flags: the generic worker's and the soccer world's.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct SoccerServeArgs {
    /// The generic worker's flags.
    #[command(flatten)]
    pub worker: ServeArgs,
    /// A directory whose game logs learners may name in their configuration
    /// (`motion.game_logs`, e.g. for `lookout eval --game-log`); repeatable. Without it the
    /// worker loads no files a learner names.
    #[arg(long, value_name = "DIR")]
    pub game_log_dir: Vec<PathBuf>,
}

/// A `--game-log-dir` that is not a readable directory.
#[derive(Debug, thiserror::Error)]
#[error("--game-log-dir {}: {source}", path.display())]
pub struct GameLogDirError {
    /// The directory given.
    path: PathBuf,
    /// Why it cannot be used.
    source: std::io::Error,
}

impl SoccerServeArgs {
    /// The soccer server these flags describe (game-log directories made canonical).
    pub fn server(&self) -> Result<crate::SoccerServer, GameLogDirError> {
        let dirs = self
            .game_log_dir
            .iter()
            .map(|path| {
                path.canonicalize().map_err(|source| GameLogDirError {
                    path: path.clone(),
                    source,
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(crate::SoccerServer::new(dirs))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_subcommand_is_the_daemon() {
        let args = Args::try_parse_from(["lookout-worker", "--namespace", "ns", "--threads", "3"]).unwrap();
        assert!(args.command.is_none());
        let settings = args.serve.worker.settings().unwrap();
        assert_eq!((settings.namespace.as_str(), settings.threads), ("ns", 3));
        assert_eq!(settings.capacity, 3 * lookout_worker::SLOTS_PER_CORE);
    }

    #[test]
    fn subcommands_and_bad_namespaces() {
        let args = Args::try_parse_from(["lookout-worker", "loadgen", "--envs", "8", "--log-level", "debug"])
            .unwrap();
        assert!(matches!(args.command, Some(Command::Loadgen(_))));
        assert_eq!(args.log.log_level, "debug");
        let args = Args::try_parse_from(["lookout-worker", "--namespace", "a/b"]).unwrap();
        assert!(args.serve.worker.settings().unwrap_err().to_string().contains("a/b"));
        let args = Args::try_parse_from(["lookout-worker", "--game-log-dir", "/nonexistent/logs"]).unwrap();
        assert!(args.serve.server().unwrap_err().to_string().contains("/nonexistent/logs"));
        assert!(
            Args::try_parse_from(["lookout-worker", "--version"]).is_err(),
            "prints the version"
        );
    }
}
