//! The load generator's command line, [`LoadgenArgs`]: a worker binary flattens it into its
//! own `clap` parser as its `loadgen` tool (`lookout-worker loadgen`).

use clap::Args;
use lookout_node::{ZenohArgs, ZenohConfigError};
use lookout_proto::keyexpr;

use crate::loadgen::{self, LoadgenOptions};
use crate::{Client, ClientError};

/// `loadgen` failed.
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
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = lookout_node::seconds)]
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
