//! The ROS 2 messages the node reads and writes, as serde structs in the field order of their
//! `.msg` definitions (CDR is that order, aligned), and each type's names and REP-2016 hash.
//!
//! The standard types follow ros2/common_interfaces (Jazzy and Kilted have the same layout and
//! hashes); the teams' types follow the definitions pinned in `deploy/ros2/msg/` (their origin,
//! repository, path and commit, in `deploy/ros2/msg/ORIGIN.md`). `deploy/tests/ros2_golden.rs`
//! checks every struct's CDR bytes and every hash against `rosbags` run on those definitions
//! (`deploy/tests/fixtures/ros2/golden.json`, written by `tests/ros2/golden.py`).

use serde::de::{self, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A ROS 2 message type: its names and its REP-2016 type hash.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> + std::fmt::Debug + Send + 'static {
    /// Package, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type, e.g. `JointState`.
    const NAME: &'static str;
    /// `RIHS01_<sha256>` of the type description (REP-2016).
    const TYPE_HASH: &'static str;

    /// `pkg/msg/Type`, the ROS name.
    fn ros_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// `pkg::msg::dds_::Type_`, the name DDS and `rmw_zenoh` key on.
    fn dds_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }
}

macro_rules! ros_message {
    ($ty:ty, $package:literal, $name:literal, $hash:literal) => {
        impl RosMessage for $ty {
            const PACKAGE: &'static str = $package;
            const NAME: &'static str = $name;
            const TYPE_HASH: &'static str = $hash;
        }
    };
}

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0 to 999,999,999.
    pub nanosec: u32,
}

impl Time {
    /// Nanoseconds since the epoch of the clock.
    pub fn as_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }

    /// The time `ns` nanoseconds after the epoch (seconds saturate at `i32`'s range).
    pub fn from_ns(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        Time {
            sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
}

/// `builtin_interfaces/Duration`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, 0 to 999,999,999.
    pub nanosec: u32,
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was measured.
    pub stamp: Time,
    /// The frame the data is expressed in.
    pub frame_id: String,
}

/// `geometry_msgs/Point`, metres.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `geometry_msgs/Vector3`.
pub type Vector3 = Point;

/// `geometry_msgs/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    /// The identity (the `.msg` default `w = 1`).
    fn default() -> Self {
        Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// The 6 x 6 row-major covariance of `geometry_msgs/PoseWithCovariance` (`float64[36]`: a
/// fixed-size array, no length on the wire).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Covariance([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut tuple = serializer.serialize_tuple(36)?;
        for value in &self.0 {
            tuple.serialize_element(value)?;
        }
        tuple.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Values;
        impl<'de> Visitor<'de> for Values {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64 values")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Covariance, A::Error> {
                let mut out = [0.0; 36];
                for (i, slot) in out.iter_mut().enumerate() {
                    *slot = seq.next_element()?.ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(out))
            }
        }
        deserializer.deserialize_tuple(36, Values)
    }
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Its covariance (x, y, z, rotation about x, y, z).
    pub covariance: Covariance,
}

/// `geometry_msgs/PoseWithCovarianceStamped`: the robot's localisation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovarianceStamped {
    /// Stamp and frame (the map).
    pub header: Header,
    /// The pose.
    pub pose: PoseWithCovariance,
}
ros_message!(
    PoseWithCovarianceStamped,
    "geometry_msgs",
    "PoseWithCovarianceStamped",
    "RIHS01_26432f9803e43727d3c8f668d1fdb3c630f548af631e2f4e31382371bfea3b6e"
);

/// `geometry_msgs/PoseArray`: detections in the `ros2-control` profile.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseArray {
    /// Stamp (the camera frame's) and frame.
    pub header: Header,
    /// The poses.
    pub poses: Vec<Pose>,
}
ros_message!(
    PoseArray,
    "geometry_msgs",
    "PoseArray",
    "RIHS01_af0cc36d190e104d546d168d6b39df04fa4b4ccecf59cb4c9ed328d3d5004aa0"
);

