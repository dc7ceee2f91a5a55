//! The command line of `lookout-deploy` (clap), so the binary stays a few lines.
//!
//! - `lookout-deploy eval --model policy.onnx [--episodes N] [--seed S] [--sampled
//!   [--action-seed A]] [--json] [--on-workers [--namespace NS] [Zenoh flags]]`
//! - `lookout-deploy serve --model policy.onnx [--namespace NS] [--robot-id R] [--rate-hz 10]
//!   [--stale-after-s 0.5] [--on-update] [--sampled [--action-seed A]] [Zenoh flags]`
//! - `lookout-deploy ros2 --model policy.onnx --profile bitbots|ros2-control [--rmw dds|zenoh]
//!   [--sampled [--action-seed A]] [Zenoh flags] [--ros-args ...]` ([`Ros2Args`]; the ROS
//!   arguments are split off before clap sees the line, [`crate::ros2::ros_args`])
//!
//! Both run the model in the preset and profile it records unless `--env` / `--profile` say
//! otherwise; a model that does not fit is refused with the differences. Both play the
//! policy's mean unless `--sampled` ([`ActionArgs`], the same flags for both) asks for the
//! actions sampled from its Gaussian.
//!
//! Every number is checked when the command line is parsed: out of range, clap refuses it
//! naming the flag and the range ([`rate_hz`], [`stale_after_s`], [`MAX_EVAL_EPISODES`];
//! `--seed` and `--action-seed` take any `u64`, `--lease-ms` the range of
//! [`lookout_node::LEASE_MS_RANGE`]).

use std::ops::RangeInclusive;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, Subcommand};
use lookout_node::{LogArgs, ZenohArgs};
use lookout_proto::keyexpr::DEFAULT_NAMESPACE;
use lookout_sim::Profile;

use crate::error::DeployError;
use crate::eval::ActionMode;
use crate::metadata::ModelSpec;
use crate::node::{NodeSettings, RATE_HZ_RANGE};
use crate::policy::SharedPolicy;
use crate::ros2::interface::Ros2Profile;
use crate::ros2::launch::{Launch, Rmw};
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
    /// Run the head-behaviour node as a ROS 2 node (DDS, or rmw_zenoh's key space).
    #[command(after_help = ROS2_AFTER_HELP)]
    Ros2(Ros2Args),
}

/// What `ros2 --help` adds after the flags.
const ROS2_AFTER_HELP: &str = "ROS arguments follow --ros-args (up to --): -r from:=to (topics, __ns, __node), \
-p name:=value, --params-file FILE (ROS 2 YAML). ROS_DOMAIN_ID selects the domain. \
Topics, parameters and frames: docs/ros2.md.";

/// `lookout-deploy ros2`.
#[derive(clap::Args, Debug, Clone)]
pub struct Ros2Args {
    /// The ONNX policy written by `lookout export`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// Which robot stack: the Bit-Bots' topics, or a ros2_control robot's.
    #[arg(long, value_enum)]
    pub profile: Ros2Profile,
    /// The middleware.
    #[arg(long, value_enum, default_value = "dds")]
    pub rmw: Rmw,
    /// Simulation preset [default: the model's].
    #[arg(long, value_name = "PRESET")]
    pub env: Option<String>,
    /// Simulation profile (`thesis`, `game`, `reference`) [default: the model's].
    #[arg(long, value_name = "PROFILE")]
    pub sim_profile: Option<Profile>,
    /// The TOML/YAML overrides the training run used.
    #[arg(long, value_name = "FILE")]
    pub env_overrides: Option<PathBuf>,
    /// The policy's mean or, as deployed, its sampled actions.
    #[command(flatten)]
    pub actions: ActionArgs,
    /// With `--rmw zenoh`: where and how to join the robot's Zenoh (rmw_zenoh's router is
    /// usually `--connect tcp/127.0.0.1:7447`).
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

impl Ros2Args {
    /// The node's launch settings (the Zenoh flags as a Zenoh configuration).
    pub fn launch(&self) -> Result<Launch, DeployError> {
        Ok(Launch {
            profile: self.profile,
            rmw: self.rmw,
            zenoh: zenoh::Config::try_from(&self.zenoh).map_err(|e| DeployError::Settings(e.to_string()))?,
            actions: self.actions.mode(),
        })
    }

