//! [`RosHead`]: the ROS 2 node's decisions, without any middleware, so tests drive it with
//! scripted inputs and clocks (the transports in `dds` and `zenoh` only move messages).
//!
//! Inputs arrive as plain values, already checked by the profile (finite, known joints and
//! frames): the neck's joints, the robot's field pose, and per camera frame a ball and a robot
//! detection array with the frame's stamp. Topics reach the node in no guaranteed order, so
//! joint states and poses are kept for a moment ([`INPUT_HISTORY`] of each) and a frame is
//! complete when both arrays of its stamp arrived and a joint state and a pose stamped at or
//! after it (or `frame_timeout_s` after its first array, or when a newer frame starts); then,
//! with the joint state and the pose nearest to the frame's stamp:
//!
//! 1. its detections, turned into the field frame with that pose, update the
//!    [`DetectionWorldModel`];
//! 2. if that joint state or pose is more than `stale_after_s` away from the frame, a hold
//!    goal is returned (the measured neck, clamped into the joint range);
//! 3. if the policy is not to act (a head mode outside `head_modes`, or less than 0.9 of a
//!    control period after the last step), nothing is returned;
//! 4. else the observation is built by the sim's [`HeadBridge`] from the snapshot (pose,
//!    measured neck, world model at the frame's stamp), the policy acts, and the goal (radians,
//!    inside the joint range, stamped with the frame's stamp) is returned.
//!
//! A frame stamped at or before the last stepped one, or joint states / poses older than the
//! ones held, are refused (counted and logged, rate-limited). With no frame for
//! `stale_after_s`, [`tick`](RosHead::tick) returns a hold goal every control period. After a
//! hold or a silent head mode the policy restarts its histories, as at an episode start.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use lookout_sim::{BasePose, HeadBridge, ObservationOut, RobotSnapshot};
use nalgebra::{Rotation2, Vector2};
use tracing::warn;

use crate::error::DeployError;
use crate::eval::{action_rng, ActionMode, ActionRng};
use crate::node::GoalStatus;
use crate::policy::Policy;
use crate::ros2::world::{DetectionWorldModel, FrameDetections, RobotDetection};
use crate::spec::EnvSpecLike;

/// The neck's measured joints, simulation convention (pan left positive, tilt down positive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointsIn {
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// Pan, rad.
    pub pan_rad: f64,
    /// Tilt, rad.
    pub tilt_rad: f64,
}

/// The robot's pose in the simulation's field frame (corner origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseIn {
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// The pose.
    pub base: BasePose,
}

/// One detection array of a camera frame, positions relative to the robot's base (x forward,
/// y left, m).
#[derive(Clone, Debug, PartialEq)]
pub enum DetectionsIn {
    /// The ball array: the ball the profile picked, if any.
    Balls(Option<Vector2<f64>>),
    /// The robot array: each robot with the slot its identity names.
    Robots(Vec<(Vector2<f64>, Option<usize>)>),
}

/// A goal for the neck, simulation convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadGoal {
    /// The stamp of the input it answers (the frame's, or the joint states' for a hold), ns.
    pub stamp_ns: i64,
    /// Pan goal, rad.
    pub pan_rad: f64,
    /// Tilt goal, rad.
    pub tilt_rad: f64,
    /// The neck's measured (pan, tilt) when the goal was made, rad.
    pub from_rad: (f64, f64),
    /// Policy goal or hold.
    pub status: GoalStatus,
}

/// Counters of the node's life.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RosHeadStats {
    /// Frames that updated the world model.
    pub frames: u64,
    /// Inputs refused (stale or out of order; the profile counts its own refusals here too).
    pub refused: u64,
    /// Policy goals.
    pub goals: u64,
    /// Hold goals.
    pub holds: u64,
}

