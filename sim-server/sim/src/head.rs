//! The policy's interface on a real robot: observations from robot-state snapshots and neck
//! joint goals from actions, computed by the same code the env uses.
//!
//! A [`HeadBridge`] is what a head-behaviour node (or any controller outside the simulation)
//! holds instead of a [`SoccerEnv`](crate::env::SoccerEnv). Each control tick it is handed a
//! [`RobotSnapshot`] (the agent's base pose, its measured neck joints in radians and its world
//! model), and it:
//!
//! 1. [`observe`](HeadBridge::observe)s: writes the observation with
//!    [`ObservationLayout::write`], including the parts an env keeps from step to step (neck
//!    history, phase, action history, the view-history map), with the env's bookkeeping;
//! 2. maps the policy's action to joint goals in radians with
//!    [`neck_goal_rad`](HeadBridge::neck_goal_rad): [`joint_target`], then the joint range
//!    rule of [`Neck`] (Position, Velocity, Pattern) or [`Camera::look_at`] (Absolute);
//! 3. [`record_action`](HeadBridge::record_action)s the action the robot executes.
//!
//! Fed the env's own state each step, the bridge writes bit for bit the env's observations
//! (tested below for every observation variant, maps and the reference profile included).
//!
//! The goal is the joint *target* of the step, after the range rule but before the speed and
//! acceleration limits: on a robot the servos limit them (the sim's
//! [`JointMotion::SpeedLimited`](crate::config::JointMotion) and `TimeOptimal` model them).
//! With time-optimal joints the Velocity action changes the last goal, as in the env, not the
//! measured joints, which lag behind it.

use std::cell::Cell;

use crate::action::{joint_target, unit_action, JointTarget, Neck, NO_SPEED_CAP};
use crate::camera::{BasePose, Camera, JointLimits};
use crate::config::{ActionConfig, EnvConfig, FirstObservation, JointConfig, JointMotion, ObservationConfig};
use crate::env::ObservationOut;
use crate::maps::FeatureMaps;
use crate::observation::{ObservationInputs, ObservationLayout};
use crate::world_model::WorldModel;

/// The robot's state at one control tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotSnapshot {
    /// The agent's base pose (field frame).
    pub agent: BasePose,
    /// Measured neck pan, radians (positive = left).
    pub neck_pan_rad: f64,
    /// Measured neck tilt, radians (positive = down).
    pub neck_tilt_rad: f64,
    /// The world model: ball and observed robots (see
    /// [`Estimate::reported`](crate::world_model::Estimate::reported)).
    pub world_model: WorldModel,
}

/// Observation and action mapping of one configuration, outside an env.
#[derive(Clone, Debug)]
pub struct HeadBridge {
    observation: ObservationConfig,
    action: ActionConfig,
    first_observation: FirstObservation,
    dt_s: f64,
    camera: Camera,
    layout: ObservationLayout,
    /// The joint range rule without a speed limit: it turns targets into goals.
    goal_neck: Neck,
    /// The view history, when the observation has maps.
    maps: Option<FeatureMaps>,
    /// Actions recorded since the reset (the env's step counter k); an observation after
    /// step k - 1 has phase time (k - 1) dt, as the env writes it before advancing k.
    k: u32,
    previous_neck_n: (f64, f64),
    previous_action: [f64; 2],
    /// An action was recorded since the last observation.
    acted: bool,
    /// With time-optimal joints: the last recorded goal, normalised, which the Velocity
    /// action changes (`None`: the measured joints are the base, as they reach their goal).
    velocity_base_n: Option<(f64, f64)>,
    /// The goal [`neck_goal_rad`](Self::neck_goal_rad) gave last, normalised, which
    /// [`record_action`](Self::record_action) makes the base.
    pending_goal_n: Cell<Option<(f64, f64)>>,
}

