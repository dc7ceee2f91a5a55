//! One soccer-world environment: the agent's head control problem of the thesis.
//!
//! ## Description
//! Four robots and a ball move on a 9 m x 6 m field. Robot 0, the agent, carries a Wolfgang-OP
//! camera on a pan/tilt neck; the policy moves the neck to keep a world model of the ball and
//! the three other robots confident. One step is 0.1 s.
//!
//! ## Action Space
//! `Box(-1, 1, (n,), float32)`, n = 2 (Position, Velocity, Absolute) or 4 (Pattern); see
//! [`crate::action`].
//!
//! ## Observation Space
//! `Box(0, 1, (18 | 19 | 22,), float32)` laid out by [`crate::observation`], or with feature
//! maps a dict `{"vec": ..., "map": Box(0, 255, (2, 60, 90), uint8)}` ([`crate::maps`]).
//!
//! ## Rewards
//! [`crate::reward`]: visibility of the ball and the robots by default, plus the demonstration
//! term in the Demonstration configurations. With the detection model on (the `game`
//! profile) the visibility terms count the objects *detected* this step (phantoms excluded):
//! an object that whips through a blurred image earns nothing.
//!
//! ## Starting State
//! Motion sources drawn from the episode's random stream, neck at pan 0 and tilt 0, world model
//! empty (confidence 0). `reset` returns the observation of this fresh world (reference
//! profile: zeros).
//!
//! ## Episode End
//! No termination exists: after `episode_steps` (4000 = 400 s) the episode is *truncated*
//! (reference profile: 4002 steps, then terminated).
//!
//! ## Step order (SPEC section 6)
//! 1. map the action to joint targets (uses the step counter k);
//! 2. advance every motion source and draw the pose noise;
//! 3. drive the neck joints (speed-limited, or time-optimal under the acceleration limit of
//!    [`crate::dynamics`] in the `game` profile);
//! 4. visibility, detections (the detection model of [`crate::detection`] when enabled, with
//!    the joint velocity at the frame for the blur and the pose-timing error) and the
//!    world-model update;
//! 5. build the observation and the histories, k += 1;
//! 6. the reward from the state after the step (so its demonstration term uses the advanced
//!    k, as the reference code does).

use std::sync::Arc;

use nalgebra::Vector2;

use crate::action::{joint_target, unit_action, JointTarget, Neck, PatternWaves, SpeedCap, NO_SPEED_CAP};
use crate::camera::{BasePose, Camera, CameraPose};
use crate::config::{ActionKind, EnvConfig, TimeLimitEnd, FirstObservation};
use crate::coverage::{CoverageCounts, EpisodeCoverage};
use crate::detection::{Detector, ObjectClass};
use crate::field::{clip_to_field, NUM_OBSERVED_ROBOTS, NUM_ROBOTS};
use crate::maps::FeatureMaps;
use crate::metrics::{EpisodeAccumulator, EpisodeSummary, MetricsConfig};
use crate::motion::{EpisodeMotion, GameLog, GameLogError, Pose2};
use crate::observation::{ObservationInputs, ObservationLayout};
use crate::reward::{reward, RewardInputs};
use crate::rng::{episode_rng, normal, SimRng};
use crate::world_model::{Estimate, WorldModel};

/// The outcome of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutcome {
    /// The reward.
    pub reward: f64,
    /// The episode reached a terminal state (reference profile only).
    pub terminated: bool,
    /// The episode hit its time limit.
    pub truncated: bool,
}

impl StepOutcome {
    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Where one step's observation goes.
pub struct ObservationOut<'a> {
    /// The vector part, `layout.dim()` floats.
    pub vec: &'a mut [f32],
    /// The maps, `2 x rows x cols` bytes, when the configuration has them.
    pub maps: Option<&'a mut [u8]>,
}

