//! The command line every worker binary shares: the daemon's flags ([`ServeArgs`], turned into
//! validated [`Settings`]) and the load generator ([`LoadgenArgs`]). A binary for one
//! environment flattens these into its own `clap` parser and adds its own flags and tools
//! (`lookout-worker` adds `--game-log-dir`, `bench` and `baselines`).

use clap::Args;
use lookout_node::{ZenohArgs, ZenohConfigError};
use lookout_proto::{keyexpr, KeyError};

use crate::client::loadgen::{self, LoadgenOptions};
use crate::client::{Client, ClientError};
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

/// A tool failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ToolError {
    /// Talking to the workers failed.
    #[error(transparent)]
    Client(#[from] ClientError),
    /// The Zenoh flags do not make a configuration.
    #[error(transparent)]
    Zenoh(#[from] ZenohConfigError),
    /// The report could not be written as JSON.
    #[error("cannot write the report as JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// `loadgen`: steps envs on the workers of a namespace and reports speed and latency.
#[derive(Args, Debug, Clone)]
pub struct LoadgenArgs {
    /// Envs in total.
    #[arg(long, default_value_t = 64, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..))]
    pub envs: u32,
    /// Workers to split them over.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = clap::value_parser!(u16).range(1..))]
    pub workers: u16,
    /// Measurement time, seconds (more than 0, at most a day).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = seconds)]
    pub seconds: f64,
    /// Preset of every session.
    #[arg(long, default_value = "pattern_base")]
    pub env: String,
    /// Profile of every session.
    #[arg(long, default_value = "thesis")]
    pub profile: String,
    /// Namespace of the workers.
    #[arg(long, default_value = keyexpr::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Learner id [default: loadgen-PID].
    #[arg(long)]
    pub learner_id: Option<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Zenoh network.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// A duration flag in seconds: finite, above 0, at most a day.
pub fn seconds(text: &str) -> Result<f64, String> {
    let value: f64 = text.parse().map_err(|err| format!("{text:?} is not a number: {err}"))?;
    if value.is_finite() && value > 0.0 && value <= 86_400.0 {
        Ok(value)
    } else {
        Err(format!("{text} seconds is out of range: give more than 0 and at most 86400"))
    }
}

impl LoadgenArgs {
    /// Generates the load and prints the report.
    pub fn run(&self) -> Result<(), ToolError> {
        let learner = self
            .learner_id
            .clone()
            .unwrap_or_else(|| format!("loadgen-{}", std::process::id()));
        let client = Client::connect(zenoh::Config::try_from(&self.zenoh)?, &self.namespace, &learner)?;
        let report = loadgen::run(
            &client,
            &LoadgenOptions {
                envs: self.envs as usize,
                workers: usize::from(self.workers),
                seconds: self.seconds,
                preset: self.env.clone(),
                profile: self.profile.clone(),
            },
        )?;
        if self.json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            println!(
                ">> [loadgen] {} envs of {} on {} worker(s): {:.0} vector steps/s, {:.0} env steps/s, \
                 round trip p50 {:.0} us p99 {:.0} us, worker step {:.1} us",
                report.envs,
                report.preset,
                report.workers.len(),
                report.vector_steps_per_s,
                report.env_steps_per_s,
                report.rtt_p50_us,
                report.rtt_p99_us,
                report.mean_step_time_us
            );
        }
        Ok(())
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
        assert!(seconds("0").is_err() && seconds("inf").is_err() && seconds("1e10").is_err());
        assert_eq!(seconds("2.5"), Ok(2.5));
    }
}
