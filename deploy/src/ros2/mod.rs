//! `lookout-deploy ros2`: the head policy as a ROS 2 node in a robot's own stack, with no ROS
//! installation to build or run it. It keeps the SPEC section 5 world model itself from the
//! detections it receives, builds the observation the model's record asks for, and publishes
//! head goals at the policy's rate.
//!
//! Two middlewares carry the same node: DDS through the `ros2-client` crate (pure Rust over
//! RustDDS, interoperating with Fast DDS and the other DDS RMWs), and `rmw_zenoh`'s key space
//! over the project's own Zenoh (`--rmw zenoh`). Both only move messages; everything the node
//! decides is in [`head::RosHead`], tested without either.
//!
//! # Layout
//! - [`interface`]: each profile's topics, QoS and the parameters with their defaults.
//! - [`ros_args`]: `--ros-args` (remaps, `-p`, `--params-file`).
//! - [`msgs`]: the message structs, names and REP-2016 type hashes.
//! - [`profile`]: messages to plain inputs (refusing bad ones), goals to messages.
//! - [`world`]: the world model built from detections.
//! - [`head`]: the decisions.
//! - [`dds`], [`rmw_zenoh`]: the transports; [`run`] joins one to a [`head::RosHead`];
//!   [`launch`]: from the command line to a running node.

pub mod dds;
pub mod head;
pub mod interface;
pub mod launch;
pub mod msgs;
pub mod profile;
pub mod rmw_zenoh;
pub mod ros_args;
pub mod world;

use std::future::Future;
use std::time::Instant;

use tokio::sync::mpsc;
use tracing::info;

use self::head::{HeadGoal, RosHead, RosHeadStats};
use self::interface::{Command, Params, Role, Ros2Profile, TopicSpec};
use self::msgs::{BallArray, Float64MultiArray, HeadMode, JointCommand, JointState, JointTrajectory, PoseArray, PoseWithCovarianceStamped, RobotArray};
use self::profile::GoalLimits;

/// A message one of the node's subscriptions received.
#[derive(Clone, Debug)]
pub enum Inbound {
    /// `joint_states`.
    Joints(JointState),
    /// The localisation pose.
    Pose(PoseWithCovarianceStamped),
    /// bitbots `balls_relative`.
    Balls(BallArray),
    /// bitbots `robots_relative`.
    Robots(RobotArray),
    /// ros2-control `ball_detections`.
    BallPoses(PoseArray),
    /// ros2-control `robot_detections`.
    RobotPoses(PoseArray),
    /// bitbots `head_mode`.
    HeadMode(HeadMode),
}

/// A message for the goal topic.
#[derive(Clone, Debug, PartialEq)]
pub enum Outbound {
    /// bitbots `head_motor_goals`.
    JointCommand(JointCommand),
    /// ros2-control forward command.
    Forward(Float64MultiArray),
    /// ros2-control trajectory.
    Trajectory(JointTrajectory),
}

/// Where the node is and what it speaks: the resolved names and the parameters.
#[derive(Clone, Debug)]
pub struct NodeConfig {
    /// The profile.
    pub profile: Ros2Profile,
    /// The parameters.
    pub params: Params,
    /// Node name (after `__node:=`).
    pub node_name: String,
    /// Namespace (after `__ns:=`), `/` at the root.
    pub namespace: String,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u16,
    /// DDS discovery on the loopback interface only (`ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`
    /// or `ROS_LOCALHOST_ONLY=1`).
    pub localhost_only: bool,
    /// The profile's topics with their resolved (remapped, fully qualified) names.
    pub topics: Vec<(TopicSpec, String)>,
    /// What the goals carry.
    pub limits: GoalLimits,
}

impl NodeConfig {
    /// The goal topic's spec and name.
    pub fn goal_topic(&self) -> &(TopicSpec, String) {
        self.topics.iter().find(|(t, _)| t.role == Role::Goals).expect("every profile has a goal topic")
    }
}

/// The highest `ROS_DOMAIN_ID` DDS accepts (its port arithmetic; rcl's limit is the same).
pub const MAX_DOMAIN_ID: u16 = 232;

/// `ROS_DOMAIN_ID` from its text (unset or empty: 0).
pub fn domain_id(text: Option<&str>) -> Result<u16, String> {
    match text.map(str::trim) {
        None | Some("") => Ok(0),
        Some(t) => t.parse::<u16>().ok().filter(|d| *d <= MAX_DOMAIN_ID).ok_or_else(|| format!("ROS_DOMAIN_ID {t:?}: give 0 to {MAX_DOMAIN_ID}")),
    }
}

