//! The node's interface as data: each profile's topics (default name, type, direction, QoS
//! depth) and every parameter with its default, in one place. `docs/ros2.md` documents this
//! table; `--ros-args` remaps the names and sets the parameters.
//!
//! Names and QoS follow the teams' sources (bitbots_main 8ad6ddd6): `bitbots_head_mover`
//! subscribes `head_mode` (depth 10) and `joint_states` (depth 1) and publishes
//! `head_motor_goals` (depth 10); `soccer_ipm` publishes `balls_relative` / `robots_relative` in
//! `base_footprint` (depth 10); `bitbots_localization` publishes `pose_with_covariance` in `map`
//! (depth 1). Every topic is reliable and volatile, rclcpp's default. ros2_controllers take
//! `~/commands` (`forward_command_controller`) and `~/joint_trajectory`
//! (`joint_trajectory_controller`) with the system default QoS, which a reliable, volatile
//! publisher matches.

use std::collections::BTreeMap;

use serde_yaml::Value;

use crate::ros2::msgs::{HEAD_MODE_SEARCH_FIELD_FEATURES, HEAD_MODE_TRACK_BALL};

/// Which robot stack the node speaks to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Ros2Profile {
    /// The Hamburg Bit-Bots: soccer_vision_3d detections, `bitbots_msgs` head mode and goals.
    Bitbots,
    /// Any ros2_control robot: `geometry_msgs` detections and pose, controller commands out.
    #[value(name = "ros2-control")]
    Ros2Control,
}

/// The message a topic carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TopicType {
    /// `sensor_msgs/JointState`.
    JointState,
    /// `geometry_msgs/PoseWithCovarianceStamped`.
    PoseWithCovarianceStamped,
    /// `geometry_msgs/PoseArray`.
    PoseArray,
    /// `soccer_vision_3d_msgs/BallArray`.
    BallArray,
    /// `soccer_vision_3d_msgs/RobotArray`.
    RobotArray,
    /// `bitbots_msgs/HeadMode`.
    HeadMode,
    /// `bitbots_msgs/JointCommand`.
    JointCommand,
    /// `std_msgs/Float64MultiArray`.
    Float64MultiArray,
    /// `trajectory_msgs/JointTrajectory`.
    JointTrajectory,
}

/// What a topic is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The neck's measured joints.
    JointStates,
    /// The robot's field pose.
    Localisation,
    /// Ball detections of a camera frame.
    Balls,
    /// Robot detections of a camera frame.
    Robots,
    /// The body behaviour's head mode.
    HeadMode,
    /// The head goals (output).
    Goals,
}

/// One topic of a profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TopicSpec {
    /// What it is for.
    pub role: Role,
    /// Default name (relative: resolved in the node's namespace, then remapped).
    pub name: &'static str,
    /// Its message.
    pub ty: TopicType,
    /// Keep-last history depth.
    pub depth: usize,
}

const fn topic(role: Role, name: &'static str, ty: TopicType, depth: usize) -> TopicSpec {
    TopicSpec { role, name, ty, depth }
}

/// The default node name (`__node:=` renames it).
pub const NODE_NAME: &str = "lookout_head";

/// The topics of `profile` with `command` (ros2-control's output), inputs first.
pub fn topics(profile: Ros2Profile, command: Command) -> Vec<TopicSpec> {
    match profile {
        Ros2Profile::Bitbots => vec![
            topic(Role::JointStates, "joint_states", TopicType::JointState, 1),
            topic(Role::Localisation, "pose_with_covariance", TopicType::PoseWithCovarianceStamped, 1),
            topic(Role::Balls, "balls_relative", TopicType::BallArray, 10),
            topic(Role::Robots, "robots_relative", TopicType::RobotArray, 10),
            topic(Role::HeadMode, "head_mode", TopicType::HeadMode, 10),
            topic(Role::Goals, "head_motor_goals", TopicType::JointCommand, 10),
        ],
        Ros2Profile::Ros2Control => vec![
            topic(Role::JointStates, "joint_states", TopicType::JointState, 1),
            topic(Role::Localisation, "pose", TopicType::PoseWithCovarianceStamped, 1),
            topic(Role::Balls, "ball_detections", TopicType::PoseArray, 10),
            topic(Role::Robots, "robot_detections", TopicType::PoseArray, 10),
            match command {
                Command::Forward => topic(Role::Goals, "forward_position_controller/commands", TopicType::Float64MultiArray, 10),
                Command::Trajectory => topic(Role::Goals, "joint_trajectory_controller/joint_trajectory", TopicType::JointTrajectory, 10),
            },
        ],
    }
}

/// The neck's joint names and how their angles relate to the simulation's pan (left positive)
/// and tilt (down positive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointLayout {
    /// `head_yaw_joint` / `head_pitch_joint` (Bit-Bots since April 2026, the Pi Plus URDF:
    /// yaw axis +z, pitch axis +y, so pitch is positive down).
    YawPitch,
    /// `HeadPan` / `HeadTilt` (the Wolfgang-OP URDF the thesis used: HeadTilt is negative down).
    PanTilt,
}

