//! The ROS 2 messages against `rosbags` (`tests/ros2/ros_types.py`, run on the pinned `.msg`
//! definitions): each struct writes the CDR bytes rosbags writes for the same values, reads
//! them back to the same values, and carries the type hash rosbags computes.

use lookout_deploy::ros2::msgs::{
    BallArray, Float64MultiArray, HeadMode, JointCommand, JointState, JointTrajectory, PoseArray, PoseWithCovarianceStamped,
    RobotArray, RosMessage,
};
use lookout_deploy::ros2::rmw_zenoh::{decode, encode};
use serde_json::Value;

use crate::support::manifest_dir;

fn golden() -> Value {
    let path = manifest_dir().join("tests/fixtures/ros2/golden.json");
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn check<M: RosMessage + PartialEq + std::fmt::Debug>(golden: &Value) {
    let case = &golden[M::ros_name()];
    assert_eq!(case["hash"], M::TYPE_HASH, "{}: type hash", M::ros_name());
    let value: M = serde_json::from_value(case["value"].clone()).unwrap();
    let ours = encode(&value).unwrap();
    assert_eq!(hex(&ours), case["cdr_hex"].as_str().unwrap(), "{}: CDR bytes", M::ros_name());
    assert_eq!(decode::<M>(&ours).unwrap(), value, "{}: read back", M::ros_name());
}

#[test]
fn every_message_writes_rosbags_bytes_and_carries_its_hash() {
    let g = golden();
    check::<JointState>(&g);
    check::<PoseWithCovarianceStamped>(&g);
    check::<PoseArray>(&g);
    check::<Float64MultiArray>(&g);
    check::<JointTrajectory>(&g);
    check::<JointCommand>(&g);
    check::<HeadMode>(&g);
    check::<BallArray>(&g);
    check::<RobotArray>(&g);
    assert_eq!(g.as_object().unwrap().len(), 9, "a case without a check");
}