/// The per-episode state that `reset` draws anew.
struct Episode {
    rng: SimRng,
    motion: EpisodeMotion,
    /// Steps taken, k.
    k: u32,
    /// Robot index (1..NUM_ROBOTS) of each observation slot.
    slot_robot: [usize; NUM_OBSERVED_ROBOTS],
    /// Noisy ball position this step, metres.
    ball_m: Vector2<f64>,
    /// True (noise-free) ball position this step, metres.
    true_ball_m: Vector2<f64>,
    /// True (noise-free) robot positions this step, metres; index 0 is the agent.
    true_robots_m: [Vector2<f64>; NUM_ROBOTS],
    /// Noisy robot poses this step; index 0 is the agent.
    robots: [BasePose; NUM_ROBOTS],
    neck: Neck,
    previous_neck_n: (f64, f64),
    previous_action: [f64; 2],
    world_model: WorldModel,
    camera_pose: CameraPose,
    /// `(sin, cos)` of the agent's noisy yaw this step, from the camera pose's base frame.
    agent_heading_sin_cos: (f64, f64),
    ball_visible: bool,
    /// Visibility per observation slot.
    robot_visible: [bool; NUM_OBSERVED_ROBOTS],
    /// Whether the ball was detected this step (a phantom excluded); equals `ball_visible`
    /// without the detection model.
    ball_detected: bool,
    /// Detection per observation slot; equals `robot_visible` without the detection model.
    robot_detected: [bool; NUM_OBSERVED_ROBOTS],
    metrics: EpisodeAccumulator,
}

/// One environment. Steps allocate nothing.
pub struct SoccerEnv {
    cfg: Arc<EnvConfig>,
    logs: Arc<[Arc<GameLog>]>,
    camera: Camera,
    /// The Pattern action's tabulated waves (Pattern configurations only).
    pattern_waves: Option<PatternWaves>,
    /// The detection model, when enabled.
    detector: Option<Detector>,
    layout: ObservationLayout,
    /// View history and map channels; present when the observation or the reward needs them.
    maps: Option<FeatureMaps>,
    /// Field coverage counts; present when `metrics.coverage_cells_per_m` is set.
    coverage: Option<EpisodeCoverage>,
    orientation_sigma_rad: f64,
    decay_per_step: f64,
    run_seed: u64,
    env_index: u64,
    /// Index of the current episode in the env's stream; `u64::MAX` before the first reset,
    /// which wraps it to 0.
    episode_index: u64,
    episode: Episode,
}

impl SoccerEnv {
    /// A new env `env_index` of a run seeded `run_seed`. Its state is episode 0 (so a view or a
    /// step is valid at once), and the first `reset` starts episode 0 again, not episode 1.
    pub fn new(
        cfg: Arc<EnvConfig>,
        logs: Arc<[Arc<GameLog>]>,
        run_seed: u64,
        env_index: u64,
    ) -> Result<Self, GameLogError> {
        let camera = Camera::new(&cfg.camera);
        let pattern_waves = (cfg.action.kind == ActionKind::Pattern)
            .then(|| PatternWaves::new(&cfg.action, cfg.dt_s, cfg.episode_steps));
        let detector = cfg
            .detection
            .enabled
            .then(|| Detector::new(&cfg.detection));
        let layout = ObservationLayout::new(&cfg.observation);
        let needs_maps = cfg.observation.maps.enabled || cfg.reward.uses_coverage();
        let maps = needs_maps.then(|| FeatureMaps::new(&cfg.observation.maps));
        let coverage_cells_per_m = cfg.metrics.coverage_cells_per_m;
        let coverage = (coverage_cells_per_m > 0).then(|| EpisodeCoverage::new(coverage_cells_per_m));
        let episode = Self::draw_episode(&cfg, &logs, &camera, episode_rng(run_seed, env_index, 0))?;
        Ok(SoccerEnv {
            orientation_sigma_rad: cfg.robot_orientation_sigma_rad(),
            decay_per_step: cfg.world_model.confidence_decay_per_s * cfg.dt_s,
            cfg,
            logs,
            camera,
            pattern_waves,
            detector,
            layout,
            maps,
            coverage,
            run_seed,
            env_index,
            episode_index: u64::MAX,
            episode,
        })
    }

