//! The command line of `lookout-deploy` (clap), so the binary stays a few lines.
//!
//! - `lookout-deploy eval --model policy.onnx [--episodes N] [--seed S] [--json]`
//! - `lookout-deploy serve --model policy.onnx [--namespace NS] [--robot-id R] [--rate-hz 10]
//!   [--stale-after-s 0.5] [--on-update] [Zenoh flags]`
//!
//! Both run the model in the preset and profile it records unless `--env` / `--profile` say
//! otherwise; a model that does not fit is refused with the differences.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, Subcommand};
use lookout_proto::keyexpr::DEFAULT_NAMESPACE;
use lookout_node::{LogArgs, ZenohArgs};
use lookout_sim::Profile;

use crate::error::DeployError;
use crate::metadata::ModelSpec;
use crate::node::NodeSettings;
use crate::policy::SharedPolicy;
use crate::spec::EnvSpecLike;

/// `lookout-deploy`: runs exported lookout policies in Rust.
#[derive(Parser, Debug)]
#[command(name = "lookout-deploy", version, about)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Logging.
    #[command(flatten)]
    pub log: LogArgs,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Evaluate the policy on seeded games of the simulation.
    Eval(EvalArgs),
    /// Run the head-behaviour node over Zenoh.
    Serve(ServeArgs),
}

/// Which model, in which simulation configuration.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct ModelArgs {
    /// The ONNX policy written by `lookout export`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// Simulation preset [default: the model's].
    #[arg(long, value_name = "PRESET")]
    pub env: Option<String>,
    /// Simulation profile, `thesis` (alias `default`), `game` or `reference` [default: the model's].
    #[arg(long)]
    pub profile: Option<Profile>,
    /// The TOML/YAML overrides the training run used (`lookout train --env-overrides`).
    #[arg(long, value_name = "FILE")]
    pub env_overrides: Option<PathBuf>,
}

impl ModelArgs {
    /// The simulation spec and the model, checked against it.
    pub fn load(&self) -> Result<(SharedPolicy, EnvSpecLike), DeployError> {
        let recorded = ModelSpec::read(&self.model)?;
        let preset = self.env.as_deref().unwrap_or(&recorded.preset);
        let profile = match self.profile {
            Some(profile) => profile,
            None => recorded.profile.parse()?,
        };
        let spec = EnvSpecLike::with_overrides(preset, profile, self.env_overrides.as_deref())?;
        Ok((SharedPolicy::load(&self.model, &spec)?, spec))
    }
}

/// `lookout-deploy eval`.
#[derive(clap::Args, Debug, Clone, PartialEq)]
pub struct EvalArgs {
    /// The model and its simulation.
    #[command(flatten)]
    pub model: ModelArgs,
    /// Number of games (game j is episode 0 of env j, as `lookout eval` and the baselines).
    #[arg(long, default_value_t = 10)]
    pub episodes: u32,
    /// Run seed of the games.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `lookout-deploy serve`.
#[derive(clap::Args, Debug, Clone)]
pub struct ServeArgs {
    /// The model and its simulation configuration (the robot's camera and joints).
    #[command(flatten)]
    pub model: ModelArgs,
    /// Key namespace, `lookout/<ns>/...`.
    #[arg(long, default_value = DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// The robot's id in the keys, `lookout/<ns>/robot/<rid>/...`.
    #[arg(long, default_value = "0")]
    pub robot_id: String,
    /// Policy ticks per second.
    #[arg(long, default_value_t = 10.0)]
    pub rate_hz: f64,
    /// Run the policy on each robot-state update instead of on the ticks.
    #[arg(long)]
    pub on_update: bool,
    /// Hold the head when no valid robot state arrived for this long, seconds.
    #[arg(long, default_value_t = 0.5)]
    pub stale_after_s: f64,
    /// Where and how to join the Zenoh network.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

impl ServeArgs {
    /// The validated node settings and staleness limit.
    pub fn settings(&self) -> Result<(NodeSettings, Duration), DeployError> {
        let bad = |e: lookout_proto::KeyError| DeployError::Settings(e.to_string());
        let mut settings = NodeSettings::new(&self.namespace, &self.robot_id).map_err(bad)?;
        settings.rate_hz = self.rate_hz;
        settings.on_update = self.on_update;
        let stale = Duration::try_from_secs_f64(self.stale_after_s).map_err(|_| {
            DeployError::Settings(format!(
                "--stale-after-s must be >= 0, got {}",
                self.stale_after_s
            ))
        })?;
        Ok((settings, stale))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_parse() {
        let args = Args::try_parse_from([
            "lookout-deploy",
            "serve",
            "--model",
            "p.onnx",
            "--rate-hz",
            "20",
            "--connect",
            "tcp/127.0.0.1:7447",
        ])
        .unwrap();
        let Command::Serve(serve) = args.command else {
            panic!("serve")
        };
        let (settings, stale) = serve.settings().unwrap();
        assert_eq!(
            (settings.rate_hz, settings.robot_id.as_str(), stale),
            (20.0, "0", Duration::from_millis(500))
        );
        assert_eq!(serve.zenoh.connect, ["tcp/127.0.0.1:7447"]);
        let eval = Args::try_parse_from([
            "lookout-deploy",
            "eval",
            "--model",
            "p.onnx",
            "--profile",
            "reference",
        ]);
        let Command::Eval(eval) = eval.unwrap().command else {
            panic!("eval")
        };
        assert_eq!(
            (eval.episodes, eval.seed, eval.model.profile),
            (10, 0, Some(Profile::Reference))
        );
        let quiet = Args::try_parse_from(["lookout-deploy", "--log-level", "debug", "eval", "--model", "p"]);
        assert_eq!(
            quiet.unwrap().log.directives(),
            "warn,lookout=debug"
        );
    }

    #[test]
    fn bad_settings_are_named() {
        let args =
            Args::try_parse_from(["lookout-deploy", "serve", "--model", "p", "--robot-id", "a/b"]).unwrap();
        let Command::Serve(serve) = args.command else {
            panic!("serve")
        };
        assert!(serve.settings().unwrap_err().to_string().contains("a/b"));
    }
}