/// Logs each kind of complaint at most once per second, with how many there were.
#[derive(Debug, Default)]
pub struct Complaints {
    /// Per kind: when it was last logged, and how many there were.
    last: Vec<(&'static str, Option<Instant>, u64)>,
}

impl Complaints {
    /// Counts `kind` and logs `detail` when its last log is a second old.
    pub fn report(&mut self, kind: &'static str, detail: &dyn std::fmt::Display, now: Instant) {
        let entry = match self.last.iter().position(|(k, _, _)| *k == kind) {
            Some(i) => &mut self.last[i],
            None => {
                self.last.push((kind, None, 0));
                self.last.last_mut().expect("just pushed")
            }
        };
        entry.2 += 1;
        if entry.1.is_none_or(|at| now.saturating_duration_since(at) >= Duration::from_secs(1)) {
            warn!(kind, count = entry.2, "{detail}: holding the head or ignoring the input");
            entry.1 = Some(now);
        }
    }
}

/// Joint states and poses kept to find the ones nearest to a frame.
pub const INPUT_HISTORY: usize = 64;

/// A frame being gathered, its detections still relative to the robot's base.
struct Pending {
    stamp_ns: i64,
    first_seen: Instant,
    ball: Option<Vector2<f64>>,
    robots: Vec<(Vector2<f64>, Option<usize>)>,
    balls_in: bool,
    robots_in: bool,
}

/// Inputs in stamp order, the newest last.
#[derive(Debug)]
struct History<T> {
    items: VecDeque<T>,
}

impl<T: Copy> History<T> {
    fn new() -> Self {
        History { items: VecDeque::with_capacity(INPUT_HISTORY) }
    }

    fn latest(&self) -> Option<T> {
        self.items.back().copied()
    }

    fn push(&mut self, item: T) {
        if self.items.len() == INPUT_HISTORY {
            self.items.pop_front();
        }
        self.items.push_back(item);
    }

    /// The item whose stamp is nearest to `at_ns` (the later one on a tie).
    fn nearest(&self, at_ns: i64, stamp: fn(&T) -> i64) -> Option<T> {
        self.items.iter().rev().min_by_key(|item| (stamp(item) - at_ns).abs()).copied()
    }
}

/// Settings of a [`RosHead`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HeadSettings {
    /// Inputs older than this at a frame (and no frame for this long) hold the head.
    pub stale_after: Duration,
    /// How long a frame waits for its other detection array.
    pub frame_timeout: Duration,
    /// Robot detections farther than this from a slot do not join it, m.
    pub robot_gate_m: f64,
}

/// The node's state between inputs.
pub struct RosHead {
    policy: Policy,
    noise: Option<ActionRng>,
    bridge: HeadBridge,
    obs: Vec<f32>,
    maps: Vec<u8>,
    period_ns: i64,
    settings: HeadSettings,
    world: DetectionWorldModel,
    joints: History<JointsIn>,
    poses: History<PoseIn>,
    pending: Option<Pending>,
    last_frame_ns: Option<i64>,
    last_step_ns: Option<i64>,
    last_frame_at: Option<Instant>,
    last_hold_at: Option<Instant>,
    active: bool,
    /// The policy acted since the last restart of its histories.
    fresh: bool,
    complaints: Complaints,
    stats: RosHeadStats,
}

impl RosHead {
    /// A head running `policy` (loaded for `spec`), its actions picked by `actions`.
    pub fn new(policy: Policy, spec: &EnvSpecLike, settings: HeadSettings, actions: ActionMode) -> Result<Self, DeployError> {
        if let ActionMode::Sampled { .. } = actions {
            policy.sampling_std()?;
        }
        let config = spec.config();
        let bridge = HeadBridge::new(config);
        Ok(RosHead {
            obs: vec![0.0; bridge.layout().dim()],
            maps: vec![0; bridge.map_len()],
            noise: actions.seed().map(|seed| action_rng(seed, 0)),
            period_ns: (config.dt_s * 1e9).round() as i64,
            world: DetectionWorldModel::new(config.world_model.confidence_decay_per_s, settings.robot_gate_m),
            policy,
            bridge,
            settings,
            joints: History::new(),
            poses: History::new(),
            pending: None,
            last_frame_ns: None,
            last_step_ns: None,
            last_frame_at: None,
            last_hold_at: None,
            active: true,
            fresh: true,
            complaints: Complaints::default(),
            stats: RosHeadStats::default(),
        })
    }