    fn draw_episode(
        cfg: &EnvConfig,
        logs: &[Arc<GameLog>],
        camera: &Camera,
        mut rng: SimRng,
    ) -> Result<Episode, GameLogError> {
        let motion = EpisodeMotion::new(&cfg.motion, logs, cfg.episode_steps, cfg.dt_s, &mut rng)?;
        let mut slot_robot = [1, 2, 3];
        for i in (1..NUM_OBSERVED_ROBOTS).rev() {
            let j = (rand::Rng::random::<u64>(&mut rng) % (i as u64 + 1)) as usize;
            slot_robot.swap(i, j);
        }
        let neck = Neck::new(camera.limits(), &cfg.joints, &cfg.head, cfg.dt_s);
        let mut episode = Episode {
            rng,
            motion,
            k: 0,
            slot_robot,
            ball_m: Vector2::zeros(),
            true_ball_m: Vector2::zeros(),
            true_robots_m: [Vector2::zeros(); NUM_ROBOTS],
            robots: [BasePose::default(); NUM_ROBOTS],
            neck,
            previous_neck_n: (0.5, 0.5),
            previous_action: [0.5, 0.5],
            world_model: WorldModel::default(),
            camera_pose: camera.pose(&BasePose::default(), 0.0, 0.0),
            agent_heading_sin_cos: (0.0, 1.0),
            ball_visible: false,
            robot_visible: [false; NUM_OBSERVED_ROBOTS],
            ball_detected: false,
            robot_detected: [false; NUM_OBSERVED_ROBOTS],
            metrics: EpisodeAccumulator::default(),
        };
        let (ball, robots) = episode.motion.current();
        episode.apply_noise(cfg, cfg.robot_orientation_sigma_rad(), ball, &robots);
        let frame = episode.robots[0].frame();
        episode.camera_pose = camera.pose_in(&frame, 0.0, 0.0);
        episode.agent_heading_sin_cos = frame.heading_sin_cos();
        Ok(episode)
    }

    /// The configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The observation layout.
    pub fn layout(&self) -> &ObservationLayout {
        &self.layout
    }

    /// Bytes of the map observation (0 without maps).
    pub fn map_len(&self) -> usize {
        match &self.maps {
            Some(m) if self.cfg.observation.maps.enabled => m.out_len(),
            _ => 0,
        }
    }

    /// Number of action dimensions.
    pub fn action_dim(&self) -> usize {
        self.cfg.action.kind.dims()
    }

    /// The current episode's index in the env's stream (0 until the first reset has passed).
    pub fn episode_index(&self) -> u64 {
        if self.episode_index == u64::MAX {
            0
        } else {
            self.episode_index
        }
    }

    /// Makes the next `reset` start episode `episode` of the env's stream (a slot reopened on
    /// another worker continues its episode numbering there).
    pub fn set_next_episode(&mut self, episode: u64) {
        self.episode_index = episode.wrapping_sub(1);
    }

    /// Sets a new run seed; the next `reset` starts episode 0 of that seed's stream.
    pub fn reseed(&mut self, run_seed: u64) {
        self.run_seed = run_seed;
        self.episode_index = u64::MAX;
    }

    /// Starts the next episode (episode index + 1) and writes its first observation.
    pub fn reset(&mut self, out: ObservationOut) -> Result<(), GameLogError> {
        let played = (self.episode.k > 0).then(|| self.episode_index());
        if let Some(coverage) = &mut self.coverage {
            coverage.start_episode(played);
        }
        self.episode_index = self.episode_index.wrapping_add(1);
        let rng = episode_rng(self.run_seed, self.env_index, self.episode_index);
        self.episode = Self::draw_episode(&self.cfg, &self.logs, &self.camera, rng)?;
        if let Some(maps) = &mut self.maps {
            maps.clear();
        }
        match self.cfg.first_observation {
            FirstObservation::FreshWorld => {
                write_observation(&self.cfg, &self.layout, self.maps.as_ref(), &self.episode, out)
            }
            FirstObservation::Zeros => {
                out.vec.fill(0.0);
                if let Some(m) = out.maps {
                    m.fill(0);
                }
            }
        }
        Ok(())
    }

    /// One step with the policy output `action` (`action_dim()` values in [-1, 1]).
    pub fn step(&mut self, action: &[f32], out: ObservationOut) -> StepOutcome {
        self.step_capped(action, NO_SPEED_CAP, out)
    }