    /// The model's arguments, as `eval` and `serve` take them.
    pub fn model_args(&self) -> ModelArgs {
        ModelArgs {
            model: self.model.clone(),
            env: self.env.clone(),
            profile: self.sim_profile,
            env_overrides: self.env_overrides.clone(),
        }
    }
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
    /// Number of games (game j is episode 0 of env j, as `lookout eval` and the baselines),
    /// 1 to 10000.
    #[arg(long, default_value_t = 10, allow_negative_numbers = true,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_EVAL_EPISODES)))]
    pub episodes: u32,
    /// Run seed of the games (any `u64`: the seed is hashed, no range is special).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub seed: u64,
    /// The policy's mean or sampled actions.
    #[command(flatten)]
    pub actions: ActionArgs,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write game 0, step by step, to FILE as JSON lines: what a robot's stack would
    /// publish and the goal the policy picks (the ROS 2 parity test replays it).
    #[arg(long, value_name = "FILE", conflicts_with = "on_workers")]
    pub trace: Option<PathBuf>,
    /// Play the games on a worker of `--namespace` instead of the simulation built into this
    /// binary: any env a worker serves (the model is checked against the worker's spec), its
    /// results named as the worker names its metrics.
    #[arg(long)]
    pub on_workers: bool,
    /// With `--on-workers`: the workers' key namespace, `lookout/<ns>/...`.
    #[arg(long, default_value = DEFAULT_NAMESPACE, requires = "on_workers")]
    pub namespace: String,
    /// With `--on-workers`: how to reach them.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// `--sampled [--action-seed A]`, of `eval` and `serve`.
#[derive(clap::Args, Debug, Clone, Copy, PartialEq, Eq)]
pub struct ActionArgs {
    /// Sample each action from the policy's Gaussian, clip(mean + std * N(0, 1)), as
    /// `predict(obs, deterministic=False)` does, instead of playing its mean (models that
    /// record an action std: PPO, A2C, TRPO without gSDE).
    #[arg(long)]
    pub sampled: bool,
    /// Seed of the sampled actions' noise (any `u64`; in `eval` game j draws from the stream
    /// of (action seed, j), `serve` from that of game 0).
    #[arg(
        long,
        default_value_t = 0,
        allow_negative_numbers = true,
        requires = "sampled"
    )]
    pub action_seed: u64,
}

impl ActionArgs {
    /// How the actions are picked: the mean, or samples seeded `--action-seed`.
    pub fn mode(self) -> ActionMode {
        if self.sampled {
            ActionMode::Sampled {
                seed: self.action_seed,
            }
        } else {
            ActionMode::Mean
        }
    }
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
    /// Policy ticks per second, 0.01 to 1000.
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true, value_parser = rate_hz)]
    pub rate_hz: f64,
    /// Run the policy on each robot-state update instead of on the ticks.
    #[arg(long)]
    pub on_update: bool,
    /// Hold the head when no valid robot state arrived for this long, seconds (more than 0,
    /// at most 86400).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = stale_after_s)]
    pub stale_after_s: f64,
    /// The policy's mean or, as deployed, its sampled actions.
    #[command(flatten)]
    pub actions: ActionArgs,
    /// Where and how to join the Zenoh network.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
}

/// The most games `eval --episodes` plays (each keeps its coverage counts, a few kB, until
/// the summary).
pub const MAX_EVAL_EPISODES: u32 = 10_000;

/// The staleness limits `serve --stale-after-s` accepts, seconds (0 excluded: it would hold
/// the head on every tick).
pub const STALE_AFTER_S_RANGE: RangeInclusive<f64> = 0.0..=86_400.0;

/// A finite number in `range` (its start excluded when `open_start`), or a message giving the
/// range; clap prefixes it with the flag and the value.
fn number_in(text: &str, range: &RangeInclusive<f64>, open_start: bool, unit: &str) -> Result<f64, String> {
    let value: f64 = text
        .trim()
        .parse()
        .map_err(|err| format!("{text:?} is not a number: {err}"))?;
    let above_start = if open_start {
        value > *range.start()
    } else {
        value >= *range.start()
    };
    if value.is_finite() && above_start && value <= *range.end() {
        Ok(value)
    } else {
        let start = if open_start { "more than" } else { "at least" };
        Err(format!(
            "{text} {unit} is out of range: give {start} {} and at most {}",
            range.start(),
            range.end()
        ))
    }
}

/// Parses `--rate-hz`: a number of ticks per second within [`RATE_HZ_RANGE`].
pub fn rate_hz(text: &str) -> Result<f64, String> {
    number_in(text, &RATE_HZ_RANGE, false, "Hz")
}

/// Parses `--stale-after-s`: seconds within [`STALE_AFTER_S_RANGE`], 0 excluded.
pub fn stale_after_s(text: &str) -> Result<f64, String> {
    number_in(text, &STALE_AFTER_S_RANGE, true, "seconds")
}