impl HeadBridge {
    /// The bridge of `cfg` (which should have passed [`EnvConfig::validate`]), reset.
    pub fn new(cfg: &EnvConfig) -> Self {
        let camera = Camera::new(&cfg.camera);
        let instant = JointConfig {
            motion: JointMotion::Instant,
            ..cfg.joints.clone()
        };
        let mut bridge = HeadBridge {
            observation: cfg.observation.clone(),
            action: cfg.action.clone(),
            first_observation: cfg.first_observation,
            dt_s: cfg.dt_s,
            layout: ObservationLayout::new(&cfg.observation),
            goal_neck: Neck::new(camera.limits(), &instant, &cfg.head, cfg.dt_s),
            camera,
            maps: cfg
                .observation
                .maps
                .enabled
                .then(|| FeatureMaps::new(&cfg.observation.maps)),
            k: 0,
            previous_neck_n: (0.0, 0.0),
            previous_action: [0.0; 2],
            acted: false,
            velocity_base_n: (cfg.joints.motion == JointMotion::TimeOptimal).then_some((0.0, 0.0)),
            pending_goal_n: Cell::new(None),
        };
        bridge.reset();
        bridge
    }

    /// Starts over, as an env's reset does: empty histories, phase at t = 0.
    pub fn reset(&mut self) {
        self.k = 0;
        self.previous_neck_n = (0.5, 0.5);
        self.previous_action = [0.5, 0.5];
        self.acted = false;
        if let Some(base) = &mut self.velocity_base_n {
            *base = self.goal_neck.normalised();
        }
        self.pending_goal_n.set(None);
        if let Some(maps) = &mut self.maps {
            maps.clear();
        }
    }

    /// The observation layout.
    pub fn layout(&self) -> &ObservationLayout {
        &self.layout
    }

    /// Bytes of the map observation (0 without maps).
    pub fn map_len(&self) -> usize {
        self.maps.as_ref().map_or(0, FeatureMaps::out_len)
    }

    /// Number of action values the policy gives.
    pub fn action_dim(&self) -> usize {
        self.action.kind.dims()
    }

    /// The neck joint range.
    pub fn limits(&self) -> JointLimits {
        self.camera.limits()
    }

    /// Actions recorded since the reset.
    pub fn steps(&self) -> u32 {
        self.k
    }

    /// Normalised (pan_n, tilt_n) of the snapshot's neck, clamped into [0, 1] as the env's.
    fn neck_n(&self, snapshot: &RobotSnapshot) -> (f64, f64) {
        let mut neck = self.goal_neck;
        neck.pan_rad = snapshot.neck_pan_rad;
        neck.tilt_rad = snapshot.neck_tilt_rad;
        neck.normalised()
    }

    /// Writes the observation of `snapshot` (the vector, and the maps when the configuration
    /// has them). The first observation after a reset is the env's reset observation; each
    /// later one, after [`record_action`](Self::record_action), is the env's step observation
    /// and advances the histories.
    pub fn observe(&mut self, snapshot: &RobotSnapshot, out: ObservationOut) {
        let fresh = self.k == 0 && !self.acted;
        if fresh && self.first_observation == FirstObservation::Zeros {
            out.vec.fill(0.0);
            if let Some(m) = out.maps {
                m.fill(0);
            }
            return;
        }
        let neck_n = self.neck_n(snapshot);
        if let (true, Some(maps)) = (self.acted, &mut self.maps) {
            let pose = self
                .camera
                .pose(&snapshot.agent, snapshot.neck_pan_rad, snapshot.neck_tilt_rad);
            maps.update_view(&pose.fov_polygon());
        }
        let inputs = ObservationInputs {
            agent: &snapshot.agent,
            heading_sin_cos: snapshot.agent.yaw_rad.sin_cos(),
            neck_n,
            previous_neck_n: self.previous_neck_n,
            t_s: f64::from(self.k.saturating_sub(1)) * self.dt_s,
            previous_action: self.previous_action,
            world_model: &snapshot.world_model,
        };
        self.layout.write(&self.observation, &inputs, out.vec);
        if let (Some(maps), Some(map_out)) = (&self.maps, out.maps) {
            maps.write(&snapshot.world_model.robots, map_out);
        }
        if self.acted {
            self.previous_neck_n = neck_n;
            self.acted = false;
        }
    }