    /// One step whose joints move at most at `cap` (a head behaviour's own speeds, below the
    /// joints' limit; instant joints ignore it).
    pub fn step_capped(&mut self, action: &[f32], cap: SpeedCap, out: ObservationOut) -> StepOutcome {
        debug_assert_eq!(action.len(), self.action_dim());
        let SoccerEnv {
            cfg,
            camera,
            pattern_waves,
            detector,
            layout,
            maps,
            coverage,
            episode: ep,
            orientation_sigma_rad,
            decay_per_step,
            ..
        } = self;
        let cfg = &**cfg;
        let waves = pattern_waves.as_ref();
        let current_n = ep.neck.velocity_base_n();
        let target = joint_target(&cfg.action, waves, action, ep.k, cfg.dt_s, current_n);
        let (ball, robots) = ep.motion.step(&cfg.motion, cfg.dt_s, &mut ep.rng);
        ep.apply_noise(cfg, *orientation_sigma_rad, ball, &robots);
        match target {
            JointTarget::Normalised { pan_n, tilt_n } => ep.neck.drive_normalised(pan_n, tilt_n, cap),
            JointTarget::LookAt(point_m) => {
                let (pan, tilt) = camera.look_at(
                    &ep.robots[0],
                    point_m,
                    ep.neck.pan_rad,
                    ep.neck.tilt_rad,
                    cfg.action.look_at,
                );
                ep.neck.drive_rad(pan, tilt, cap);
            }
        }
        ep.observe(camera, detector.as_ref(), cfg.head.pose_timing_sigma_s, *decay_per_step);
        let view_mean_std = update_view_history(maps.as_mut(), &ep.camera_pose, cfg.reward.uses_coverage());
        if let Some(coverage) = coverage {
            coverage.current.add_view(&ep.camera_pose.fov_polygon());
        }
        ep.previous_action = [unit_action(action[0]), unit_action(action[1])];
        write_observation(cfg, layout, maps.as_ref(), ep, out);
        ep.previous_neck_n = ep.neck.normalised();
        ep.k += 1;
        let visible_robots = ep.robot_visible.iter().filter(|&&v| v).count();
        let detected_robots = ep.robot_detected.iter().filter(|&&v| v).count();
        let localised = ep.localised(&cfg.metrics);
        let r = reward(
            &cfg.reward,
            &RewardInputs {
                ball_visible: ep.ball_detected,
                visible_robots: detected_robots,
                world_model: &ep.world_model,
                localised,
                view_mean_std,
                pan_n: ep.neck.normalised().0,
                t_s: f64::from(ep.k) * cfg.dt_s,
            },
        );
        ep.metrics
            .add(r, &ep.world_model, ep.ball_visible, visible_robots, localised);
        let over = ep.k >= cfg.episode_steps;
        StepOutcome {
            reward: r,
            terminated: over && cfg.episode_end == TimeLimitEnd::Terminated,
            truncated: over && cfg.episode_end == TimeLimitEnd::Truncated,
        }
    }

    /// The metrics of the current episode so far (the finished one right after a done step).
    pub fn episode_summary(&self) -> EpisodeSummary {
        self.episode.metrics.summary()
    }

    /// The current episode's field coverage counts (`None` unless
    /// `metrics.coverage_cells_per_m` is set).
    pub fn coverage(&self) -> Option<&CoverageCounts> {
        self.coverage.as_ref().map(|c| &c.current)
    }

    /// The episode index and field coverage counts of the last episode played to a reset:
    /// right after an auto-reset, the episode that just ended. `None` before that or without
    /// `metrics.coverage_cells_per_m`.
    pub fn finished_coverage(&self) -> Option<(u64, &CoverageCounts)> {
        self.coverage
            .as_ref()
            .and_then(|c| c.finished.as_ref())
            .map(|(episode, counts)| (*episode, counts))
    }

    /// Read access to the state of the current step, for baselines, rendering and tests.
    pub fn view(&self) -> EnvView<'_> {
        EnvView { env: self }
    }
}

/// Decays and refills the view history when kept; returns its mean and std when the reward
/// needs them (else zeros, which the reward weighs by 0).
fn update_view_history(maps: Option<&mut FeatureMaps>, pose: &CameraPose, coverage: bool) -> (f64, f64) {
    let Some(maps) = maps else { return (0.0, 0.0) };
    maps.update_view(&pose.fov_polygon());
    if coverage {
        maps.view_mean_std()
    } else {
        (0.0, 0.0)
    }
}