/// `sensor_msgs/JointState`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp of the measurement.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, rad.
    pub position: Vec<f64>,
    /// Velocities, rad/s (may be empty).
    pub velocity: Vec<f64>,
    /// Efforts (may be empty).
    pub effort: Vec<f64>,
}
ros_message!(
    JointState,
    "sensor_msgs",
    "JointState",
    "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
);

/// `std_msgs/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// Label.
    pub label: String,
    /// Size.
    pub size: u32,
    /// Stride.
    pub stride: u32,
}

/// `std_msgs/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// Dimensions.
    pub dim: Vec<MultiArrayDimension>,
    /// Padding before the data.
    pub data_offset: u32,
}

/// `std_msgs/Float64MultiArray`: what `forward_command_controller` takes on `~/commands`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// Layout (empty: a plain vector).
    pub layout: MultiArrayLayout,
    /// The values, one per joint of the controller, in its joint order.
    pub data: Vec<f64>,
}
ros_message!(
    Float64MultiArray,
    "std_msgs",
    "Float64MultiArray",
    "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"
);

/// `trajectory_msgs/JointTrajectoryPoint`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    /// Positions, rad.
    pub positions: Vec<f64>,
    /// Velocities at the point, rad/s.
    pub velocities: Vec<f64>,
    /// Accelerations at the point, rad/s^2.
    pub accelerations: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
    /// When the point is to be reached, from the trajectory's start.
    pub time_from_start: Duration,
}

/// `trajectory_msgs/JointTrajectory`: what `joint_trajectory_controller` takes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Stamp (the start; zero: now).
    pub header: Header,
    /// Joint names.
    pub joint_names: Vec<String>,
    /// The points.
    pub points: Vec<JointTrajectoryPoint>,
}
ros_message!(
    JointTrajectory,
    "trajectory_msgs",
    "JointTrajectory",
    "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e"
);

/// `bitbots_msgs/JointCommand` (bitbots_main since May 2026): motor goals.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointCommand {
    /// Stamp.
    pub header: Header,
    /// Priority mark of the hardware control manager (false for a behaviour).
    pub from_hcm: bool,
    /// Joint names.
    pub joint_names: Vec<String>,
    /// Goal positions, rad.
    pub positions: Vec<f64>,
    /// Speed limits, rad/s (-1: the motor's maximum).
    pub velocities: Vec<f64>,
    /// Acceleration limits, rad/s^2 (-1: the maximum).
    pub accelerations: Vec<f64>,
    /// Torque limits (-1: the maximum).
    pub max_torques: Vec<f64>,
    /// Per-joint proportional gains (empty: the configured default).
    pub kp: Vec<f64>,
    /// Per-joint derivative gains (empty: the configured default).
    pub kd: Vec<f64>,
}
ros_message!(
    JointCommand,
    "bitbots_msgs",
    "JointCommand",
    "RIHS01_aa13d1470dc80635af5eb09b994d4e6722479a6596e7d28a45e8cfe30b0a92ef"
);

/// `bitbots_msgs/HeadMode`: what the body behaviour asks of the head.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeadMode {
    /// One of the `HEAD_MODE_*` values.
    pub head_mode: u8,
}
ros_message!(
    HeadMode,
    "bitbots_msgs",
    "HeadMode",
    "RIHS01_76f32aa83d03a72734104f17ff2393e8a9e1f3f1d9dd7a11899498dcff5598e9"
);

