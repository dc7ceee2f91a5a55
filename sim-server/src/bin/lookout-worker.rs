//! `lookout-worker`: the lookout simulation worker (benchmark and baseline tools).

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};
use lookout_sim::baselines::BaselineKind;
use lookout_sim::config::Profile;
use lookout_sim::{baseline_report, bench};

#[derive(Parser)]
#[command(name = "lookout-worker", version, about = "lookout simulation worker")]
struct Args {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulation throughput: env-steps/s in total and per core.
    Bench {
        #[arg(long, default_value = "pattern_base")]
        env: String,
        #[arg(long, default_value_t = Profile::Default.name().to_string())]
        profile: String,
        #[arg(long, default_value_t = 64)]
        envs: usize,
        #[arg(long, default_value_t = 5.0)]
        seconds: f64,
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        json: bool,
    },
    /// The baselines (entropy, static pattern, random) on seeded games.
    Baselines {
        #[arg(long, default_value = "position_base")]
        env: String,
        #[arg(long, default_value_t = Profile::Default.name().to_string())]
        profile: String,
        #[arg(long, default_value_t = 10)]
        episodes: u32,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        json: bool,
        /// Also render the static pattern baseline at step 300 of game 0 to this PNG.
        #[arg(long)]
        png: Option<PathBuf>,
    },
}

fn main() -> Result<()> {
    match Args::parse().command {
        Command::Bench {
            env,
            profile,
            envs,
            seconds,
            threads,
            json,
        } => {
            let threads =
                threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let report = bench::run(&bench::BenchOptions {
                preset: env,
                profile: profile.parse()?,
                envs,
                seconds,
                threads,
            })?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            } else {
                println!(
                    "{} ({}): {:.0} env-steps/s, {:.0} per core ({} envs, {} threads, {:.1} s)",
                    report.preset,
                    report.profile,
                    report.env_steps_per_s,
                    report.env_steps_per_s_per_core,
                    report.envs,
                    report.threads,
                    report.seconds
                );
            }
        }
        Command::Baselines {
            env,
            profile,
            episodes,
            seed,
            json,
            png,
        } => {
            let profile: Profile = profile.parse()?;
            let results = baseline_report::evaluate_all(&env, profile, &BaselineKind::ALL, seed, episodes)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&results)?);
            } else {
                print!("{}", baseline_report::table(&results));
            }
            if let Some(path) = png {
                baseline_report::render_frame(&env, profile, BaselineKind::StaticPattern, seed, 300, &path)?;
                eprintln!(">> [baselines] wrote {}", path.display());
            }
        }
    }
    Ok(())
}