impl JointLayout {
    /// (pan joint, tilt joint).
    pub fn names(self) -> [&'static str; 2] {
        match self {
            JointLayout::YawPitch => ["head_yaw_joint", "head_pitch_joint"],
            JointLayout::PanTilt => ["HeadPan", "HeadTilt"],
        }
    }

    /// The tilt joint's angle per radian of simulation tilt (down positive).
    pub fn tilt_sign(self) -> f64 {
        match self {
            JointLayout::YawPitch => 1.0,
            JointLayout::PanTilt => -1.0,
        }
    }

    fn parse(text: &str) -> Option<Self> {
        match text {
            "yaw_pitch" => Some(JointLayout::YawPitch),
            "pan_tilt" => Some(JointLayout::PanTilt),
            _ => None,
        }
    }
}

/// What the `ros2-control` profile publishes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    /// `std_msgs/Float64MultiArray` `[pan, tilt]` for a `forward_command_controller`.
    Forward,
    /// A one-point `trajectory_msgs/JointTrajectory` for a `joint_trajectory_controller`.
    Trajectory,
}

/// How robot detections find their world-model slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Association {
    /// By identity when the detection has one (`robot_ids`), else the nearest slot's last-seen
    /// position within `robot_gate_m`, else the stalest slot.
    Nearest,
    /// `ros2-control` only: the array always lists one pose per slot, in slot order; a pose whose
    /// orientation quaternion is all zero marks a robot not detected in this frame.
    Slots,
}

/// The node's parameters (`-p`, `--params-file`), with their defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct Params {
    /// `joint_layout`: `yaw_pitch` (default) or `pan_tilt`.
    pub joint_layout: JointLayout,
    /// `head_modes` (bitbots): the `HeadMode` values in which the policy drives the head.
    /// Default `[0, 1]` (TRACK_BALL, SEARCH_FIELD_FEATURES).
    pub head_modes: Vec<u8>,
    /// `robot_ids` (bitbots): slot i of the world model is the robot `robot_ids[i]`, written
    /// `own:<number>` or `opponent:<number>`. Default empty (association by position).
    pub robot_ids: Vec<(u8, u8)>,
    /// `robot_association` (ros2-control): `nearest` (default) or `slots`.
    pub association: Association,
    /// `robot_gate_m`: the farthest a detection may lie from a slot's last-seen position to
    /// join it, m. Default 1.0.
    pub robot_gate_m: f64,
    /// `map_frame`: the frame of the localisation pose; its origin is the field's centre, x
    /// towards the opponent goal. Default `map`.
    pub map_frame: String,
    /// `base_frame`: the frame of the detections. Default `base_footprint`.
    pub base_frame: String,
    /// `stale_after_s`: hold the head when the joint states or the pose are older than this
    /// at a frame, or no frame came for this long, s. Default 0.5.
    pub stale_after_s: f64,
    /// `frame_timeout_s`: how long a frame waits for its other detection array, s. Default 0.05.
    pub frame_timeout_s: f64,
    /// `max_acceleration_rad_s2`: the neck's acceleration limit put into the goals, rad/s^2.
    /// Default (`None`): the model's `head.max_acceleration_rad_s2` (14, the Bit-Bots head
    /// mover's `max_acceleration_yaw` / `_pitch`).
    pub max_acceleration_rad_s2: Option<f64>,
    /// `max_torque` (bitbots): `max_torques` of the goals. Default 10 (the head mover's).
    pub max_torque: f64,
    /// `command` (ros2-control): `forward` (default) or `trajectory`.
    pub command: Command,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            joint_layout: JointLayout::YawPitch,
            head_modes: vec![HEAD_MODE_TRACK_BALL, HEAD_MODE_SEARCH_FIELD_FEATURES],
            robot_ids: Vec::new(),
            association: Association::Nearest,
            robot_gate_m: 1.0,
            map_frame: "map".into(),
            base_frame: "base_footprint".into(),
            stale_after_s: 0.5,
            frame_timeout_s: 0.05,
            max_acceleration_rad_s2: None,
            max_torque: 10.0,
            command: Command::Forward,
        }
    }
}

/// A parameter that does not exist or has a bad value, named.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("parameter {name}: {problem}")]
pub struct ParamError {
    /// The parameter.
    pub name: String,
    /// What is wrong.
    pub problem: String,
}

fn bad(name: &str, problem: impl Into<String>) -> ParamError {
    ParamError {
        name: name.to_owned(),
        problem: problem.into(),
    }
}

fn positive(name: &str, value: &Value) -> Result<f64, ParamError> {
    match value.as_f64() {
        Some(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(bad(name, format!("{value:?} is not a number > 0"))),
    }
}

fn string<'a>(name: &str, value: &'a Value) -> Result<&'a str, ParamError> {
    value.as_str().ok_or_else(|| bad(name, format!("{value:?} is not a string")))
}

fn list<'a>(name: &str, value: &'a Value) -> Result<&'a [Value], ParamError> {
    value
        .as_sequence()
        .map(Vec::as_slice)
        .ok_or_else(|| bad(name, format!("{value:?} is not a list")))
}