/// Whether the environment asks for discovery on this host only: `range` is
/// `ROS_AUTOMATIC_DISCOVERY_RANGE`, `legacy` is `ROS_LOCALHOST_ONLY`.
pub fn localhost_only(range: Option<&str>, legacy: Option<&str>) -> bool {
    range.is_some_and(|r| r.eq_ignore_ascii_case("LOCALHOST")) || legacy == Some("1")
}

/// The goal message of `goal` for this node's profile.
pub fn goal_message(config: &NodeConfig, goal: &HeadGoal) -> Outbound {
    let layout = config.params.joint_layout;
    match (config.profile, config.params.command) {
        (Ros2Profile::Bitbots, _) => Outbound::JointCommand(profile::joint_command(goal, layout, config.limits)),
        (Ros2Profile::Ros2Control, Command::Forward) => Outbound::Forward(profile::forward_command(goal, layout)),
        (Ros2Profile::Ros2Control, Command::Trajectory) => Outbound::Trajectory(profile::trajectory(goal, layout, config.limits)),
    }
}

/// Hands one inbound message to the head; the goal it gives, if any.
fn receive(head: &mut RosHead, config: &NodeConfig, message: Inbound, now: Instant) -> Option<HeadGoal> {
    let params = &config.params;
    let detections = match message {
        Inbound::Joints(msg) => {
            return match profile::joints(&msg, params.joint_layout) {
                Ok(joints) => head.on_joints(joints, now),
                Err(err) => {
                    head.refuse(err.kind(), &err, now);
                    None
                }
            };
        }
        Inbound::Pose(msg) => {
            return match profile::pose(&msg, params) {
                Ok(pose) => head.on_pose(pose, now),
                Err(err) => {
                    head.refuse(err.kind(), &err, now);
                    None
                }
            };
        }
        Inbound::HeadMode(mode) => {
            head.set_active(params.head_modes.contains(&mode.head_mode));
            return None;
        }
        Inbound::Balls(msg) => profile::bitbots_balls(&msg, params),
        Inbound::Robots(msg) => profile::bitbots_robots(&msg, params),
        Inbound::BallPoses(msg) => profile::pose_balls(&msg, params),
        Inbound::RobotPoses(msg) => profile::pose_robots(&msg, params),
    };
    match detections {
        Ok((stamp_ns, detections)) => head.on_detections(stamp_ns, detections, now),
        Err(err) => {
            head.refuse(err.kind(), &err, now);
            None
        }
    }
}

/// Runs `head` on the messages of `inbound`, sending its goals to `outbound`, until `shutdown`
/// completes or the transport closes `inbound`; returns the head's counters.
pub async fn run(
    mut head: RosHead,
    config: &NodeConfig,
    mut inbound: mpsc::Receiver<Inbound>,
    outbound: mpsc::Sender<Outbound>,
    shutdown: impl Future<Output = ()>,
) -> RosHeadStats {
    if config.profile == Ros2Profile::Bitbots {
        // The team's head mover drives the head until the body behaviour names a mode.
        head.set_active(false);
    }
    // Ticks catch frames whose second array never came and holds while no frame comes.
    let mut ticks = tokio::time::interval(head.period() / 10);
    ticks.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    info!(node = %config.node_name, namespace = %config.namespace, profile = ?config.profile, domain_id = config.domain_id, goals = %config.goal_topic().1, "ROS 2 head node running");
    tokio::pin!(shutdown);
    loop {
        let goal = tokio::select! {
            () = &mut shutdown => break,
            _ = ticks.tick() => head.tick(Instant::now()),
            message = inbound.recv() => match message {
                Some(message) => receive(&mut head, config, message, Instant::now()),
                None => break,
            },
        };
        if let Some(goal) = goal {
            if outbound.send(goal_message(config, &goal)).await.is_err() {
                break;
            }
        }
    }
    let stats = head.stats();
    info!(?stats, "ROS 2 head node stopped");
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_ids_follow_ros() {
        assert_eq!(domain_id(None), Ok(0));
        assert_eq!(domain_id(Some("42")), Ok(42));
        assert!(domain_id(Some("233")).unwrap_err().contains("0 to 232"));
        assert!(domain_id(Some("x")).is_err());
    }
}