impl ServeArgs {
    /// The validated node settings and staleness limit.
    pub fn settings(&self) -> Result<(NodeSettings, Duration), DeployError> {
        let bad = |e: lookout_proto::KeyError| DeployError::Settings(e.to_string());
        let mut settings = NodeSettings::new(&self.namespace, &self.robot_id).map_err(bad)?;
        // The parsers check both when the flags come from a command line; these are for
        // `ServeArgs` built in code.
        settings.rate_hz = rate_hz(&self.rate_hz.to_string())
            .map_err(|e| DeployError::Settings(format!("--rate-hz: {e}")))?;
        settings.on_update = self.on_update;
        let stale = stale_after_s(&self.stale_after_s.to_string())
            .map_err(|e| DeployError::Settings(format!("--stale-after-s: {e}")))?;
        Ok((settings, Duration::from_secs_f64(stale)))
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
        assert_eq!(eval.actions.mode(), ActionMode::Mean);
        assert_eq!(serve.actions.mode(), ActionMode::Mean);
        let quiet = Args::try_parse_from(["lookout-deploy", "--log-level", "debug", "eval", "--model", "p"]);
        assert_eq!(quiet.unwrap().log.directives(), "warn,lookout=debug");
    }

    #[test]
    fn bad_settings_are_named() {
        let args =
            Args::try_parse_from(["lookout-deploy", "serve", "--model", "p", "--robot-id", "a/b"]).unwrap();
        let Command::Serve(serve) = args.command else {
            panic!("serve")
        };
        assert!(serve.settings().unwrap_err().to_string().contains("a/b"));
        let mut serve = serve.clone();
        serve.robot_id = "0".into();
        serve.rate_hz = 1e10;
        assert!(serve.settings().unwrap_err().to_string().contains("--rate-hz"));
        serve.rate_hz = 10.0;
        serve.stale_after_s = -1.0;
        assert!(serve
            .settings()
            .unwrap_err()
            .to_string()
            .contains("--stale-after-s"));
    }

    /// The error clap gives for `flag value` after `subcommand --model p`.
    fn refusal(subcommand: &str, flag: &str, value: &str) -> String {
        let parsed = Args::try_parse_from(["lookout-deploy", subcommand, "--model", "p", flag, value]);
        match parsed {
            Ok(args) => panic!("{flag} {value} was accepted: {args:?}"),
            Err(err) => err.to_string(),
        }
    }

    #[test]
    fn numbers_out_of_range_are_refused_naming_the_flag_and_the_range() {
        for (subcommand, flag, value, range) in [
            ("serve", "--rate-hz", "1e10", "at least 0.01 and at most 1000"),
            ("serve", "--rate-hz", "0", "at least 0.01 and at most 1000"),
            ("serve", "--rate-hz", "-5", "at least 0.01 and at most 1000"),
            ("serve", "--rate-hz", "NaN", "at least 0.01 and at most 1000"),
            ("serve", "--rate-hz", "inf", "at least 0.01 and at most 1000"),
            ("serve", "--rate-hz", "fast", "not a number"),
            ("serve", "--stale-after-s", "0", "more than 0 and at most 86400"),
            (
                "serve",
                "--stale-after-s",
                "-0.5",
                "more than 0 and at most 86400",
            ),
            (
                "serve",
                "--stale-after-s",
                "1e300",
                "more than 0 and at most 86400",
            ),
            ("serve", "--stale-after-s", "nan", "more than 0 and at most 86400"),
            ("serve", "--lease-ms", "0", "100..=3600000"),
            ("serve", "--lease-ms", "99999999999", "100..=3600000"),
            ("serve", "--lease-ms", "-1", ""),
            ("eval", "--episodes", "0", "1..=10000"),
            ("eval", "--episodes", "10001", "1..=10000"),
            ("eval", "--episodes", "-3", ""),
            ("eval", "--seed", "-1", ""),
            ("eval", "--seed", "18446744073709551616", ""),
            ("eval", "--action-seed", "-1", ""),
            ("serve", "--action-seed", "-1", ""),
        ] {
            let err = refusal(subcommand, flag, value);
            assert!(err.contains(flag) && err.contains(range), "{flag} {value}: {err}");
        }
    }