    /// The counters so far.
    pub fn stats(&self) -> RosHeadStats {
        self.stats
    }

    /// The control period, from the model's configuration.
    pub fn period(&self) -> Duration {
        Duration::from_nanos(self.period_ns as u64)
    }

    /// Counts and logs an input the profile refused.
    pub fn refuse(&mut self, kind: &'static str, detail: &dyn std::fmt::Display, now: Instant) {
        self.stats.refused += 1;
        self.complaints.report(kind, detail, now);
    }

    /// Sets whether the policy drives the head (bitbots' head modes); a head that becomes
    /// active starts its histories afresh.
    pub fn set_active(&mut self, active: bool) {
        if active && !self.active {
            self.restart();
        }
        self.active = active;
    }

    /// Takes the measured joints; the goal of a frame they completed, if any.
    pub fn on_joints(&mut self, joints: JointsIn, now: Instant) -> Option<HeadGoal> {
        if let Some(held) = self.joints.latest().filter(|held| joints.stamp_ns < held.stamp_ns) {
            self.refuse("out_of_order_joint_states", &format_args!("joint states stamped {} ns before the held ones", held.stamp_ns - joints.stamp_ns), now);
            return None;
        }
        self.joints.push(joints);
        self.complete_if_ready(now)
    }

    /// Takes the robot's pose; the goal of a frame it completed, if any.
    pub fn on_pose(&mut self, pose: PoseIn, now: Instant) -> Option<HeadGoal> {
        if let Some(held) = self.poses.latest().filter(|held| pose.stamp_ns < held.stamp_ns) {
            self.refuse("out_of_order_pose", &format_args!("pose stamped {} ns before the held one", held.stamp_ns - pose.stamp_ns), now);
            return None;
        }
        self.poses.push(pose);
        self.complete_if_ready(now)
    }

    /// Steps the pending frame if it has both arrays and inputs stamped at or after it.
    fn complete_if_ready(&mut self, now: Instant) -> Option<HeadGoal> {
        let pending = self.pending.as_ref()?;
        let after = |stamp: Option<i64>| stamp.is_some_and(|s| s >= pending.stamp_ns);
        let ready = pending.balls_in
            && pending.robots_in
            && after(self.joints.latest().map(|j| j.stamp_ns))
            && after(self.poses.latest().map(|p| p.stamp_ns));
        if ready {
            self.complete(now)
        } else {
            None
        }
    }

    /// Takes a detection array of the frame stamped `stamp_ns`; the goal, when it completed a
    /// frame the policy acts on (or an older pending frame was flushed by it).
    pub fn on_detections(&mut self, stamp_ns: i64, detections: DetectionsIn, now: Instant) -> Option<HeadGoal> {
        if self.last_frame_ns.is_some_and(|last| stamp_ns <= last) {
            let behind = self.last_frame_ns.unwrap_or_default() - stamp_ns;
            self.refuse("out_of_order_frame", &format_args!("detections stamped {behind} ns at or before the last frame"), now);
            return None;
        }
        let mut flushed = None;
        if self.pending.as_ref().is_some_and(|p| p.stamp_ns != stamp_ns) {
            if self.pending.as_ref().is_some_and(|p| stamp_ns < p.stamp_ns) {
                self.refuse("out_of_order_frame", &"detections older than the frame being gathered", now);
                return None;
            }
            flushed = self.complete(now);
        }
        let pending = self.pending.get_or_insert_with(|| Pending {
            stamp_ns,
            first_seen: now,
            ball: None,
            robots: Vec::new(),
            balls_in: false,
            robots_in: false,
        });
        match detections {
            DetectionsIn::Balls(ball) => {
                pending.ball = ball;
                pending.balls_in = true;
            }
            DetectionsIn::Robots(robots) => {
                pending.robots = robots;
                pending.robots_in = true;
            }
        }
        self.complete_if_ready(now).or(flushed)
    }

