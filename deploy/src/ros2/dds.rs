//! The DDS transport: a `ros2-client` node (pure Rust over RustDDS; its default `jazzy`
//! feature gives the GID format of Iron and later, so `ros2 node list` on Jazzy or Kilted
//! shows it), one subscription per input topic forwarding into [`run`](super::run)'s channel,
//! and one publisher for the goals. `ros2-client` was chosen over bindings to `rcl` because it
//! needs no ROS installation to build or run, and over hand-written RTPS because it already
//! speaks the ROS 2 conventions (`rt/` topic prefix, type names, `ros_discovery_info`).
//!
//! With `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` (or the older `ROS_LOCALHOST_ONLY=1`) the
//! participant joins multicast and advertises itself on the loopback interface only, as
//! rmw_fastrtps does then.

use std::net::Ipv4Addr;

use futures::StreamExt;
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile,
    qos::{Durability, History, Reliability, WhenFull},
};
use tokio::sync::mpsc;
use tracing::warn;

use super::interface::{TopicSpec, TopicType};
use super::msgs::{BallArray, Float64MultiArray, HeadMode, JointCommand, JointState, JointTrajectory, PoseArray, PoseWithCovarianceStamped, RobotArray, RosMessage};
use super::{Inbound, NodeConfig, Outbound};
use crate::error::DeployError;

fn transport(what: &'static str) -> impl FnOnce(String) -> DeployError {
    move |problem| DeployError::Transport { what, problem }
}

/// Reliable, volatile, keep-last `depth`: rclcpp's default with the topic's depth.
fn qos(spec: &TopicSpec) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable { when_full: WhenFull::DEFAULT })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: spec.depth })
}

/// A node on DDS with its subscriptions and goal publisher; dropping it leaves the graph.
pub struct DdsNode {
    /// Kept alive: dropping the node stops its spinner.
    _node: Node,
    /// Forwards goals to the publisher until the channel closes.
    publisher: tokio::task::JoinHandle<()>,
}

impl DdsNode {
    /// Joins DDS as `config` says: inputs go to `inbound`, goals come from `outbound`.
    pub fn start(config: &NodeConfig, inbound: mpsc::Sender<Inbound>, outbound: mpsc::Receiver<Outbound>) -> Result<Self, DeployError> {
        let mut participant = DomainParticipantBuilder::new(config.domain_id);
        if config.localhost_only {
            participant = participant.with_only_networks([Ipv4Addr::LOCALHOST]);
        }
        let participant = participant.build().map_err(|e| transport("create the DDS participant")(format!("{e:?}")))?;
        let context = Context::from_domain_participant(participant).map_err(|e| transport("create the ROS 2 context")(format!("{e:?}")))?;
        let name = NodeName::new(&config.namespace, &config.node_name).map_err(|e| transport("name the node")(format!("{e:?}")))?;
        let mut node = context.new_node(name, NodeOptions::new().enable_rosout(true)).map_err(|e| transport("create the node")(format!("{e:?}")))?;
        let spinner = node.spinner().map_err(|e| transport("start the node's spinner")(format!("{e:?}")))?;
        tokio::spawn(spinner.spin());
        let mut publisher = None;
        let mut forwarders = Vec::new();
        for (spec, name) in &config.topics {
            let tx = inbound.clone();
            match spec.ty {
                TopicType::JointState => forwarders.push(subscribe::<JointState>(&mut node, spec, name, tx, Inbound::Joints)?),
                TopicType::PoseWithCovarianceStamped => forwarders.push(subscribe::<PoseWithCovarianceStamped>(&mut node, spec, name, tx, Inbound::Pose)?),
                TopicType::BallArray => forwarders.push(subscribe::<BallArray>(&mut node, spec, name, tx, Inbound::Balls)?),
                TopicType::RobotArray => forwarders.push(subscribe::<RobotArray>(&mut node, spec, name, tx, Inbound::Robots)?),
                TopicType::HeadMode => forwarders.push(subscribe::<HeadMode>(&mut node, spec, name, tx, Inbound::HeadMode)?),
                TopicType::PoseArray => {
                    let wrap = if spec.role == super::interface::Role::Balls { Inbound::BallPoses } else { Inbound::RobotPoses };
                    forwarders.push(subscribe::<PoseArray>(&mut node, spec, name, tx, wrap)?);
                }
                TopicType::JointCommand => publisher = Some(goal_publisher::<JointCommand>(&mut node, spec, name)?),
                TopicType::Float64MultiArray => publisher = Some(goal_publisher::<Float64MultiArray>(&mut node, spec, name)?),
                TopicType::JointTrajectory => publisher = Some(goal_publisher::<JointTrajectory>(&mut node, spec, name)?),
            }
        }
        let publisher = publisher.ok_or_else(|| transport("declare the goal publisher")("the profile has no goal topic".into()))?;
        // ros2-client's sample streams are not `Send`: they run on a thread of their own.
        std::thread::Builder::new()
            .name("ros2-subscriptions".into())
            .spawn(move || futures::executor::block_on(futures::future::join_all(forwarders.into_iter().map(|start| start()))))
            .map_err(|e| transport("start the subscription thread")(e.to_string()))?;
        Ok(DdsNode { _node: node, publisher: tokio::spawn(publish_goals(publisher, outbound)) })
    }