    #[test]
    fn numbers_in_range_are_taken() {
        assert_eq!(rate_hz("0.01"), Ok(0.01));
        assert_eq!(rate_hz("1000"), Ok(1000.0));
        assert_eq!(rate_hz(" 20 "), Ok(20.0));
        assert_eq!(stale_after_s("86400"), Ok(86_400.0));
        assert_eq!(stale_after_s("0.001"), Ok(0.001));
        let args = Args::try_parse_from([
            "lookout-deploy",
            "serve",
            "--model",
            "p",
            "--rate-hz",
            "1000",
            "--stale-after-s",
            "2",
            "--lease-ms",
            "100",
        ])
        .unwrap();
        let Command::Serve(serve) = args.command else {
            panic!("serve")
        };
        assert_eq!(
            (serve.rate_hz, serve.stale_after_s, serve.zenoh.lease_ms),
            (1000.0, 2.0, 100)
        );
        let (settings, stale) = serve.settings().unwrap();
        assert_eq!((settings.rate_hz, stale), (1000.0, Duration::from_secs(2)));
        let args = Args::try_parse_from([
            "lookout-deploy",
            "eval",
            "--model",
            "p",
            "--episodes",
            "10000",
            "--seed",
            "18446744073709551615",
        ])
        .unwrap();
        let Command::Eval(eval) = args.command else {
            panic!("eval")
        };
        assert_eq!((eval.episodes, eval.seed), (MAX_EVAL_EPISODES, u64::MAX));
    }

    #[test]
    fn ros2_takes_both_profiles_and_both_middlewares() {
        let parse = |extra: &[&str]| {
            let args = Args::try_parse_from(["lookout-deploy", "ros2", "--model", "p"].iter().chain(extra))?;
            match args.command {
                Command::Ros2(ros2) => Ok::<_, clap::Error>(ros2),
                other => panic!("{other:?}"),
            }
        };
        let ros2 = parse(&["--profile", "ros2-control", "--sim-profile", "game"]).unwrap();
        assert_eq!((ros2.profile, ros2.rmw, ros2.sim_profile), (Ros2Profile::Ros2Control, Rmw::Dds, Some(Profile::Game)));
        let ros2 = parse(&["--profile", "bitbots", "--rmw", "zenoh", "--connect", "tcp/127.0.0.1:7447"]).unwrap();
        assert_eq!((ros2.profile, ros2.rmw, ros2.zenoh.connect.len()), (Ros2Profile::Bitbots, Rmw::Zenoh, 1));
        assert_eq!(ros2.model_args().profile, None);
        assert!(parse(&[]).is_err(), "--profile is required");
        assert!(parse(&["--profile", "nao"]).unwrap_err().to_string().contains("ros2-control"));
        let help = parse(&["--help"]).unwrap_err().to_string();
        for word in ["bitbots", "ros2-control", "--rmw", "zenoh", "--ros-args"] {
            assert!(help.contains(word), "{word} missing from:\n{help}");
        }
    }

    #[test]
    fn sampled_actions_take_an_action_seed_and_the_seed_needs_sampled() {
        for subcommand in ["eval", "serve", "ros2"] {
            let parse = |extra: &[&str]| {
                let profile: &[&str] = if subcommand == "ros2" { &["--profile", "bitbots"] } else { &[] };
                Args::try_parse_from(["lookout-deploy", subcommand, "--model", "p"].iter().chain(profile).chain(extra)).map(
                    |args| match args.command {
                        Command::Eval(eval) => eval.actions.mode(),
                        Command::Serve(serve) => serve.actions.mode(),
                        Command::Ros2(ros2) => ros2.actions.mode(),
                    },
                )
            };
            assert_eq!(parse(&[]).unwrap(), ActionMode::Mean, "{subcommand}");
            assert_eq!(
                parse(&["--sampled"]).unwrap(),
                ActionMode::Sampled { seed: 0 },
                "{subcommand}"
            );
            assert_eq!(
                parse(&["--sampled", "--action-seed", "18446744073709551615"]).unwrap(),
                ActionMode::Sampled { seed: u64::MAX },
                "{subcommand}"
            );
            assert_eq!(
                parse(&["--action-seed", "7", "--sampled"]).unwrap(),
                ActionMode::Sampled { seed: 7 },
                "{subcommand}"
            );
            let err = parse(&["--action-seed", "3"]).unwrap_err();
            assert_eq!(
                err.kind(),
                clap::error::ErrorKind::MissingRequiredArgument,
                "{subcommand}"
            );
            let err = err.to_string();
            assert!(
                err.contains("--sampled") && err.contains("--action-seed"),
                "{subcommand}: {err}"
            );
            for bad in ["-1", "18446744073709551616", "seven"] {
                let err = parse(&["--sampled", "--action-seed", bad])
                    .unwrap_err()
                    .to_string();
                assert!(err.contains("--action-seed"), "{subcommand} {bad}: {err}");
            }
        }
    }
}