    /// The goal to publish at `now` without a new input: a frame whose other array did not
    /// come in time, or a hold every control period while no frame comes.
    pub fn tick(&mut self, now: Instant) -> Option<HeadGoal> {
        if self.pending.as_ref().is_some_and(|p| now.saturating_duration_since(p.first_seen) >= self.settings.frame_timeout) {
            return self.complete(now);
        }
        let silent_since = self.last_frame_at?;
        if !self.active || now.saturating_duration_since(silent_since) <= self.settings.stale_after {
            return None;
        }
        if self.last_hold_at.is_some_and(|t| now.saturating_duration_since(t) < self.period()) {
            return None;
        }
        self.complaints.report("no_frames", &format_args!("no camera frame for {:.2} s", now.saturating_duration_since(silent_since).as_secs_f64()), now);
        let joints = self.joints.latest()?;
        Some(self.hold(joints, joints.stamp_ns, now))
    }

    fn restart(&mut self) {
        self.bridge.reset();
        self.fresh = true;
    }

    fn hold(&mut self, joints: JointsIn, stamp_ns: i64, now: Instant) -> HeadGoal {
        self.stats.holds += 1;
        self.last_hold_at = Some(now);
        if !self.fresh {
            self.restart();
        }
        let limits = self.bridge.limits();
        HeadGoal {
            stamp_ns,
            pan_rad: limits.clamp_pan_rad(joints.pan_rad),
            tilt_rad: limits.clamp_tilt_rad(joints.tilt_rad),
            from_rad: (joints.pan_rad, joints.tilt_rad),
            status: GoalStatus::HoldStaleInput,
        }
    }

    /// Steps the pending frame.
    fn complete(&mut self, now: Instant) -> Option<HeadGoal> {
        let frame = self.pending.take()?;
        self.last_frame_ns = Some(frame.stamp_ns);
        self.last_frame_at = Some(now);
        let nearest_joints = self.joints.nearest(frame.stamp_ns, |j| j.stamp_ns);
        let Some(pose) = self.poses.nearest(frame.stamp_ns, |p| p.stamp_ns) else {
            self.refuse("no_pose", &"a frame before any pose", now);
            return None;
        };
        let to_field = |relative: Vector2<f64>| Vector2::new(pose.base.x_m, pose.base.y_m) + Rotation2::new(pose.base.yaw_rad) * relative;
        let detections = FrameDetections {
            ball: frame.ball.map(to_field),
            robots: frame.robots.iter().map(|(relative, slot)| RobotDetection { position_m: to_field(*relative), slot: *slot }).collect(),
        };
        self.world.update(frame.stamp_ns, &detections);
        self.stats.frames += 1;
        let Some(joints) = nearest_joints else {
            self.refuse("no_joint_states", &"a frame before any joint state", now);
            return None;
        };
        let stale = self.settings.stale_after.as_nanos() as i64;
        let (joints_off, pose_off) = ((frame.stamp_ns - joints.stamp_ns).abs(), (frame.stamp_ns - pose.stamp_ns).abs());
        if joints_off > stale || pose_off > stale {
            self.refuse("stale_input", &format_args!("joint states {} ms / pose {} ms away from the frame", joints_off / 1_000_000, pose_off / 1_000_000), now);
            return self.active.then(|| self.hold(joints, frame.stamp_ns, now));
        }
        let too_soon = self.last_step_ns.is_some_and(|last| (frame.stamp_ns - last) * 10 < self.period_ns * 9);
        if !self.active || too_soon {
            return None;
        }
        self.step(frame.stamp_ns, joints, pose)
    }

