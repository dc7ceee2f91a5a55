//! Integration tests of the deploy runtime, one binary. Groups:
//!
//! - `support`: the committed fixture model, spec records from the sim, and the models the
//!   Python exporter makes (`support/make_models.py`, skipped without a suitable Python).
//! - `eval`: `lookout-deploy eval` equals an evaluation of the same games through `VecEnv`;
//!   `--sampled` records its mode and is reproducible per action seed.
//! - `messages`: the node's messages against their golden bytes (`tests/golden/`), and
//!   refused when truncated, followed by trailing bytes or of another kind.
//! - `node`: the head-behaviour node over Zenoh, fed a scripted robot: goals, garbage, holds;
//!   a sampled node's goals (its seed's, not the mean's) and the mode in `serve`'s start-up log.
//! - `parity`: tract against onnxruntime and torch within 1e-5 (vector and map policies).
//! - `refusal`: models that do not fit the preset, of another export format or with a damaged
//!   action std are refused, naming the difference (a newer format: update lookout-deploy); a
//!   model without a std refuses sampling, in `eval` and in a `serve --sampled` node at start.
//! - `ros2_dds`: the `bitbots` profile over DDS against a Rust robot stub replaying a traced
//!   game: every goal equals eval's.
//! - `ros2_golden`: the ROS 2 messages' CDR bytes and type hashes against `rosbags` on the
//!   pinned definitions.

mod eval;
mod messages;
mod node;
mod parity;
mod refusal;
mod ros2_dds;
mod ros2_golden;
mod support;