/// `own:2` -> (TEAM_OWN, 2).
fn robot_id(name: &str, value: &Value) -> Result<(u8, u8), ParamError> {
    use crate::ros2::msgs::{TEAM_OPPONENT, TEAM_OWN};
    let text = string(name, value)?;
    let parsed = text.split_once(':').and_then(|(team, number)| {
        let team = match team {
            "own" => TEAM_OWN,
            "opponent" => TEAM_OPPONENT,
            _ => return None,
        };
        number.parse::<u8>().ok().filter(|n| *n > 0).map(|n| (team, n))
    });
    parsed.ok_or_else(|| bad(name, format!("{text:?}: write own:<number> or opponent:<number>, number 1 to 255")))
}

impl Params {
    /// The defaults with `given` applied; an unknown name or a bad value is an error.
    pub fn from_values(given: &BTreeMap<String, Value>) -> Result<Self, ParamError> {
        let mut p = Params::default();
        for (name, value) in given {
            let n = name.as_str();
            match n {
                "joint_layout" => {
                    p.joint_layout = JointLayout::parse(string(n, value)?).ok_or_else(|| bad(n, "yaw_pitch or pan_tilt"))?;
                }
                "head_modes" => {
                    p.head_modes = list(n, value)?
                        .iter()
                        .map(|v| v.as_u64().and_then(|m| u8::try_from(m).ok()).ok_or_else(|| bad(n, format!("{v:?} is not a head mode 0-255"))))
                        .collect::<Result<_, _>>()?;
                }
                "robot_ids" => {
                    let ids: Vec<(u8, u8)> = list(n, value)?.iter().map(|v| robot_id(n, v)).collect::<Result<_, _>>()?;
                    if ids.len() > lookout_sim::NUM_OBSERVED_ROBOTS {
                        return Err(bad(n, format!("{} ids for {} slots", ids.len(), lookout_sim::NUM_OBSERVED_ROBOTS)));
                    }
                    p.robot_ids = ids;
                }
                "robot_association" => {
                    p.association = match string(n, value)? {
                        "nearest" => Association::Nearest,
                        "slots" => Association::Slots,
                        other => return Err(bad(n, format!("{other:?}: nearest or slots"))),
                    };
                }
                "robot_gate_m" => p.robot_gate_m = positive(n, value)?,
                "map_frame" => p.map_frame = string(n, value)?.to_owned(),
                "base_frame" => p.base_frame = string(n, value)?.to_owned(),
                "stale_after_s" => p.stale_after_s = positive(n, value)?,
                "frame_timeout_s" => p.frame_timeout_s = positive(n, value)?,
                "max_acceleration_rad_s2" => p.max_acceleration_rad_s2 = Some(positive(n, value)?),
                "max_torque" => p.max_torque = positive(n, value)?,
                "command" => {
                    p.command = match string(n, value)? {
                        "forward" => Command::Forward,
                        "trajectory" => Command::Trajectory,
                        other => return Err(bad(n, format!("{other:?}: forward or trajectory"))),
                    };
                }
                "use_sim_time" => {}
                _ => return Err(bad(n, "no such parameter (see docs/ros2.md)")),
            }
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(yaml: &str) -> BTreeMap<String, Value> {
        serde_yaml::from_str(yaml).unwrap()
    }

    #[test]
    fn defaults_and_overrides() {
        assert_eq!(Params::from_values(&BTreeMap::new()).unwrap(), Params::default());
        let p = Params::from_values(&values(
            "joint_layout: pan_tilt\nhead_modes: [0, 5]\nrobot_ids: ['own:2', 'opponent:1']\ncommand: trajectory\nrobot_association: slots\n",
        ))
        .unwrap();
        assert_eq!((p.joint_layout, p.head_modes.as_slice()), (JointLayout::PanTilt, &[0, 5][..]));
        assert_eq!(p.robot_ids, vec![(1, 2), (2, 1)]);
        assert_eq!((p.command, p.association), (Command::Trajectory, Association::Slots));
    }

    #[test]
    fn bad_parameters_are_named() {
        for (yaml, name) in [
            ("joint_layout: wolfgang", "joint_layout"),
            ("stale_after_s: -1", "stale_after_s"),
            ("robot_ids: ['red:1']", "robot_ids"),
            ("head_modes: [300]", "head_modes"),
            ("speed: 3", "speed"),
        ] {
            assert_eq!(Params::from_values(&values(yaml)).unwrap_err().name, name, "{yaml}");
        }
    }

    #[test]
    fn each_profile_has_one_goal_topic_after_its_inputs() {
        for (profile, command) in [(Ros2Profile::Bitbots, Command::Forward), (Ros2Profile::Ros2Control, Command::Trajectory)] {
            let t = topics(profile, command);
            assert_eq!(t.iter().filter(|t| t.role == Role::Goals).count(), 1);
            assert_eq!(t.last().unwrap().role, Role::Goals);
        }
    }
}
