//! The soccer tools of `lookout-worker`: `bench` and `baselines`, each printing a human line
//! (prefixed `>> [tool]`) or JSON to stdout. (`loadgen` is `lookout_client`'s.)

use std::path::PathBuf;

use lookout_sim::{BaselineKind, ConfigError, Profile, SimError};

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
    /// Profile of the preset: `thesis` (alias `default`), `game` or `reference`.
    #[arg(long, default_value = "thesis")]
    pub profile: String,
    /// Envs stepped together.
    #[arg(long, default_value_t = 64, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..))]
    pub envs: u32,
    /// Measurement time, seconds.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = lookout_node::seconds)]
    pub seconds: f64,
    /// Worker threads [default: all cores].
    #[arg(long, allow_negative_numbers = true, value_parser = clap::value_parser!(u16).range(1..))]
    pub threads: Option<u16>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

impl BenchArgs {
    /// Runs the benchmark and prints its report.
    pub fn run(&self) -> Result<(), ToolError> {
        let report = crate::bench(&crate::BenchOptions {
            preset: self.env.clone(),
            profile: self.profile.parse()?,
            envs: self.envs as usize,
            seconds: self.seconds,
            threads: self.threads.map_or_else(lookout_worker::cores, usize::from),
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
    /// Profile of the preset: `thesis` (alias `default`), `game` or `reference`.
    #[arg(long, default_value = "thesis")]
    pub profile: String,
    /// Games per baseline.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true, value_parser = clap::value_parser!(u32).range(1..))]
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
            crate::evaluate_all_baselines(&self.env, profile, &BaselineKind::ALL, self.seed, self.episodes)?;
        if self.json {
            println!("{}", serde_json::to_string_pretty(&results)?);
        } else {
            print!("{}", crate::baseline_table(&results));
        }
        if let Some(path) = &self.png {
            crate::render_frame(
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