    /// Observation, policy and goal for the frame stamped `stamp_ns`.
    fn step(&mut self, stamp_ns: i64, joints: JointsIn, pose: PoseIn) -> Option<HeadGoal> {
        let snapshot = RobotSnapshot {
            agent: pose.base,
            neck_pan_rad: joints.pan_rad,
            neck_tilt_rad: joints.tilt_rad,
            world_model: self.world.at(stamp_ns),
        };
        let has_maps = !self.maps.is_empty();
        self.bridge.observe(&snapshot, ObservationOut { vec: &mut self.obs, maps: has_maps.then_some(&mut self.maps[..]) });
        let played = match self.noise.as_mut() {
            Some(rng) => self.policy.act_sampled(&self.obs, &self.maps, rng),
            None => self.policy.act_with_maps(&self.obs, &self.maps),
        };
        let limits = self.bridge.limits();
        let hold = |status| HeadGoal {
            stamp_ns,
            pan_rad: limits.clamp_pan_rad(joints.pan_rad),
            tilt_rad: limits.clamp_tilt_rad(joints.tilt_rad),
            from_rad: (joints.pan_rad, joints.tilt_rad),
            status,
        };
        let action = match played {
            Ok(action) if action.iter().all(|a| a.is_finite()) => action.to_vec(),
            Ok(_) | Err(_) => {
                warn!("the policy gave no finite action: holding the head");
                self.stats.holds += 1;
                return Some(hold(GoalStatus::HoldBadOutput));
            }
        };
        let (pan_rad, tilt_rad) = self.bridge.neck_goal_rad(&snapshot, &action);
        if !(limits.contains_pan_rad(pan_rad) && limits.contains_tilt_rad(tilt_rad)) {
            warn!(pan_rad, tilt_rad, "the neck goal left the joint range: holding the head");
            self.stats.holds += 1;
            return Some(hold(GoalStatus::HoldBadOutput));
        }
        self.bridge.record_action(&action);
        self.fresh = false;
        self.last_step_ns = Some(stamp_ns);
        self.stats.goals += 1;
        Some(HeadGoal {
            stamp_ns,
            pan_rad,
            tilt_rad,
            from_rad: (joints.pan_rad, joints.tilt_rad),
            status: GoalStatus::Active,
        })
    }
}

#[cfg(test)]
mod tests {
    use lookout_sim::Profile;

    use super::*;

    const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/position_history.onnx");
    const MS: i64 = 1_000_000;

    fn spec() -> EnvSpecLike {
        EnvSpecLike::for_preset("position_history", Profile::Thesis).unwrap()
    }

    fn settings() -> HeadSettings {
        HeadSettings {
            stale_after: Duration::from_millis(500),
            frame_timeout: Duration::from_millis(50),
            robot_gate_m: 1.0,
        }
    }

    fn head() -> RosHead {
        RosHead::new(Policy::load(MODEL, &spec()).unwrap(), &spec(), settings(), ActionMode::Mean).unwrap()
    }

    fn inputs(h: &mut RosHead, stamp_ns: i64, now: Instant) -> Option<HeadGoal> {
        let base = BasePose { x_m: 4.0, y_m: 3.0, yaw_rad: 0.5, ..BasePose::default() };
        h.on_joints(JointsIn { stamp_ns, pan_rad: 0.2, tilt_rad: 0.3 }, now).or(h.on_pose(PoseIn { stamp_ns, base }, now))
    }

    fn frame(h: &mut RosHead, stamp_ns: i64, now: Instant) -> Option<HeadGoal> {
        assert_eq!(inputs(h, stamp_ns, now), None, "no frame pending");
        assert_eq!(h.on_detections(stamp_ns, DetectionsIn::Balls(Some(Vector2::new(1.0, 0.0))), now), None, "half a frame");
        h.on_detections(stamp_ns, DetectionsIn::Robots(vec![(Vector2::new(2.0, 1.0), None)]), now)
    }

    #[test]
    fn a_complete_frame_gives_one_goal_stamped_with_it() {
        let mut h = head();
        let t0 = Instant::now();
        let goal = frame(&mut h, 100 * MS, t0).unwrap();
        assert_eq!((goal.status, goal.stamp_ns), (GoalStatus::Active, 100 * MS));
        let limits = h.bridge.limits();
        assert!(limits.contains_pan_rad(goal.pan_rad) && limits.contains_tilt_rad(goal.tilt_rad));
        let wm = h.world.at(100 * MS);
        let ball = Vector2::new(4.0, 3.0) + Rotation2::new(0.5) * Vector2::new(1.0, 0.0);
        assert!((wm.ball.position_m - ball).norm() < 1e-12 && wm.ball.confidence == 1.0);
        assert_eq!(h.stats(), RosHeadStats { frames: 1, goals: 1, ..RosHeadStats::default() });
    }

