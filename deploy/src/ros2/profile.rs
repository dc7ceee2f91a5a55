//! From a profile's ROS 2 messages to [`RosHead`](crate::ros2::head::RosHead)'s plain inputs,
//! refusing what must not reach it (non-finite numbers, a joint state without the neck's
//! joints, a pose or detections in another frame than the parameters name), and from its goals
//! to the profile's command message.
//!
//! Frames: the localisation pose is in `map_frame` (origin at the field's centre, x towards the
//! opponent goal, as `bitbots_localization`'s map), shifted here by half the field to the
//! simulation's corner origin; detections are in `base_frame` (`base_footprint`, as `soccer_ipm`
//! writes them), x forward, y left, on the ground.

use lookout_sim::{BasePose, FIELD_LENGTH_M, FIELD_WIDTH_M, NUM_OBSERVED_ROBOTS};
use nalgebra::{Quaternion as NaQuaternion, UnitQuaternion, Vector2};

use crate::ros2::head::{DetectionsIn, HeadGoal, JointsIn, PoseIn};
use crate::ros2::interface::{Association, JointLayout, Params};
use crate::ros2::msgs::{
    BallArray, Duration, Float64MultiArray, Header, JointCommand, JointState, JointTrajectory, JointTrajectoryPoint,
    Pose, PoseArray, PoseWithCovarianceStamped, RobotArray, Time,
};

