//! From `lookout-deploy ros2`'s command line to a running node: the model and its simulation
//! configuration, the `--ros-args`, `ROS_DOMAIN_ID`, the resolved topic names, the head, and
//! the transport `--rmw` names.

use std::future::Future;
use std::time::Duration;

use lookout_sim::EnvConfig;
use tokio::sync::mpsc;
use tracing::info;

use super::head::{HeadSettings, RosHead, RosHeadStats};
use super::interface::{topics, Params, NODE_NAME};
use super::profile::GoalLimits;
use super::ros_args::RosArgs;
use super::interface::Ros2Profile;
use super::{dds, rmw_zenoh, run, NodeConfig};
use crate::error::DeployError;
use crate::eval::ActionMode;
use crate::policy::SharedPolicy;
use crate::spec::EnvSpecLike;

/// The middleware of `lookout-deploy ros2`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Rmw {
    /// DDS through ros2-client (RustDDS), as rmw_fastrtps / rmw_cyclonedds peers speak it.
    Dds,
    /// rmw_zenoh's keys, liveliness tokens and payloads over this build's Zenoh.
    Zenoh,
}

/// What the command line decides of a node: the robot stack, the middleware (and, for
/// rmw_zenoh, the Zenoh session to join) and whether the policy plays its mean or samples.
pub struct Launch {
    /// Which robot stack: the Bit-Bots' topics, or a ros2_control robot's.
    pub profile: Ros2Profile,
    /// The middleware.
    pub rmw: Rmw,
    /// The Zenoh session of `Rmw::Zenoh`.
    pub zenoh: zenoh::Config,
    /// The policy's mean or its sampled actions.
    pub actions: ActionMode,
}

/// Messages waiting for the head: a few frames' worth of every topic.
const INBOUND_CAPACITY: usize = 256;

/// The node's configuration from the command line, the ROS arguments and `ROS_DOMAIN_ID`
/// (`domain_text`), for a model whose configuration is `model` (its joint speed and
/// acceleration limits are the goals').
pub fn node_config(profile: Ros2Profile, ros_args: &[String], domain_text: Option<&str>, model: &EnvConfig) -> Result<NodeConfig, DeployError> {
    let settings = |e: String| DeployError::Settings(e);
    let ros = RosArgs::parse(ros_args, NODE_NAME).map_err(|e| settings(e.to_string()))?;
    let params = Params::from_values(&ros.params).map_err(|e| settings(e.to_string()))?;
    let node_name = ros.node_name.clone().unwrap_or_else(|| NODE_NAME.to_owned());
    let namespace = ros.namespace.clone().unwrap_or_else(|| "/".to_owned());
    if !namespace.starts_with('/') {
        return Err(settings(format!("__ns:={namespace}: a namespace starts with /")));
    }
    let topics = topics(profile, params.command)
        .into_iter()
        .map(|spec| {
            let name = ros.resolve(spec.name, &namespace, &node_name);
            (spec, name)
        })
        .collect();
    Ok(NodeConfig {
        profile,
        limits: GoalLimits {
            max_speed_rad_s: model.joints.max_speed_rad_s,
            max_acceleration_rad_s2: params.max_acceleration_rad_s2.unwrap_or(model.head.max_acceleration_rad_s2),
            max_torque: params.max_torque,
        },
        params,
        node_name,
        namespace,
        domain_id: super::domain_id(domain_text).map_err(settings)?,
        localhost_only: super::localhost_only(
            std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").ok().as_deref(),
            std::env::var("ROS_LOCALHOST_ONLY").ok().as_deref(),
        ),
        topics,
    })
}

/// Runs the node of `launch` and `ros_args` with `policy` (of `spec`) until `shutdown` completes.
pub async fn serve(
    launch: Launch,
    policy: SharedPolicy,
    spec: EnvSpecLike,
    ros_args: &[String],
    shutdown: impl Future<Output = ()>,
) -> Result<RosHeadStats, DeployError> {
    let domain = std::env::var("ROS_DOMAIN_ID").ok();
    let config = node_config(launch.profile, ros_args, domain.as_deref(), spec.config())?;
    let settings = HeadSettings {
        stale_after: Duration::from_secs_f64(config.params.stale_after_s),
        frame_timeout: Duration::from_secs_f64(config.params.frame_timeout_s),
        robot_gate_m: config.params.robot_gate_m,
    };
    let head = RosHead::new(policy.instance()?, &spec, settings, launch.actions)?;
    for (topic, name) in &config.topics {
        info!(role = ?topic.role, topic = %name, depth = topic.depth, "topic");
    }
    let (in_tx, in_rx) = mpsc::channel(INBOUND_CAPACITY);
    let (out_tx, out_rx) = mpsc::channel(16);
    match launch.rmw {
        Rmw::Dds => {
            let node = dds::DdsNode::start(&config, in_tx, out_rx)?;
            let stats = run(head, &config, in_rx, out_tx, shutdown).await;
            node.finish().await;
            Ok(stats)
        }
        Rmw::Zenoh => {
            let session = zenoh::open(launch.zenoh).await.map_err(|e| DeployError::Transport { what: "open the Zenoh session", problem: e.to_string() })?;
            let node = rmw_zenoh::ZenohNode::start(&session, &config, in_tx, out_rx).await?;
            let stats = run(head, &config, in_rx, out_tx, shutdown).await;
            node.finish().await;
            Ok(stats)
        }
    }
}
