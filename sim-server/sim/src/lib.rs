//! The lookout soccer-world simulation: a faithful re-implementation of the thesis'
//! lightweight 2-D RoboCup simulation in which a humanoid's head policy learns where to look.
//! A library without networking: `lookout-worker` serves it over Zenoh (the worker's adapter
//! is `lookout-soccer-worker`'s `SoccerServer`), `lookout-deploy` runs policies on it.
//!
//! Four robots and a ball move on a 9 m x 6 m field, driven by procedural generators or by
//! replayed Webots game logs. Robot 0 carries a Wolfgang-OP camera on a pan/tilt neck; the
//! policy moves the neck to keep a world model of the ball and the other robots confident.
//! Everything the learner sees (observation layout and normalisation, action mapping, reward)
//! is defined here, once.
//!
//! # What a user needs
//! - [`SoccerEnv`], [`VecEnv`]: one environment; N of them on all cores with auto-reset.
//! - [`config`], the one public module (the namespace of the sub-configurations,
//!   `config::RewardConfig` and the rest): every parameter with unit and default;
//!   [`EnvConfig::preset`], [`Profile`]s, TOML/YAML overrides ([`ConfigFile`]).
//! - [`BaselineKind`] and [`evaluate_games`]: entropy sampling, the static scan, random,
//!   track-search.
//! - [`HeadBridge`]: the same observation and action mapping outside an env, from
//!   [`RobotSnapshot`]s (the deployed head-behaviour node).
//! - [`Renderer`] and the [`Scene`] it paints ([`RobotMark`], [`BallMark`], [`EstimateMark`],
//!   [`ViewHistory`]): top-down pictures.
//! - [`EvaluationSummary`], [`EpisodeSummary`], [`CoverageCounts`]: the metrics, defined once.
//!
//! # Inside (private modules)
//! `field`, `rng` (frame convention, deterministic streams per (seed, env, episode)),
//! `motion` (generators, game scenes, game-log player), `camera` (kinematic chain, projection,
//! visibility, footprint, look-at), `detection` (the `game` profile's detection model), `dynamics` (its time-optimal neck and pose timing), `world_model`, `action`, `observation`, `maps`, `reward`, `metrics`,
//! `coverage` (the pieces of one step), `wave` (sines of the step index, tabulated), `env`, `vec_env`, `head`, `baselines`, and `evaluate`
//! (aggregates over games).
//!
//! # Example
//! ```
//! use std::sync::Arc;
//! use lookout_sim::{EnvConfig, Profile, VecEnv};
//!
//! let cfg = Arc::new(EnvConfig::preset("pattern_base", Profile::Thesis)?);
//! let mut envs = VecEnv::new(cfg, 0, &[0, 1])?;
//! envs.step(&[0.0; 8])?; // 2 envs x 4 pattern action values in [-1, 1]
//! assert_eq!(envs.obs().len(), 2 * 18);
//! assert!(envs.obs().iter().all(|x| (0.0..=1.0).contains(x)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod action;
mod baselines;
mod camera;
pub mod config;
mod coverage;
mod detection;
mod dynamics;
mod env;
mod error;
mod evaluate;
mod field;
mod head;
mod maps;
mod metrics;
mod motion;
mod observation;
mod render;
mod reward;
mod rng;
mod spaces;
mod validate;
mod vec_env;
mod wave;
mod world_model;

pub use crate::{
    action::{ACTION_HIGH, ACTION_LOW},
    baselines::{evaluate_baseline, evaluate_games, run_episode, BaselineKind, HeadPolicy},
    camera::{BaseFrame, BasePose, Camera, CameraConfig, CameraPose},
    detection::{Detector, ObjectClass},
    config::{preset_names, ConfigError, ConfigFile, ConfigFormat, EnvConfig, Profile},
    coverage::{CoverageCounts, EVALUATION_CELLS_PER_M},
    env::{EnvView, ObservationOut, SoccerEnv, StepOutcome},
    error::SimError,
    evaluate::{markdown_table, EvaluatedGame, EvaluationSummary, MeanStd},
    field::{clip_to_field, FIELD_LENGTH_M, FIELD_WIDTH_M, NUM_OBSERVED_ROBOTS, NUM_ROBOTS},
    head::{HeadBridge, RobotSnapshot},
    maps::{map_shape, FeatureMaps, Grid, MAP_CHANNELS},
    metrics::EpisodeSummary,
    motion::{GameLog, GameLogError},
    observation::ObservationLayout,
    render::{BallMark, EstimateMark, RenderError, Renderer, RobotMark, Scene, ViewHistory},
    rng::{episode_rng, uniform, SimRng},
    spaces::spaces,
    vec_env::{load_game_logs, FinishedEpisode, VecEnv},
    world_model::{Estimate, WorldModel},
};