    /// The neck joint goals `(pan_rad, tilt_rad)` that `action` (policy output in [-1, 1],
    /// [`action_dim`](Self::action_dim) values) implies from `snapshot`, inside the joint
    /// range: the target of the env's step before the speed limit.
    pub fn neck_goal_rad(&self, snapshot: &RobotSnapshot, action: &[f32]) -> (f64, f64) {
        let base_n = self.velocity_base_n.unwrap_or_else(|| self.neck_n(snapshot));
        let goal = match joint_target(&self.action, None, action, self.k, self.dt_s, base_n) {
            JointTarget::Normalised { pan_n, tilt_n } => {
                let mut neck = self.goal_neck;
                neck.pan_rad = snapshot.neck_pan_rad;
                neck.tilt_rad = snapshot.neck_tilt_rad;
                neck.drive_normalised(pan_n, tilt_n, NO_SPEED_CAP);
                (neck.pan_rad, neck.tilt_rad)
            }
            JointTarget::LookAt(point_m) => self.camera.look_at(
                &snapshot.agent,
                point_m,
                snapshot.neck_pan_rad,
                snapshot.neck_tilt_rad,
                self.action.look_at,
            ),
        };
        let limits = self.camera.limits();
        self.pending_goal_n.set(Some((limits.pan_n(goal.0), limits.tilt_n(goal.1))));
        goal
    }