/// Writes the observation of the episode's current state (phase at t = k dt, before k
/// advances; neck history from the step before).
fn write_observation(
    cfg: &EnvConfig,
    layout: &ObservationLayout,
    maps: Option<&FeatureMaps>,
    ep: &Episode,
    out: ObservationOut,
) {
    let inputs = ObservationInputs {
        agent: &ep.robots[0],
        heading_sin_cos: ep.agent_heading_sin_cos,
        neck_n: ep.neck.normalised(),
        previous_neck_n: ep.previous_neck_n,
        t_s: f64::from(ep.k) * cfg.dt_s,
        previous_action: ep.previous_action,
        world_model: &ep.world_model,
    };
    layout.write(&cfg.observation, &inputs, out.vec);
    if let (Some(maps), Some(map_out)) = (maps, out.maps) {
        maps.write(&ep.world_model.robots, map_out);
    }
}

impl Episode {
    /// The noisy poses of this step from the true ones (SPEC section 2, "Noise"). Roll and
    /// pitch noise is drawn for the agent only: nothing observes the other robots' sway.
    fn apply_noise(
        &mut self,
        cfg: &EnvConfig,
        orientation_sigma_rad: f64,
        ball: Vector2<f64>,
        robots: &[Pose2; NUM_ROBOTS],
    ) {
        self.true_ball_m = ball;
        for (true_m, truth) in self.true_robots_m.iter_mut().zip(robots) {
            *true_m = truth.position_m;
        }
        let rng = &mut self.rng;
        let sigma_ball = cfg.noise.ball_position_sigma_m;
        self.ball_m = clip_to_field(ball + Vector2::new(normal(rng), normal(rng)) * sigma_ball);
        let sigma_pos = cfg.noise.robot_position_sigma_m;
        for (i, (noisy, truth)) in self.robots.iter_mut().zip(robots).enumerate() {
            let p = clip_to_field(truth.position_m + Vector2::new(normal(rng), normal(rng)) * sigma_pos);
            let (roll_rad, pitch_rad) = if i == 0 {
                (
                    normal(rng) * orientation_sigma_rad,
                    normal(rng) * orientation_sigma_rad,
                )
            } else {
                (0.0, 0.0)
            };
            *noisy = BasePose {
                x_m: p.x,
                y_m: p.y,
                roll_rad,
                pitch_rad,
                yaw_rad: truth.yaw_rad + normal(rng) * orientation_sigma_rad,
            };
        }
    }

    /// Visibility, detections and the world-model update (SPEC sections 4-5, 12.1, 12.5).
    /// Without a detector everything in view is detected at its noisy pose and nothing is
    /// drawn; with one, the draws follow the order of `crate::detection`.
    fn observe(&mut self, camera: &Camera, detector: Option<&Detector>, pose_timing_sigma_s: f64, decay_per_step: f64) {
        let joints_rad = (self.neck.pan_rad, self.neck.tilt_rad);
        let frame = self.robots[0].frame();
        self.agent_heading_sin_cos = frame.heading_sin_cos();
        let timing_pose = match detector {
            Some(_) if pose_timing_sigma_s > 0.0 => {
                let turn_rad = self.timing_turn_rad(pose_timing_sigma_s);
                let (pose, timing) = camera.pose_and_turned(&frame, joints_rad, turn_rad);
                self.camera_pose = pose;
                Some(timing)
            }
            _ => {
                self.camera_pose = camera.pose_in(&frame, joints_rad.0, joints_rad.1);
                None
            }
        };
        // The blur's angular speed, only for the detection model (the thesis profile has none).
        let neck_speed_rad_s = if detector.is_some() { self.neck.speed_rad_s() } else { 0.0 };
        let pose = &self.camera_pose;
        let rng = &mut self.rng;
        let mut detect = |visible: bool, class: ObjectClass, p_m: Vector2<f64>| match (visible, detector) {
            (false, _) => None,
            (true, None) => Some(p_m),
            (true, Some(d)) => d.detect(pose, timing_pose.as_ref(), class, p_m, neck_speed_rad_s, rng),
        };
        self.ball_visible = pose.is_visible(self.ball_m);
        let ball_seen = detect(self.ball_visible, ObjectClass::Ball, self.ball_m);
        self.ball_detected = ball_seen.is_some();
        let mut robots_seen = [None; NUM_OBSERVED_ROBOTS];
        for (slot, &robot) in self.slot_robot.iter().enumerate() {
            let p_m = Vector2::new(self.robots[robot].x_m, self.robots[robot].y_m);
            self.robot_visible[slot] = pose.is_visible(p_m);
            robots_seen[slot] = detect(self.robot_visible[slot], ObjectClass::Robot, p_m);
            self.robot_detected[slot] = robots_seen[slot].is_some();
        }
        let phantom = detector.and_then(|d| d.false_positive(pose, rng));
        self.world_model.ball.update(decay_per_step, ball_seen.or(phantom));
        for (estimate, seen) in self.world_model.robots.iter_mut().zip(robots_seen) {
            estimate.update(decay_per_step, seen);
        }
    }