    #[test]
    fn a_frame_waits_for_its_joint_states_and_pose_and_takes_the_nearest() {
        let mut h = head();
        let t0 = Instant::now();
        frame(&mut h, 100 * MS, t0).unwrap();
        // The arrays of the next frame come before its joint states and pose.
        assert_eq!(h.on_detections(200 * MS, DetectionsIn::Balls(None), t0), None);
        assert_eq!(h.on_detections(200 * MS, DetectionsIn::Robots(vec![]), t0), None);
        h.on_joints(JointsIn { stamp_ns: 190 * MS, pan_rad: 9.0, tilt_rad: 9.0 }, t0);
        let base = BasePose { x_m: 4.0, y_m: 3.0, ..BasePose::default() };
        assert_eq!(h.on_pose(PoseIn { stamp_ns: 200 * MS, base }, t0), None, "joint states before the frame only");
        let goal = h.on_joints(JointsIn { stamp_ns: 201 * MS, pan_rad: -0.1, tilt_rad: 0.4 }, t0).unwrap();
        assert_eq!((goal.from_rad, goal.stamp_ns), ((-0.1, 0.4), 200 * MS), "the joint state nearest the frame");
    }

    #[test]
    fn late_and_early_frames_are_refused_or_not_stepped() {
        let mut h = head();
        let t0 = Instant::now();
        frame(&mut h, 200 * MS, t0).unwrap();
        assert_eq!(h.on_detections(150 * MS, DetectionsIn::Balls(None), t0), None);
        assert_eq!(h.stats().refused, 1, "out of order");
        assert_eq!(frame(&mut h, 250 * MS, t0), None, "half a period later: world model only");
        assert_eq!(h.stats().frames, 2);
        assert!(frame(&mut h, 300 * MS, t0).is_some());
    }

    #[test]
    fn stale_inputs_and_silence_hold_the_measured_neck() {
        let mut h = head();
        let t0 = Instant::now();
        frame(&mut h, 100 * MS, t0).unwrap();
        // Joint states 600 ms older than the frame: it waits for newer ones, then gives up.
        h.on_detections(800 * MS, DetectionsIn::Balls(None), t0);
        assert_eq!(h.on_detections(800 * MS, DetectionsIn::Robots(vec![]), t0), None);
        let hold = h.tick(t0 + Duration::from_millis(60)).unwrap();
        assert_eq!((hold.status, hold.pan_rad, hold.tilt_rad), (GoalStatus::HoldStaleInput, 0.2, 0.3));
        // No frame for more than stale_after: a hold every period, not more often.
        let later = t0 + Duration::from_millis(600);
        assert_eq!(h.tick(later).unwrap().status, GoalStatus::HoldStaleInput);
        assert_eq!(h.tick(later + Duration::from_millis(10)), None);
        assert!(h.tick(later + Duration::from_millis(110)).is_some());
    }

    #[test]
    fn a_half_frame_completes_after_the_timeout_and_inactive_heads_stay_silent() {
        let mut h = head();
        let t0 = Instant::now();
        assert_eq!(inputs(&mut h, 100 * MS, t0), None);
        assert_eq!(h.on_detections(100 * MS, DetectionsIn::Balls(None), t0), None);
        assert_eq!(h.tick(t0 + Duration::from_millis(10)), None);
        assert!(h.tick(t0 + Duration::from_millis(60)).is_some(), "the robot array never came");
        h.set_active(false);
        assert_eq!(frame(&mut h, 300 * MS, t0), None);
        assert_eq!(h.tick(t0 + Duration::from_secs(5)), None, "no holds either");
        h.set_active(true);
        assert_eq!(frame(&mut h, 400 * MS, t0).unwrap().status, GoalStatus::Active);
    }
}
