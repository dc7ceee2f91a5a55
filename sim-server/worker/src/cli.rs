//! The command line every worker binary shares: the daemon's flags ([`ServeArgs`], turned into
//! validated [`Settings`]). A binary for one environment flattens them into its own `clap`
//! parser and adds its own flags and tools (`lookout-worker` adds `--game-log-dir`, `bench`,
//! `baselines`, and `loadgen` from `lookout_client::cli`).

use clap::Args;
use lookout_node::ZenohArgs;
use lookout_proto::{keyexpr, KeyError};

use crate::settings::{self, Settings, DEFAULT_PARALLEL_MIN_ENVS};

/// The daemon's flags.
#[derive(Args, Debug, Clone, PartialEq, Eq)]
pub struct ServeArgs {
    /// Namespace of every key: workers and learners meet only within one.
    #[arg(long, default_value = keyexpr::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Worker id [default: HOSTNAME-PID].
    #[arg(long)]
    pub id: Option<String>,
    /// Env slots offered [default: 64 per thread].
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..))]
    pub capacity: Option<u32>,
    /// The most env slots one learner may hold here [default: all].
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_slots_per_learner: Option<u32>,
    /// Threads stepping the envs [default: all cores].
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Sessions with fewer envs step on the thread that received the request instead of
    /// waking the stepping threads (cheaper for small sessions).
    #[arg(long, default_value_t = DEFAULT_PARALLEL_MIN_ENVS)]
    pub parallel_min_envs: usize,
    /// Zenoh network.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

impl ServeArgs {
    /// The validated worker settings.
    pub fn settings(&self) -> Result<Settings, KeyError> {
        let id = self.id.clone().unwrap_or_else(settings::default_worker_id);
        let mut settings = Settings::new(&self.namespace, &id)?;
        settings.threads = self.threads.map_or(settings.threads, usize::from);
        settings.capacity = self
            .capacity
            .unwrap_or_else(|| settings::default_capacity(settings.threads));
        settings.max_slots_per_learner = self.max_slots_per_learner.unwrap_or(u32::MAX);
        settings.parallel_min_envs = self.parallel_min_envs;
        Ok(settings)
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser)]
    struct Daemon {
        #[command(flatten)]
        serve: ServeArgs,
    }

    #[test]
    fn the_flags_make_validated_settings() {
        let args = Daemon::try_parse_from(["w", "--namespace", "ns", "--threads", "3"]).unwrap();
        let settings = args.serve.settings().unwrap();
        assert_eq!((settings.namespace.as_str(), settings.threads), ("ns", 3));
        assert_eq!(settings.capacity, 3 * settings::SLOTS_PER_CORE);
        let args = Daemon::try_parse_from(["w", "--namespace", "a/b"]).unwrap();
        assert!(args.serve.settings().unwrap_err().to_string().contains("a/b"));
    }

    #[test]
    fn numbers_out_of_range_are_refused_naming_the_flag() {
        for flags in [["--threads", "0"], ["--capacity", "0"], ["--threads", "-2"]] {
            let err = Daemon::try_parse_from(["w", flags[0], flags[1]]).err().unwrap();
            assert!(err.to_string().contains(flags[0]), "{err}");
        }
    }
}