    /// Records the action the robot executes this tick (the env's step): the next
    /// observation carries it as action history, and the step counter advances.
    pub fn record_action(&mut self, action: &[f32]) {
        if let (Some(base), Some(goal)) = (&mut self.velocity_base_n, self.pending_goal_n.take()) {
            *base = goal;
        }
        self.previous_action = [unit_action(action[0]), unit_action(action[1])];
        self.k += 1;
        self.acted = true;
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::config::Profile;
    use crate::env::SoccerEnv;
    use crate::rng::{episode_rng, uniform};

    fn snapshot(env: &SoccerEnv) -> RobotSnapshot {
        let view = env.view();
        let (neck_pan_rad, neck_tilt_rad) = view.neck_rad();
        RobotSnapshot {
            agent: view.robots()[0],
            neck_pan_rad,
            neck_tilt_rad,
            world_model: *view.world_model(),
        }
    }

    fn out<'a>(vec: &'a mut [f32], maps: &'a mut [u8]) -> ObservationOut<'a> {
        ObservationOut {
            vec,
            maps: (!maps.is_empty()).then_some(maps),
        }
    }

    /// Steps an env with random actions; the bridge, fed the env's state, must write the env's
    /// observations bit for bit and (with instant joints) goals equal to the env's new joints.
    fn follows_the_env(cfg: EnvConfig) {
        let cfg = Arc::new(cfg);
        let what = format!("{:?}/{:?}", cfg.action.kind, cfg.observation);
        let mut env = SoccerEnv::new(Arc::clone(&cfg), Arc::from(vec![]), 3, 1).unwrap();
        let mut bridge = HeadBridge::new(&cfg);
        let (d, m) = (env.layout().dim(), env.map_len());
        assert_eq!((bridge.layout().dim(), bridge.map_len()), (d, m));
        let (mut env_obs, mut env_maps, mut obs, mut maps) =
            (vec![0.0; d], vec![0; m], vec![0.0; d], vec![0; m]);
        env.reset(out(&mut env_obs, &mut env_maps)).unwrap();
        let mut rng = episode_rng(9, 0, 0);
        for step in 0..60 {
            let before = snapshot(&env);
            bridge.observe(&before, out(&mut obs, &mut maps));
            assert_eq!(obs, env_obs, "{what}: observation {step}");
            assert!(maps == env_maps, "{what}: maps {step}");
            let action: Vec<f32> = (0..bridge.action_dim())
                .map(|_| uniform(&mut rng, -1.2, 1.2) as f32)
                .collect();
            let goal_k = bridge.steps();
            env.step(&action, out(&mut env_obs, &mut env_maps));
            if cfg.joints.motion == JointMotion::Instant {
                // The env aims from its pose after the motion step, from the joints before it.
                let aim_from = RobotSnapshot {
                    agent: snapshot(&env).agent,
                    ..before
                };
                assert_eq!(bridge.steps(), goal_k);
                let (goal, joints) = (bridge.neck_goal_rad(&aim_from, &action), env.view().neck_rad());
                // The env lands on `current + (target - current)`: the target to rounding.
                let close = (goal.0 - joints.0).abs() < 1e-12 && (goal.1 - joints.1).abs() < 1e-12;
                assert!(close, "{what}: goal {step}: {goal:?} != {joints:?}");
            }
            bridge.record_action(&action);
        }
    }

    #[test]
    fn observations_are_the_envs_for_every_variant() {
        for (preset, profile) in [
            ("position_history", Profile::Thesis),
            ("pattern_demo", Profile::Thesis),
            ("velocity_base_maps", Profile::Thesis),
            ("absolute_history", Profile::Reference),
            ("position_demo_maps", Profile::Reference),
        ] {
            let mut cfg = EnvConfig::preset(preset, profile).unwrap();
            cfg.observation.maps.robot_channel = true;
            follows_the_env(cfg);
        }
    }

    #[test]
    fn goals_are_the_envs_joint_targets_for_every_action() {
        for action in ["position", "velocity", "pattern", "absolute"] {
            for profile in [Profile::Thesis, Profile::Reference] {
                let mut cfg = EnvConfig::preset(&format!("{action}_history"), profile).unwrap();
                cfg.joints.motion = JointMotion::Instant;
                follows_the_env(cfg);
            }
        }
    }

    #[test]
    fn with_time_optimal_joints_the_velocity_action_moves_the_last_goal() {
        let cfg = EnvConfig::preset("velocity_history", Profile::Game).unwrap();
        let mut bridge = HeadBridge::new(&cfg);
        // The joints stay at rest (the head lags): each +1 action still moves the goal by
        // 0.05 of the pan range, from the last goal.
        let snapshot = RobotSnapshot {
            agent: BasePose::default(),
            neck_pan_rad: 0.0,
            neck_tilt_rad: 0.0,
            world_model: WorldModel::default(),
        };
        let limits = bridge.limits();
        for step in 1..=3 {
            let (pan, _) = bridge.neck_goal_rad(&snapshot, &[1.0, 0.0]);
            assert!((limits.pan_n(pan) - (0.5 + 0.05 * f64::from(step))).abs() < 1e-12, "step {step}: {pan}");
            bridge.record_action(&[1.0, 0.0]);
        }
        bridge.reset();
        let (pan, _) = bridge.neck_goal_rad(&snapshot, &[1.0, 0.0]);
        assert!((limits.pan_n(pan) - 0.55).abs() < 1e-12, "a reset starts from straight ahead");
    }

    #[test]
    fn goals_stay_inside_the_joint_range() {
        let cfg = EnvConfig::preset("position_base", Profile::Thesis).unwrap();
        let bridge = HeadBridge::new(&cfg);
        let limits = bridge.limits();
        let snapshot = RobotSnapshot {
            agent: BasePose::default(),
            neck_pan_rad: 0.0,
            neck_tilt_rad: 0.0,
            world_model: WorldModel::default(),
        };
        let (pan, tilt) = bridge.neck_goal_rad(&snapshot, &[5.0, -5.0]);
        assert_eq!((pan, tilt), (limits.pan_max_rad, limits.tilt_min_rad));
        let (pan, tilt) = bridge.neck_goal_rad(&snapshot, &[0.0, 0.0]);
        assert_eq!((pan, tilt), (limits.pan_rad(0.5), limits.tilt_rad(0.5)));
    }
}
