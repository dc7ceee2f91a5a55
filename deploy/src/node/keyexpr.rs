//! The head-behaviour node's key expressions, under the `lookout/<ns>/` root of every lookout
//! key ([`lookout_proto::keyexpr`]):
//!
//! | function        | key expression                                 |
//! |-----------------|------------------------------------------------|
//! | [`robot_state`] | `lookout/<ns>/robot/<rid>/state` (pub/sub)     |
//! | [`neck_goal`]   | `lookout/<ns>/robot/<rid>/neck_goal` (pub/sub) |
//!
//! `<ns>` and `<rid>` (the robot's id) must pass [`lookout_proto::validate_segment`]
//! ([`NodeSettings::new`](super::NodeSettings::new) checks them).

use lookout_proto::keyexpr::ROOT;

/// `lookout/<ns>/robot/<rid>/state`: where a robot publishes its
/// [`RobotState`](super::RobotState) for the head-behaviour node; `<rid>` is the robot's id.
pub fn robot_state(ns: &str, robot_id: &str) -> String {
    format!("{ROOT}/{ns}/robot/{robot_id}/state")
}

/// `lookout/<ns>/robot/<rid>/neck_goal`: where the head-behaviour node publishes its
/// [`NeckGoal`](super::NeckGoal)s for robot `<rid>`.
pub fn neck_goal(ns: &str, robot_id: &str) -> String {
    format!("{ROOT}/{ns}/robot/{robot_id}/neck_goal")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_sit_under_the_robot() {
        assert_eq!(robot_state("ns", "r1"), "lookout/ns/robot/r1/state");
        assert_eq!(neck_goal("ns", "r1"), "lookout/ns/robot/r1/neck_goal");
    }
}
