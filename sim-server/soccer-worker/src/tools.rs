//! The tool subcommands of `lookout-worker`: `bench`, `baselines` and `loadgen`, each printing
//! a human line (prefixed `>> [tool]`) or JSON to stdout.

use std::path::PathBuf;

use lookout_proto::keyexpr;

use super::zenoh_args::{ZenohArgs, ZenohConfigError};
use crate::baselines::BaselineKind;
use crate::client::loadgen::{self, LoadgenOptions};
use crate::client::{Client, ClientError};
use crate::config::{ConfigError, Profile};
use crate::error::SimError;
use crate::{baseline_report, bench};

/// A tool failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ToolError {
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A configuration value is wrong.
    #[error(transparent)]
    Config(#[from] ConfigError),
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

/// `bench`: simulation throughput.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Preset to step.
    #[arg(long, default_value = "pattern_base")]
    pub env: String,
    /// Profile of the preset.
    #[arg(long, default_value = "default")]
    pub profile: String,
    /// Envs stepped together.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Measurement time, seconds.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl BenchArgs {
    /// Runs the benchmark and prints its report.
    pub fn run(&self) -> Result<(), ToolError> {
        let report = bench::run(&bench::BenchOptions {
            preset: self.env.clone(),
            profile: self.profile.parse()?,
            envs: self.envs,
            seconds: self.seconds,
            threads: self.threads.unwrap_or_else(crate::worker::cores),
        })?;
        if self.json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            println!(
                ">> [bench] {} ({}): {:.0} env-steps/s, {:.0} per core ({} envs, {} threads, {:.1} s)",
                report.preset,
                report.profile,
                report.env_steps_per_s,
                report.env_steps_per_s_per_core,
                report.envs,
                report.threads,
                report.seconds
            );
        }
        Ok(())
    }
}

/// `baselines`: the baselines on seeded games.
#[derive(clap::Args, Debug, Clone)]
pub struct BaselinesArgs {
    /// Preset to evaluate.
    #[arg(long, default_value = "position_base")]
    pub env: String,
    /// Profile of the preset.
    #[arg(long, default_value = "default")]
    pub profile: String,
    /// Games per baseline.
    #[arg(long, default_value_t = 10)]
    pub episodes: u32,
    /// Seed of the games.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Also render the static pattern baseline at step 300 of game 0 to this PNG.
    #[arg(long)]
    pub png: Option<PathBuf>,
}

impl BaselinesArgs {
    /// Evaluates the baselines and prints the table.
    pub fn run(&self) -> Result<(), ToolError> {
        let profile: Profile = self.profile.parse()?;
        let results =
            baseline_report::evaluate_all(&self.env, profile, &BaselineKind::ALL, self.seed, self.episodes)?;
        if self.json {
            println!("{}", serde_json::to_string_pretty(&results)?);
        } else {
            print!("{}", baseline_report::table(&results));
        }
        if let Some(path) = &self.png {
            baseline_report::render_frame(
                &self.env,
                profile,
                BaselineKind::StaticPattern,
                self.seed,
                300,
                path,
            )?;
            eprintln!(">> [baselines] wrote {}", path.display());
        }
        Ok(())
    }
}

/// `loadgen`: steps envs on the workers of a namespace and reports speed and latency.
#[derive(clap::Args, Debug, Clone)]
pub struct LoadgenArgs {
    /// Envs in total.
    #[arg(long, default_value_t = 64)]
    pub envs: usize,
    /// Workers to split them over.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..))]
    pub workers: u16,
    /// Measurement time, seconds.
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Preset of every session.
    #[arg(long, default_value = "pattern_base")]
    pub env: String,
    /// Profile of every session.
    #[arg(long, default_value = "default")]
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
                envs: self.envs.max(1),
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
