//! The lookout deployment runtime: exported head policies (`lookout export`, ONNX) run in Rust
//! with `tract`, no Python, for evaluation in the simulation (or in any env a worker serves)
//! and as a robot's head-behaviour node over Zenoh.
//!
//! A model is always checked against the simulation preset it is to run in: the observation
//! layout, action space, protocol version and (when recorded) the whole simulation
//! configuration of the training run must match what the sim library builds for that preset,
//! or loading fails with every difference named. Observations are built by the sim library
//! itself ([`lookout_sim::SoccerEnv`] in evaluation, [`lookout_sim::HeadBridge`] on the robot),
//! so the deployed policy sees exactly what it was trained on.
//!
//! # Layout
//! The crate root holds the API (below); three modules are public as namespaces of their own:
//! [`node`] (the head-behaviour node over Zenoh: [`node::serve`]), [`ros2`] (the same policy as
//! a ROS 2 node, `lookout-deploy ros2`) and [`cli`] (the `lookout-deploy` command line). The
//! rest are private:
//! - `spec`: [`ExpectedEnv`], what a model is checked against: [`EnvSpecLike`], a preset's
//!   observation and action spaces and configuration, or a worker's `lookout_proto::EnvSpec`.
//! - `metadata`: [`ModelSpec`], what a model records (its spaces a `lookout_proto::Spaces`), and how it differs
//!   from a spec.
//! - `policy`: [`Policy`] (load, check, act at batch 1: the mean, or a sample of the
//!   Gaussian) and [`SharedPolicy`] (one model, many threads).
//! - `eval`: seeded games in the simulation ([`evaluate`]), the mean's or sampled
//!   ([`ActionMode`], [`action_rng`]), [`EvalReport`].
//! - [`node`]: the head-behaviour node: its messages ([`RobotState`] in, [`NeckGoal`] out, on
//!   the keys of [`node::keyexpr`]), [`HeadNode`] (decisions; the mean's or sampled actions)
//!   and [`node::serve`] (Zenoh).
//! - [`ros2`]: its world model from detections, the Bit-Bots and ros2_control profiles, DDS and
//!   `rmw_zenoh` transports.
//! - `remote`: seeded games on a worker, any env it serves ([`evaluate_on_workers`],
//!   `eval --on-workers`), named as the worker names its metrics ([`RemoteReport`]).
//! - `trace`: one game step by step ([`trace_game`], `eval --trace`), what the ROS 2 parity test
//!   replays.
//! - [`cli`]: the command line; `error`: [`DeployError`].
//!
//! # Example
//! ```
//! use lookout_deploy::{EnvSpecLike, ExpectedEnv, Policy};
//! use lookout_sim::Profile;
//!
//! let model = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/position_history.onnx");
//! let spec = EnvSpecLike::for_preset("position_history", Profile::Thesis)?;
//! let mut policy = Policy::load(model, &spec)?;
//! let action = policy.act(&vec![0.5; spec.obs_dim()])?;
//! assert!(action.len() == 2 && action.iter().all(|a| (-1.0..=1.0).contains(a)));
//! assert!(Policy::load(model, &EnvSpecLike::for_preset("position_base", Profile::Thesis)?).is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod cli;
mod error;
mod eval;
mod metadata;
pub mod node;
mod policy;
mod remote;
pub mod ros2;
mod spec;
mod trace;

pub use crate::{
    error::DeployError,
    eval::{action_rng, evaluate, play_episode, ActionMode, ActionRng, EvalReport},
    metadata::{ModelSpec, ACTION_OUTPUT, EXPORT_FORMAT},
    node::{GoalStatus, HeadNode, LocalisedPose, NeckGoal, NodeSettings, NodeStats, ObjectEstimate, RobotState},
    policy::{Policy, SharedPolicy},
    remote::{evaluate_on_workers, RemoteGame, RemoteReport},
    spec::{EnvSpecLike, ExpectedEnv},
    trace::{trace_game, TraceStep},
};