    /// How far the joint states at this frame's timestamp have the joints turned (SPEC 12.5):
    /// their velocity times a delay drawn from `N(0, sigma^2)`, radians (pan, tilt).
    fn timing_turn_rad(&mut self, sigma_s: f64) -> (f64, f64) {
        let delay_s = normal(&mut self.rng) * sigma_s;
        let [pan_rad_s, tilt_rad_s] = self.neck.velocity_rad_s();
        (pan_rad_s * delay_s, tilt_rad_s * delay_s)
    }

    /// Whether the world model's ball and robot estimates are localised this step (SPEC
    /// section 12.3): confident enough and near the true position.
    fn localised(&self, cfg: &MetricsConfig) -> (bool, usize) {
        let is_localised = |estimate: &Estimate, true_m: Vector2<f64>| {
            estimate.confidence >= cfg.localised_min_confidence
                && (estimate.position_m - true_m).norm() <= cfg.localised_radius_m
        };
        let ball = is_localised(&self.world_model.ball, self.true_ball_m);
        let robots = self
            .slot_robot
            .iter()
            .zip(&self.world_model.robots)
            .filter(|(&robot, estimate)| is_localised(estimate, self.true_robots_m[robot]))
            .count();
        (ball, robots)
    }
}

/// Read-only view of an env's current step.
#[derive(Clone, Copy)]
pub struct EnvView<'a> {
    env: &'a SoccerEnv,
}

impl<'a> EnvView<'a> {
    /// Steps taken in this episode.
    pub fn step_index(&self) -> u32 {
        self.env.episode.k
    }
    /// The camera model.
    pub fn camera(&self) -> &'a Camera {
        &self.env.camera
    }
    /// The camera pose of this step.
    pub fn camera_pose(&self) -> &'a CameraPose {
        &self.env.episode.camera_pose
    }
    /// The (noisy) robot poses; index 0 is the agent.
    pub fn robots(&self) -> &'a [BasePose; NUM_ROBOTS] {
        &self.env.episode.robots
    }
    /// The robot index shown in each observation slot.
    pub fn slot_robot(&self) -> [usize; NUM_OBSERVED_ROBOTS] {
        self.env.episode.slot_robot
    }
    /// The (noisy) ball position, metres.
    pub fn ball_m(&self) -> Vector2<f64> {
        self.env.episode.ball_m
    }
    /// Whether the ball is in view.
    pub fn ball_visible(&self) -> bool {
        self.env.episode.ball_visible
    }
    /// Whether each observation slot's robot is in view.
    pub fn robot_visible(&self) -> [bool; NUM_OBSERVED_ROBOTS] {
        self.env.episode.robot_visible
    }
    /// The world model.
    pub fn world_model(&self) -> &'a WorldModel {
        &self.env.episode.world_model
    }
    /// Neck joints, normalised (pan_n, tilt_n).
    pub fn neck_n(&self) -> (f64, f64) {
        self.env.episode.neck.normalised()
    }
    /// Neck joints, radians (pan, tilt).
    pub fn neck_rad(&self) -> (f64, f64) {
        (self.env.episode.neck.pan_rad, self.env.episode.neck.tilt_rad)
    }
    /// Neck joint velocities at the end of the step, rad/s (pan, tilt).
    pub fn neck_velocity_rad_s(&self) -> [f64; 2] {
        self.env.episode.neck.velocity_rad_s()
    }
    /// The view history grid, when kept.
    pub fn maps(&self) -> Option<&'a FeatureMaps> {
        self.env.maps.as_ref()
    }
    /// The action space kind.
    pub fn action_kind(&self) -> ActionKind {
        self.env.cfg.action.kind
    }
}

#[cfg(test)]
mod tests;
