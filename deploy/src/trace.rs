//! `lookout-deploy eval --trace FILE`: one game written step by step, as a robot's stack would
//! see it, for the ROS 2 parity test (`tests/ros2/test_ros2_node.py`) to replay to a node.
//!
//! Each line is a [`TraceStep`]: at the observation of step k (the reset's for k = 0), the
//! agent's pose and neck, what the camera detected in that step (the world-model estimates
//! the step refreshed: confidence exactly 1, each robot with its observation slot), the action
//! the policy played on the env's own observation, and the neck goal it implies
//! ([`HeadBridge::neck_goal_rad`], tested bit for bit against the env in `lookout_sim`).
//! Stamps are k times the control period.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use lookout_sim::{load_game_logs, BasePose, HeadBridge, RobotSnapshot, SimError, SoccerEnv};
use serde::Serialize;

use crate::error::DeployError;
use crate::eval::{action_rng, out, ActionMode, ActionRng};
use crate::policy::{Policy, SharedPolicy};
use crate::spec::EnvSpecLike;

/// One step of a traced game.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TraceStep {
    /// The step, 0 for the reset's observation.
    pub k: u32,
    /// k times the control period, ns.
    pub stamp_ns: i64,
    /// The agent's pose, field frame: x, y m; roll, pitch, yaw rad.
    pub agent: [f64; 5],
    /// The neck's joints, rad (pan left positive, tilt down positive).
    pub neck_rad: [f64; 2],
    /// The ball detected in this step, field frame, m.
    pub ball_m: Option<[f64; 2]>,
    /// The robots detected in this step: observation slot, x, y (m).
    pub robots: Vec<(usize, f64, f64)>,
    /// The policy's action on the env's observation.
    pub action: Vec<f32>,
    /// The neck goal of that action, rad.
    pub goal_rad: [f64; 2],
}

fn step_record(env: &SoccerEnv, bridge: &HeadBridge, period_ns: i64, action: &[f32]) -> TraceStep {
    let view = env.view();
    let agent: BasePose = view.robots()[0];
    let (pan, tilt) = view.neck_rad();
    let world = *view.world_model();
    let snapshot = RobotSnapshot { agent, neck_pan_rad: pan, neck_tilt_rad: tilt, world_model: world };
    let goal = bridge.neck_goal_rad(&snapshot, action);
    let k = view.step_index();
    TraceStep {
        k,
        stamp_ns: i64::from(k) * period_ns,
        agent: [agent.x_m, agent.y_m, agent.roll_rad, agent.pitch_rad, agent.yaw_rad],
        neck_rad: [pan, tilt],
        ball_m: (world.ball.confidence == 1.0).then(|| [world.ball.position_m.x, world.ball.position_m.y]),
        robots: world
            .robots
            .iter()
            .enumerate()
            .filter(|(_, e)| e.confidence == 1.0)
            .map(|(slot, e)| (slot, e.position_m.x, e.position_m.y))
            .collect(),
        action: action.to_vec(),
        goal_rad: [goal.0, goal.1],
    }
}

/// Plays game 0 of a run seeded `seed` (episode 0 of env 0, as `eval` plays it) with `policy`,
/// its actions picked by `actions`, and writes every step to `path`.
pub fn trace_game(policy: &SharedPolicy, spec: &EnvSpecLike, seed: u64, actions: ActionMode, path: &Path) -> Result<(), DeployError> {
    let cfg = Arc::clone(spec.config());
    let logs = load_game_logs(&cfg)?;
    let mut env = SoccerEnv::new(cfg, logs, seed, 0).map_err(SimError::from)?;
    let mut noise = actions.seed().map(|action_seed| action_rng(action_seed, 0));
    trace_episode(&mut env, &mut policy.instance()?, noise.as_mut(), path)
}

fn trace_episode(env: &mut SoccerEnv, policy: &mut Policy, mut noise: Option<&mut ActionRng>, path: &Path) -> Result<(), DeployError> {
    let io = |e: std::io::Error| DeployError::Settings(format!("--trace {}: {e}", path.display()));
    let mut file = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    let mut obs = vec![0.0; env.layout().dim()];
    let mut maps = vec![0; env.map_len()];
    let mut bridge = HeadBridge::new(env.config());
    let period_ns = (env.config().dt_s * 1e9).round() as i64;
    env.reset(out(&mut obs, &mut maps)).map_err(SimError::from)?;
    loop {
        let action = match noise.as_deref_mut() {
            Some(rng) => policy.act_sampled(&obs, &maps, rng)?,
            None => policy.act_with_maps(&obs, &maps)?,
        }
        .to_vec();
        let record = step_record(env, &bridge, period_ns, &action);
        serde_json::to_writer(&mut file, &record).map_err(|e| io(e.into()))?;
        file.write_all(b"\n").map_err(io)?;
        bridge.record_action(&action);
        if env.step(&action, out(&mut obs, &mut maps)).done() {
            return file.flush().map_err(io);
        }
    }
}