/// Why a message was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum InputError {
    /// A number is NaN or infinite.
    #[error("{0}: a value is not finite")]
    NotFinite(&'static str),
    /// The joint state does not name the neck's joints.
    #[error("joint_states names neither {0:?} nor lists a position for each")]
    JointNames([&'static str; 2]),
    /// The message is in another frame than expected.
    #[error("{what} is in frame {got:?}, expected {expected:?}")]
    Frame {
        /// Which input.
        what: &'static str,
        /// Its frame.
        got: String,
        /// The parameter's frame.
        expected: String,
    },
    /// A quaternion of zero length.
    #[error("{0}: the orientation quaternion has zero length")]
    Orientation(&'static str),
    /// The slot-ordered robot array does not have one pose per slot.
    #[error("robot_detections lists {0} poses, robot_association slots needs {NUM_OBSERVED_ROBOTS}")]
    SlotCount(usize),
}

impl InputError {
    /// A short kind for rate-limited logging.
    pub fn kind(&self) -> &'static str {
        match self {
            InputError::NotFinite(_) => "not_finite",
            InputError::JointNames(_) => "joint_names",
            InputError::Frame { .. } => "unknown_frame",
            InputError::Orientation(_) => "orientation",
            InputError::SlotCount(_) => "slot_count",
        }
    }
}

fn finite(what: &'static str, values: &[f64]) -> Result<(), InputError> {
    values.iter().all(|v| v.is_finite()).then_some(()).ok_or(InputError::NotFinite(what))
}

fn frame(what: &'static str, header: &Header, expected: &str) -> Result<(), InputError> {
    if header.frame_id.trim_start_matches('/') == expected.trim_start_matches('/') {
        Ok(())
    } else {
        Err(InputError::Frame { what, got: header.frame_id.clone(), expected: expected.to_owned() })
    }
}

/// The neck's joints of a joint state, in the simulation's convention.
pub fn joints(msg: &JointState, layout: JointLayout) -> Result<JointsIn, InputError> {
    let names = layout.names();
    let position = |name: &str| {
        let i = msg.name.iter().position(|n| n == name)?;
        msg.position.get(i).copied()
    };
    let (Some(pan), Some(tilt)) = (position(names[0]), position(names[1])) else {
        return Err(InputError::JointNames(names));
    };
    finite("joint_states", &[pan, tilt])?;
    Ok(JointsIn { stamp_ns: msg.header.stamp.as_ns(), pan_rad: pan, tilt_rad: tilt * layout.tilt_sign() })
}

fn unit(what: &'static str, q: &crate::ros2::msgs::Quaternion) -> Result<UnitQuaternion<f64>, InputError> {
    finite(what, &[q.x, q.y, q.z, q.w])?;
    let q = NaQuaternion::new(q.w, q.x, q.y, q.z);
    if q.norm() < 1e-9 {
        return Err(InputError::Orientation(what));
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

/// The robot's pose in the simulation's field frame.
pub fn pose(msg: &PoseWithCovarianceStamped, params: &Params) -> Result<PoseIn, InputError> {
    frame("pose", &msg.header, &params.map_frame)?;
    let p = &msg.pose.pose;
    finite("pose", &[p.position.x, p.position.y])?;
    let (roll_rad, pitch_rad, yaw_rad) = unit("pose", &p.orientation)?.euler_angles();
    Ok(PoseIn {
        stamp_ns: msg.header.stamp.as_ns(),
        base: BasePose {
            x_m: p.position.x + FIELD_LENGTH_M / 2.0,
            y_m: p.position.y + FIELD_WIDTH_M / 2.0,
            roll_rad,
            pitch_rad,
            yaw_rad,
        },
    })
}

fn ground(what: &'static str, x: f64, y: f64) -> Result<Vector2<f64>, InputError> {
    finite(what, &[x, y])?;
    Ok(Vector2::new(x, y))
}

/// A `soccer_vision_3d_msgs/BallArray`: its most confident ball.
pub fn bitbots_balls(msg: &BallArray, params: &Params) -> Result<(i64, DetectionsIn), InputError> {
    frame("balls_relative", &msg.header, &params.base_frame)?;
    let mut best: Option<(f32, Vector2<f64>)> = None;
    for ball in &msg.balls {
        let at = ground("balls_relative", ball.center.x, ball.center.y)?;
        let confidence = ball.confidence.confidence;
        if !confidence.is_finite() {
            return Err(InputError::NotFinite("balls_relative"));
        }
        if best.is_none_or(|(c, _)| confidence > c) {
            best = Some((confidence, at));
        }
    }
    Ok((msg.header.stamp.as_ns(), DetectionsIn::Balls(best.map(|(_, at)| at))))
}

/// A `soccer_vision_3d_msgs/RobotArray`: each robot at its box's centre, with the slot
/// `robot_ids` gives its (team, number).
pub fn bitbots_robots(msg: &RobotArray, params: &Params) -> Result<(i64, DetectionsIn), InputError> {
    frame("robots_relative", &msg.header, &params.base_frame)?;
    let robots = msg
        .robots
        .iter()
        .map(|r| {
            let at = ground("robots_relative", r.bb.center.position.x, r.bb.center.position.y)?;
            let id = (r.attributes.team, r.attributes.player_number);
            Ok((at, params.robot_ids.iter().position(|known| *known == id)))
        })
        .collect::<Result<_, _>>()?;
    Ok((msg.header.stamp.as_ns(), DetectionsIn::Robots(robots)))
}

/// A `geometry_msgs/PoseArray` of balls: its first pose.
pub fn pose_balls(msg: &PoseArray, params: &Params) -> Result<(i64, DetectionsIn), InputError> {
    frame("ball_detections", &msg.header, &params.base_frame)?;
    let ball = match msg.poses.first() {
        Some(p) => Some(ground("ball_detections", p.position.x, p.position.y)?),
        None => None,
    };
    Ok((msg.header.stamp.as_ns(), DetectionsIn::Balls(ball)))
}

fn absent(pose: &Pose) -> bool {
    let q = pose.orientation;
    [q.x, q.y, q.z, q.w] == [0.0; 4]
}

/// A `geometry_msgs/PoseArray` of robots, by position or slot-ordered (`robot_association`).
pub fn pose_robots(msg: &PoseArray, params: &Params) -> Result<(i64, DetectionsIn), InputError> {
    frame("robot_detections", &msg.header, &params.base_frame)?;
    let slots = params.association == Association::Slots;
    if slots && msg.poses.len() != NUM_OBSERVED_ROBOTS {
        return Err(InputError::SlotCount(msg.poses.len()));
    }
    let mut robots = Vec::new();
    for (i, p) in msg.poses.iter().enumerate() {
        if slots && absent(p) {
            continue;
        }
        robots.push((ground("robot_detections", p.position.x, p.position.y)?, slots.then_some(i)));
    }
    Ok((msg.header.stamp.as_ns(), DetectionsIn::Robots(robots)))
}

/// The limits a goal carries where its message has fields for them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GoalLimits {
    /// Joint speed limit, rad/s (the model's `joints.max_speed_rad_s`).
    pub max_speed_rad_s: f64,
    /// Joint acceleration limit, rad/s^2.
    pub max_acceleration_rad_s2: f64,
    /// bitbots: `max_torques`.
    pub max_torque: f64,
}

fn positions(goal: &HeadGoal, layout: JointLayout) -> Vec<f64> {
    vec![goal.pan_rad, goal.tilt_rad * layout.tilt_sign()]
}

/// `bitbots_msgs/JointCommand` for `head_motor_goals`.
pub fn joint_command(goal: &HeadGoal, layout: JointLayout, limits: GoalLimits) -> JointCommand {
    JointCommand {
        header: Header { stamp: Time::from_ns(goal.stamp_ns), frame_id: String::new() },
        from_hcm: false,
        joint_names: layout.names().iter().map(|n| (*n).to_owned()).collect(),
        positions: positions(goal, layout),
        velocities: vec![limits.max_speed_rad_s; 2],
        accelerations: vec![limits.max_acceleration_rad_s2; 2],
        max_torques: vec![limits.max_torque; 2],
        kp: Vec::new(),
        kd: Vec::new(),
    }
}

/// `std_msgs/Float64MultiArray` `[pan, tilt]` for a `forward_command_controller`.
pub fn forward_command(goal: &HeadGoal, layout: JointLayout) -> Float64MultiArray {
    Float64MultiArray { data: positions(goal, layout), ..Float64MultiArray::default() }
}

/// The shortest time to move `distance_rad` from rest to rest under the speed and acceleration
/// limits (the trapezoidal or, for short moves, triangular profile), s.
pub fn move_time_s(distance_rad: f64, limits: GoalLimits) -> f64 {
    let (v, a) = (limits.max_speed_rad_s, limits.max_acceleration_rad_s2);
    let d = distance_rad.abs();
    if d <= v * v / a {
        2.0 * (d / a).sqrt()
    } else {
        d / v + v / a
    }
}

/// A one-point `trajectory_msgs/JointTrajectory` reaching the goal at rest, in the time the
/// limits allow from the measured neck; its stamp is zero (the controller starts it on
/// arrival).
pub fn trajectory(goal: &HeadGoal, layout: JointLayout, limits: GoalLimits) -> JointTrajectory {
    let t = move_time_s(goal.pan_rad - goal.from_rad.0, limits).max(move_time_s(goal.tilt_rad - goal.from_rad.1, limits));
    let ns = (t * 1e9).round() as i64;
    JointTrajectory {
        header: Header::default(),
        joint_names: layout.names().iter().map(|n| (*n).to_owned()).collect(),
        points: vec![JointTrajectoryPoint {
            positions: positions(goal, layout),
            velocities: vec![0.0; 2],
            time_from_start: Duration { sec: (ns / 1_000_000_000) as i32, nanosec: (ns % 1_000_000_000) as u32 },
            ..JointTrajectoryPoint::default()
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::GoalStatus;
    use crate::ros2::msgs::{Ball, Confidence, Point, PoseWithCovariance, Quaternion, Robot, RobotAttributes, TEAM_OPPONENT};

    fn header(frame: &str) -> Header {
        Header { stamp: Time { sec: 3, nanosec: 5 }, frame_id: frame.into() }
    }

    #[test]
    fn joint_states_map_to_pan_and_down_positive_tilt() {
        let msg = JointState { name: vec!["x".into(), "HeadTilt".into(), "HeadPan".into()], position: vec![9.0, -0.4, 0.1], ..JointState::default() };
        let j = joints(&msg, JointLayout::PanTilt).unwrap();
        assert_eq!((j.pan_rad, j.tilt_rad), (0.1, 0.4));
        assert_eq!(joints(&msg, JointLayout::YawPitch), Err(InputError::JointNames(["head_yaw_joint", "head_pitch_joint"])));
        let nan = JointState { name: vec!["head_yaw_joint".into(), "head_pitch_joint".into()], position: vec![f64::NAN, 0.0], ..JointState::default() };
        assert_eq!(joints(&nan, JointLayout::YawPitch).unwrap_err().kind(), "not_finite");
        let short = JointState { name: vec!["head_yaw_joint".into(), "head_pitch_joint".into()], position: vec![0.0], ..JointState::default() };
        assert!(joints(&short, JointLayout::YawPitch).is_err());
    }

    #[test]
    fn the_map_pose_moves_to_the_corner_origin_and_other_frames_are_refused() {
        let half = std::f64::consts::FRAC_PI_4;
        let mut msg = PoseWithCovarianceStamped { header: header("map"), pose: PoseWithCovariance::default() };
        msg.pose.pose.position = Point { x: 1.0, y: -2.0, z: 0.0 };
        msg.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() };
        let p = pose(&msg, &Params::default()).unwrap();
        assert!((p.base.x_m - 5.5).abs() < 1e-12 && (p.base.y_m - 1.0).abs() < 1e-12);
        assert!((p.base.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(p.stamp_ns, 3_000_000_005);
        msg.header.frame_id = "odom".into();
        assert_eq!(pose(&msg, &Params::default()).unwrap_err().kind(), "unknown_frame");
        msg.header.frame_id = "map".into();
        msg.pose.pose.orientation = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 };
        assert_eq!(pose(&msg, &Params::default()).unwrap_err().kind(), "orientation");
    }

    #[test]
    fn detections_pick_the_ball_and_the_robot_slots() {
        let params = Params { robot_ids: vec![(TEAM_OPPONENT, 3)], ..Params::default() };
        let ball = |x: f64, c: f32| Ball { center: Point { x, y: 0.0, z: 0.0 }, confidence: Confidence { confidence: c } };
        let balls = BallArray { header: header("base_footprint"), balls: vec![ball(1.0, 0.2), ball(2.0, 0.9)] };
        assert_eq!(bitbots_balls(&balls, &params).unwrap().1, DetectionsIn::Balls(Some(Vector2::new(2.0, 0.0))));
        let mut robot = Robot { attributes: RobotAttributes { team: TEAM_OPPONENT, player_number: 3, ..RobotAttributes::default() }, ..Robot::default() };
        robot.bb.center.position = Point { x: 1.5, y: -0.5, z: 0.3 };
        let robots = RobotArray { header: header("base_footprint"), robots: vec![robot, Robot::default()] };
        let DetectionsIn::Robots(r) = bitbots_robots(&robots, &params).unwrap().1 else { panic!() };
        assert_eq!(r, vec![(Vector2::new(1.5, -0.5), Some(0)), (Vector2::zeros(), None)]);
        let slots = Params { association: Association::Slots, ..Params::default() };
        let seen = Pose::default();
        let gone = Pose { orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 0.0 }, ..Pose::default() };
        let array = PoseArray { header: header("base_footprint"), poses: vec![gone, seen, gone] };
        assert_eq!(pose_robots(&array, &slots).unwrap().1, DetectionsIn::Robots(vec![(Vector2::zeros(), Some(1))]));
        assert_eq!(pose_robots(&PoseArray { header: header("base_footprint"), poses: vec![seen] }, &slots).unwrap_err().kind(), "slot_count");
        assert_eq!(pose_balls(&PoseArray { header: header("camera"), poses: vec![] }, &slots).unwrap_err().kind(), "unknown_frame");
    }

    #[test]
    fn goals_carry_the_limits_their_messages_have_fields_for() {
        let limits = GoalLimits { max_speed_rad_s: 8.17, max_acceleration_rad_s2: 14.0, max_torque: 10.0 };
        let goal = HeadGoal { stamp_ns: 7_000_000_001, pan_rad: 0.5, tilt_rad: 0.2, from_rad: (0.0, 0.2), status: GoalStatus::Active };
        let cmd = joint_command(&goal, JointLayout::PanTilt, limits);
        assert_eq!((cmd.positions, cmd.velocities, cmd.accelerations), (vec![0.5, -0.2], vec![8.17; 2], vec![14.0; 2]));
        assert_eq!((cmd.joint_names[0].as_str(), cmd.header.stamp), ("HeadPan", Time { sec: 7, nanosec: 1 }));
        assert_eq!(forward_command(&goal, JointLayout::YawPitch).data, vec![0.5, 0.2]);
        // 0.5 rad < v^2/a = 4.77 rad: a triangle, 2 sqrt(0.5 / 14) s.
        let t = trajectory(&goal, JointLayout::YawPitch, limits).points[0].time_from_start;
        assert_eq!(i64::from(t.sec) * 1_000_000_000 + i64::from(t.nanosec), (2.0 * (0.5f64 / 14.0).sqrt() * 1e9).round() as i64);
        assert!((move_time_s(10.0, limits) - (10.0 / 8.17 + 8.17 / 14.0)).abs() < 1e-12);
    }
}