    /// Waits until the goal channel closed and the last goal went out.
    pub async fn finish(self) {
        let _ = self.publisher.await;
    }
}

fn topic<M: RosMessage>(node: &mut Node, spec: &TopicSpec, name: &str) -> Result<ros2_client::dds::rustdds::Topic, DeployError> {
    let name = Name::parse(name).map_err(|e| transport("name a topic")(format!("{name}: {e:?}")))?;
    node.create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), &qos(spec))
        .map_err(|e| transport("create a topic")(format!("{e:?}")))
}

/// Starts forwarding one subscription's samples (on the thread that calls it).
type Forwarder = Box<dyn FnOnce() -> futures::future::LocalBoxFuture<'static, ()> + Send>;

fn subscribe<M: RosMessage>(node: &mut Node, spec: &TopicSpec, name: &str, tx: mpsc::Sender<Inbound>, wrap: fn(M) -> Inbound) -> Result<Forwarder, DeployError> {
    let topic = topic::<M>(node, spec, name)?;
    let subscription = node.create_subscription::<M>(&topic, Some(qos(spec))).map_err(|e| transport("create a subscription")(format!("{e:?}")))?;
    let name = name.to_owned();
    Ok(Box::new(move || Box::pin(async move {
        let mut stream = Box::pin(subscription.async_stream());
        while let Some(received) = stream.next().await {
            match received {
                Ok((message, _)) => {
                    if tx.send(wrap(message)).await.is_err() {
                        break;
                    }
                }
                Err(err) => warn!(topic = %name, cause = ?err, "a sample did not decode"),
            }
        }
    })))
}

/// A goal publisher of one message type, behind the [`Outbound`] it takes.
type GoalPublisher = Box<dyn Fn(Outbound) -> Result<(), String> + Send>;

fn goal_publisher<M: RosMessage>(node: &mut Node, spec: &TopicSpec, name: &str) -> Result<GoalPublisher, DeployError>
where
    Outbound: TryInto<M>,
{
    let topic = topic::<M>(node, spec, name)?;
    let publisher = node.create_publisher::<M>(&topic, Some(qos(spec))).map_err(|e| transport("create the goal publisher")(format!("{e:?}")))?;
    Ok(Box::new(move |goal: Outbound| {
        let message: M = goal.try_into().map_err(|_| "a goal of another type than the topic's".to_owned())?;
        publisher.publish(message).map_err(|e| format!("{e:?}"))
    }))
}

async fn publish_goals(publisher: GoalPublisher, mut outbound: mpsc::Receiver<Outbound>) {
    while let Some(goal) = outbound.recv().await {
        if let Err(err) = publisher(goal) {
            warn!(cause = %err, "publishing a head goal failed");
        }
    }
}

macro_rules! outbound_into {
    ($variant:ident, $ty:ty) => {
        impl TryFrom<Outbound> for $ty {
            type Error = Outbound;
            fn try_from(goal: Outbound) -> Result<Self, Outbound> {
                match goal {
                    Outbound::$variant(message) => Ok(message),
                    other => Err(other),
                }
            }
        }
    };
}
outbound_into!(JointCommand, JointCommand);
outbound_into!(Forward, Float64MultiArray);
outbound_into!(Trajectory, JointTrajectory);
