//! The lookout soccer-world simulation: a faithful re-implementation of the thesis'
//! lightweight 2-D RoboCup simulation in which a humanoid's head policy learns where to look,
//! and the `lookout-worker` binary that serves it.
//!
//! Four robots and a ball move on a 9 m x 6 m field, driven by procedural generators or by
//! replayed Webots game logs. Robot 0 carries a Wolfgang-OP camera on a pan/tilt neck; the
//! policy moves the neck to keep a world model of the ball and the other robots confident.
//! Everything the learner sees (observation layout and normalisation, action mapping, reward)
//! is defined here, once.
//!
//! # Layout
//! - [`config`]: every parameter with unit and default, thesis presets, the `reference`
//!   profile, TOML/YAML overrides.
//! - [`field`], [`rng`]: frame convention; deterministic random streams per (seed, env, episode).
//! - [`motion`]: ball/robot/heading generators and the game-log player.
//! - [`camera`]: the kinematic chain, projection, visibility, field-of-view footprint, look-at.
//! - [`world_model`], [`action`], [`observation`], [`maps`], [`reward`], [`metrics`]: the
//!   pieces of one step.
//! - [`env`](mod@env): one environment; [`vec_env`]: N of them on all cores with auto-reset.
//! - [`head`]: the same observation and action mapping outside an env, from robot-state
//!   snapshots (the deployed head-behaviour node).
//! - [`baselines`]: entropy sampling, the static scan pattern, random.
//! - [`render`]: top-down pictures; [`bench`](mod@bench), [`evaluate`], [`baseline_report`]: tools.
//! - [`worker`]: the `lookout-worker` daemon serving env slots over Zenoh; [`client`]: the
//!   Rust learner-side client and the load generator; [`cli`]: the binary's command line.
//!
//! # Example
//! ```
//! use std::sync::Arc;
//! use lookout_sim::config::{EnvConfig, Profile};
//! use lookout_sim::vec_env::VecEnv;
//!
//! let cfg = Arc::new(EnvConfig::preset("pattern_base", Profile::Default)?);
//! let mut envs = VecEnv::new(cfg, 0, &[0, 1])?;
//! envs.step(&[0.0; 8])?; // 2 envs x 4 pattern action values in [-1, 1]
//! assert_eq!(envs.obs().len(), 2 * 18);
//! assert!(envs.obs().iter().all(|x| (0.0..=1.0).contains(x)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod action;
pub mod baseline_report;
pub mod baselines;
pub mod bench;
pub mod camera;
pub mod cli;
pub mod client;
pub mod config;
pub mod coverage;
pub mod env;
pub mod error;
pub mod evaluate;
pub mod field;
pub mod head;
pub mod maps;
pub mod metrics;
pub mod motion;
pub mod observation;
pub mod render;
pub mod reward;
pub mod rng;
mod validate;
pub mod vec_env;
pub mod worker;
pub mod world_model;