/// `HeadMode.TRACK_BALL`: track the last seen ball.
pub const HEAD_MODE_TRACK_BALL: u8 = 0;
/// `HeadMode.SEARCH_FIELD_FEATURES`: look for all features on the field.
pub const HEAD_MODE_SEARCH_FIELD_FEATURES: u8 = 1;
/// `HeadMode.LOOK_FORWARD`.
pub const HEAD_MODE_LOOK_FORWARD: u8 = 2;
/// `HeadMode.DONT_MOVE`.
pub const HEAD_MODE_DONT_MOVE: u8 = 3;
/// `HeadMode.SEARCH_BALL_PENALTY`.
pub const HEAD_MODE_SEARCH_BALL_PENALTY: u8 = 4;
/// `HeadMode.SEARCH_FRONT`: a pattern only in front of the robot.
pub const HEAD_MODE_SEARCH_FRONT: u8 = 5;

/// `soccer_vision_attribute_msgs/Confidence`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Confidence {
    /// In [0, 1], or -1 (unknown, the default).
    pub confidence: f32,
}

impl Default for Confidence {
    fn default() -> Self {
        Confidence { confidence: -1.0 }
    }
}

/// `soccer_vision_3d_msgs/Ball`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Ball {
    /// Centre of the ball, m, in the array's frame.
    pub center: Point,
    /// The detector's confidence.
    pub confidence: Confidence,
}

/// `soccer_vision_3d_msgs/BallArray`: the balls detected in one camera frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BallArray {
    /// Stamp of the camera frame and the frame of the positions.
    pub header: Header,
    /// The balls.
    pub balls: Vec<Ball>,
}
ros_message!(
    BallArray,
    "soccer_vision_3d_msgs",
    "BallArray",
    "RIHS01_098776c1a1509340074ee1d30b6588b24b5cab8c3b490704e6194cfd3fabc845"
);

/// `vision_msgs/BoundingBox3D`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BoundingBox3D {
    /// Centre pose, m.
    pub center: Pose,
    /// Size, m.
    pub size: Vector3,
}

/// `soccer_vision_attribute_msgs/Robot`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RobotAttributes {
    /// Player number, 0 unknown.
    pub player_number: u8,
    /// `TEAM_*`.
    pub team: u8,
    /// `STATE_*`.
    pub state: u8,
    /// `FACING_*`.
    pub facing: u8,
}

/// `soccer_vision_attribute_msgs/Robot.TEAM_UNKNOWN`.
pub const TEAM_UNKNOWN: u8 = 0;
/// `soccer_vision_attribute_msgs/Robot.TEAM_OWN`.
pub const TEAM_OWN: u8 = 1;
/// `soccer_vision_attribute_msgs/Robot.TEAM_OPPONENT`.
pub const TEAM_OPPONENT: u8 = 2;

/// `soccer_vision_3d_msgs/Robot`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    /// The box around the detected part of the robot.
    pub bb: BoundingBox3D,
    /// Number, team, state, facing.
    pub attributes: RobotAttributes,
    /// The detector's confidence.
    pub confidence: Confidence,
}

/// `soccer_vision_3d_msgs/RobotArray`: the robots detected in one camera frame.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotArray {
    /// Stamp of the camera frame and the frame of the positions.
    pub header: Header,
    /// The robots.
    pub robots: Vec<Robot>,
}
ros_message!(
    RobotArray,
    "soccer_vision_3d_msgs",
    "RobotArray",
    "RIHS01_f1e0bc403cda4241fa3bdf2f500c7176a86ec6d9ee9f70bcc2a24f421a01811f"
);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_ros_and_dds_conventions() {
        assert_eq!(JointCommand::ros_name(), "bitbots_msgs/msg/JointCommand");
        assert_eq!(JointState::dds_name(), "sensor_msgs::msg::dds_::JointState_");
        assert!(BallArray::TYPE_HASH.starts_with("RIHS01_") && BallArray::TYPE_HASH.len() == 71);
    }

    #[test]
    fn time_round_trips_through_nanoseconds() {
        for ns in [0, 1, 999_999_999, 1_000_000_000, 1_766_000_000_123_456_789, -1] {
            assert_eq!(Time::from_ns(ns).as_ns(), ns, "{ns}");
        }
        assert_eq!(Time::from_ns(-1), Time { sec: -1, nanosec: 999_999_999 });
    }
}
