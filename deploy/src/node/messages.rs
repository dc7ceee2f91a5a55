//! The head-behaviour node's messages: the robot state it reads ([`RobotState`], on
//! [`keyexpr::robot_state`](super::keyexpr::robot_state)) and the neck joint goals it publishes
//! ([`NeckGoal`], on [`keyexpr::neck_goal`](super::keyexpr::neck_goal)). They travel as
//! `lookout_proto` messages (the same header and encoding) of the kinds that protocol keeps
//! for a deployment node: [`MessageKind::NodeInput`] and [`MessageKind::NodeOutput`].
//!
//! Frames and units follow the simulation (`sim-server/sim/src/field.rs`): field frame with the
//! origin in a corner, x along the 9 m length, y along the 6 m width, metres; yaw about +z,
//! radians, 0 = facing +x; pan positive to the left, tilt positive down, radians. Timestamps
//! are the sender's clock in seconds; the node judges staleness by its own receive time, so
//! the clocks need not agree.

use lookout_proto::{Message, MessageKind};
use serde::{Deserialize, Serialize};

/// The robot's base pose in the field frame, from its localisation (the simulation's
/// `lookout_sim::BasePose` once the node has checked it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LocalisedPose {
    /// Position x, metres.
    pub x_m: f64,
    /// Position y, metres.
    pub y_m: f64,
    /// Heading about the field z axis, radians (0 = facing +x).
    pub yaw_rad: f64,
    /// Roll of the torso about the base x axis, radians (0 when unknown).
    pub roll_rad: f64,
    /// Pitch of the torso about the base y axis, radians (0 when unknown).
    pub pitch_rad: f64,
}

/// One world-model estimate of an object on the field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObjectEstimate {
    /// Estimated position x, metres.
    pub x_m: f64,
    /// Estimated position y, metres.
    pub y_m: f64,
    /// Confidence of the estimate, in [0, 1] (0: unknown).
    pub confidence: f64,
}

/// Everything the head policy observes, published by the robot's state aggregator.
///
/// Wire: `stamp_s` at offset 7, `base` at 15 (5 x f64), `neck_pan_rad` at 55,
/// `neck_tilt_rad` at 63, `ball` at 71 (3 x f64), then `robots` (`u64` count at 95, 24 bytes
/// each).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// When the state was measured, sender's clock, seconds.
    pub stamp_s: f64,
    /// The robot's base pose.
    pub base: LocalisedPose,
    /// Measured neck pan joint position, radians (positive = left).
    pub neck_pan_rad: f64,
    /// Measured neck tilt joint position, radians (positive = down).
    pub neck_tilt_rad: f64,
    /// The world model's ball estimate.
    pub ball: ObjectEstimate,
    /// The world model's estimates of the other robots, in a stable slot order (the policy
    /// was trained on 3).
    pub robots: Vec<ObjectEstimate>,
}

/// What a [`NeckGoal`] means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GoalStatus {
    /// The policy's goal for the latest robot state.
    Active,
    /// No valid robot state for longer than the node's staleness limit: the goal is the last
    /// measured neck position (hold the head still).
    HoldStaleInput,
    /// The policy gave no usable answer (non-finite output): the goal is the last measured
    /// neck position.
    HoldBadOutput,
}

/// A neck joint goal, published by the head-behaviour node at its rate.
///
/// Wire: `stamp_s` at offset 7, `state_stamp_s` at 15, `pan_rad` at 23, `tilt_rad` at 31,
/// `status` (`u32`) at 39; 43 bytes in all.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeckGoal {
    /// When the goal was computed, the node's wall clock (UNIX time), seconds.
    pub stamp_s: f64,
    /// `stamp_s` of the robot state the goal answers.
    pub state_stamp_s: f64,
    /// Pan joint goal, radians, inside the joint range.
    pub pan_rad: f64,
    /// Tilt joint goal, radians, inside the joint range.
    pub tilt_rad: f64,
    /// Whether this is a policy goal or a hold.
    pub status: GoalStatus,
}

impl Message for RobotState {
    const KIND: MessageKind = MessageKind::NodeInput;
}

impl Message for NeckGoal {
    const KIND: MessageKind = MessageKind::NodeOutput;
}

#[cfg(test)]
mod tests {
    use lookout_proto::{decode, encode};

    use super::*;

    fn estimate(x_m: f64) -> ObjectEstimate {
        ObjectEstimate {
            x_m,
            y_m: 2.0,
            confidence: 0.5,
        }
    }

    #[test]
    fn robot_state_fields_sit_at_the_documented_offsets() {
        let state = RobotState {
            stamp_s: 1.5,
            base: LocalisedPose {
                x_m: 4.5,
                y_m: 3.0,
                yaw_rad: 0.25,
                roll_rad: 0.0,
                pitch_rad: 0.0,
            },
            neck_pan_rad: -0.5,
            neck_tilt_rad: 0.75,
            ball: estimate(1.0),
            robots: vec![estimate(2.0), estimate(3.0)],
        };
        let bytes = encode(&state);
        let f64_at = |at: usize| f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap());
        assert_eq!(
            (f64_at(7), f64_at(15), f64_at(55), f64_at(63), f64_at(71)),
            (1.5, 4.5, -0.5, 0.75, 1.0)
        );
        assert_eq!(u64::from_le_bytes(bytes[95..103].try_into().unwrap()), 2);
        assert_eq!(bytes.len(), 103 + 2 * 24);
        assert_eq!(decode::<RobotState>(&bytes), Ok(state));
    }

    #[test]
    fn neck_goal_is_43_bytes() {
        let goal = NeckGoal {
            stamp_s: 2.0,
            state_stamp_s: 1.5,
            pan_rad: 0.25,
            tilt_rad: 0.5,
            status: GoalStatus::HoldStaleInput,
        };
        let bytes = encode(&goal);
        assert_eq!(bytes.len(), 43);
        assert_eq!(&bytes[39..43], &1u32.to_le_bytes());
        assert_eq!(decode::<NeckGoal>(&bytes), Ok(goal));
    }
}
