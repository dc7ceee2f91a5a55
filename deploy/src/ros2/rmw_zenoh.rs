//! The `rmw_zenoh` transport: the same node in `rmw_zenoh`'s key space over the project's own
//! Zenoh session, so a robot running `rmw_zenoh` needs no DDS. Derived from ros2/rmw_zenoh's
//! design and source (`rmw_zenoh_cpp/src/detail/liveliness_utils.cpp` at 3411fdec,
//! `attachment_helpers.cpp` at 534747dc, `qos.cpp` at 13225454); not yet run against a live
//! `rmw_zenoh` (none is reachable here, see `docs/ros2.md`).
//!
//! - Topic keys: `<domain>/<name without its leading slash>/<DDS type name>/RIHS01_<hash>`.
//! - Liveliness tokens (what `ros2 node list` and `ros2 topic list` read): `@ros2_lv/<domain>/
//!   <zid>/<node id>/<entity id>/<NN|MP|MS>/<enclave>/<namespace>/<node>` and, for a publisher or
//!   subscription, `/<topic>/<type>/<hash>/<qos>`, every name with `/` written `%` (`/` itself
//!   is `%`).
//! - QoS in the token: reliability, durability, history and depth, deadline, lifespan and
//!   liveliness, each empty where it equals `rmw_zenoh`'s default (reliable, volatile, keep
//!   last 42, infinite): `::,1:,:,:,,` for reliable, volatile, keep last 1.
//! - Each sample's attachment: sequence number (i64), source timestamp (i64 ns) and the
//!   publisher's GID as zenoh-ext serializes them (little-endian, the GID's 16 bytes after its
//!   length as a LEB128 varint, `0x10`); the GID is the XXH3-128 of the entity's token, its low
//!   64 bits first, little-endian.
//! - Payload: CDR, little-endian, behind the encapsulation header `00 01 00 00`.

use std::sync::atomic::{AtomicI64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use tokio::sync::mpsc;
use tracing::warn;
use zenoh::bytes::ZBytes;
use zenoh::liveliness::LivelinessToken;
use zenoh::Session;

use super::interface::{Role, TopicSpec, TopicType};
use super::msgs::{BallArray, Float64MultiArray, HeadMode, JointCommand, JointState, JointTrajectory, PoseArray, PoseWithCovarianceStamped, RobotArray, RosMessage};
use super::{Inbound, NodeConfig, Outbound};
use crate::error::DeployError;

/// The admin space of `rmw_zenoh`'s liveliness tokens.
pub const ADMIN_SPACE: &str = "@ros2_lv";
/// The CDR encapsulation header of a little-endian payload.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// `rmw_zenoh`'s default history depth (`RMW_ZENOH_DEFAULT_HISTORY_DEPTH`).
pub const DEFAULT_DEPTH: usize = 42;

/// A name with `/` written `%`, as tokens carry names.
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The key expression of topic `name` of message `M` in `domain`.
pub fn topic_key<M: RosMessage>(domain: u16, name: &str) -> String {
    format!("{domain}/{}/{}/{}", name.trim_matches('/'), M::dds_name(), M::TYPE_HASH)
}

/// The QoS part of a token: reliable, volatile, keep last `depth`, everything else default.
pub fn qos_key(depth: usize) -> String {
    let depth = if depth == DEFAULT_DEPTH { String::new() } else { depth.to_string() };
    format!("::,{depth}:,:,:,,")
}

/// What a liveliness token announces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Entity {
    /// The node (`NN`).
    Node,
    /// A publisher (`MP`).
    Publisher,
    /// A subscription (`MS`).
    Subscription,
}

/// Who a token belongs to: domain, session, node.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NodeIdentity {
    /// `ROS_DOMAIN_ID`.
    pub domain: u16,
    /// The Zenoh session id, as the session prints it.
    pub zid: String,
    /// The node's namespace, `/` at the root.
    pub namespace: String,
    /// The node's name.
    pub name: String,
}

impl NodeIdentity {
    /// The token of entity `id` (0 for the node) of kind `entity`, with its topic for an
    /// endpoint: (name, DDS type, hash, QoS key).
    pub fn token(&self, id: u32, entity: Entity, topic: Option<(&str, &str, &str, &str)>) -> String {
        let kind = match entity {
            Entity::Node => "NN",
            Entity::Publisher => "MP",
            Entity::Subscription => "MS",
        };
        let mut key = format!("{ADMIN_SPACE}/{}/{}/0/{id}/{kind}/%/{}/{}", self.domain, self.zid, mangle(&self.namespace), mangle(&self.name));
        if let Some((name, ty, hash, qos)) = topic {
            key.push_str(&format!("/{}/{}/{hash}/{qos}", mangle(name), mangle(ty)));
        }
        key
    }
}

/// The GID `rmw_zenoh` derives from an entity's token.
pub fn gid(token: &str) -> [u8; 16] {
    xxhash_rust::xxh3::xxh3_128(token.as_bytes()).to_le_bytes()
}

/// A sample's attachment.
pub fn attachment(sequence: i64, timestamp_ns: i64, gid: &[u8; 16]) -> Vec<u8> {
    let mut out = Vec::with_capacity(33);
    out.extend_from_slice(&sequence.to_le_bytes());
    out.extend_from_slice(&timestamp_ns.to_le_bytes());
    out.push(16);
    out.extend_from_slice(gid);
    out
}

/// The payload of `message`: the header and little-endian CDR.
pub fn encode<M: RosMessage>(message: &M) -> Result<Vec<u8>, String> {
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message).map_err(|e| e.to_string())?;
    Ok([CDR_LE_HEADER.as_slice(), &body].concat())
}

/// A message from a payload, little- or big-endian CDR.
pub fn decode<M: RosMessage>(payload: &[u8]) -> Result<M, String> {
    let (header, body) = payload.split_at_checked(4).ok_or("a payload shorter than its CDR header")?;
    let decoded = match header[..2] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        _ => return Err(format!("CDR encapsulation {:02x}{:02x} is not plain CDR", header[0], header[1])),
    };
    decoded.map(|(message, _)| message).map_err(|e| e.to_string())
}

fn transport(what: &'static str) -> impl FnOnce(zenoh::Error) -> DeployError {
    move |err| DeployError::Transport { what, problem: err.to_string() }
}

fn wall_ns() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as i64)
}

/// A node in `rmw_zenoh`'s key space; dropping it undeclares its tokens.
pub struct ZenohNode {
    _tokens: Vec<LivelinessToken>,
    publisher: tokio::task::JoinHandle<()>,
}

impl ZenohNode {
    /// Declares the node on `session` as `config` says: inputs go to `inbound`, goals come from
    /// `outbound`.
    pub async fn start(session: &Session, config: &NodeConfig, inbound: mpsc::Sender<Inbound>, outbound: mpsc::Receiver<Outbound>) -> Result<Self, DeployError> {
        let identity = NodeIdentity {
            domain: config.domain_id,
            zid: session.zid().to_string(),
            namespace: config.namespace.clone(),
            name: config.node_name.clone(),
        };
        let mut tokens = vec![session.liveliness().declare_token(identity.token(0, Entity::Node, None)).await.map_err(transport("declare the node's token"))?];
        let mut goals = None;
        for (id, (spec, name)) in (1..).zip(&config.topics) {
            let (key, entity, ty, hash) = endpoint(spec, name, config.domain_id);
            let qos = qos_key(spec.depth);
            let token = identity.token(id, entity, Some((name, &ty, hash, &qos)));
            tokens.push(session.liveliness().declare_token(token.clone()).await.map_err(transport("declare a topic's token"))?);
            if entity == Entity::Publisher {
                let publisher = session.declare_publisher(key).await.map_err(transport("declare the goal publisher"))?;
                goals = Some((publisher, gid(&token)));
            } else {
                let subscriber = session.declare_subscriber(key).await.map_err(transport("declare a subscriber"))?;
                let (spec, tx, name) = (*spec, inbound.clone(), name.clone());
                tokio::spawn(async move {
                    while let Ok(sample) = subscriber.recv_async().await {
                        match inbound_message(&spec, &sample.payload().to_bytes()) {
                            Ok(message) => {
                                if tx.send(message).await.is_err() {
                                    break;
                                }
                            }
                            Err(err) => warn!(topic = %name, cause = %err, "a sample did not decode"),
                        }
                    }
                });
            }
        }
        let (publisher, gid) = goals.ok_or_else(|| DeployError::Transport { what: "declare the goal publisher", problem: "the profile has no goal topic".into() })?;
        let publisher = tokio::spawn(publish_goals(publisher, gid, outbound));
        Ok(ZenohNode { _tokens: tokens, publisher })
    }

    /// Waits until the goal channel closed and the last goal went out.
    pub async fn finish(self) {
        let _ = self.publisher.await;
    }
}

/// (key, entity, DDS type, hash) of a topic.
fn endpoint(spec: &TopicSpec, name: &str, domain: u16) -> (String, Entity, String, &'static str) {
    fn of<M: RosMessage>(name: &str, domain: u16, entity: Entity) -> (String, Entity, String, &'static str) {
        (topic_key::<M>(domain, name), entity, M::dds_name(), M::TYPE_HASH)
    }
    let sub = Entity::Subscription;
    match spec.ty {
        TopicType::JointState => of::<JointState>(name, domain, sub),
        TopicType::PoseWithCovarianceStamped => of::<PoseWithCovarianceStamped>(name, domain, sub),
        TopicType::PoseArray => of::<PoseArray>(name, domain, sub),
        TopicType::BallArray => of::<BallArray>(name, domain, sub),
        TopicType::RobotArray => of::<RobotArray>(name, domain, sub),
        TopicType::HeadMode => of::<HeadMode>(name, domain, sub),
        TopicType::JointCommand => of::<JointCommand>(name, domain, Entity::Publisher),
        TopicType::Float64MultiArray => of::<Float64MultiArray>(name, domain, Entity::Publisher),
        TopicType::JointTrajectory => of::<JointTrajectory>(name, domain, Entity::Publisher),
    }
}

/// The inbound message of a payload on an input topic.
pub fn inbound_message(spec: &TopicSpec, payload: &[u8]) -> Result<Inbound, String> {
    Ok(match spec.ty {
        TopicType::JointState => Inbound::Joints(decode(payload)?),
        TopicType::PoseWithCovarianceStamped => Inbound::Pose(decode(payload)?),
        TopicType::PoseArray if spec.role == Role::Balls => Inbound::BallPoses(decode(payload)?),
        TopicType::PoseArray => Inbound::RobotPoses(decode(payload)?),
        TopicType::BallArray => Inbound::Balls(decode(payload)?),
        TopicType::RobotArray => Inbound::Robots(decode(payload)?),
        TopicType::HeadMode => Inbound::HeadMode(decode(payload)?),
        TopicType::JointCommand | TopicType::Float64MultiArray | TopicType::JointTrajectory => return Err("an output topic".into()),
    })
}

/// The payload of a goal.
pub fn goal_payload(goal: &Outbound) -> Result<Vec<u8>, String> {
    match goal {
        Outbound::JointCommand(m) => encode(m),
        Outbound::Forward(m) => encode(m),
        Outbound::Trajectory(m) => encode(m),
    }
}

async fn publish_goals(publisher: zenoh::pubsub::Publisher<'static>, gid: [u8; 16], mut outbound: mpsc::Receiver<Outbound>) {
    let sequence = AtomicI64::new(0);
    while let Some(goal) = outbound.recv().await {
        let payload = match goal_payload(&goal) {
            Ok(payload) => payload,
            Err(err) => {
                warn!(cause = %err, "a head goal did not encode");
                continue;
            }
        };
        let n = sequence.fetch_add(1, Ordering::Relaxed) + 1;
        let put = publisher.put(payload).attachment(ZBytes::from(attachment(n, wall_ns(), &gid)));
        if let Err(err) = put.await {
            warn!(cause = %err, "publishing a head goal failed");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_and_tokens_follow_rmw_zenoh() {
        assert_eq!(
            topic_key::<JointCommand>(3, "/robot1/head_motor_goals"),
            "3/robot1/head_motor_goals/bitbots_msgs::msg::dds_::JointCommand_/RIHS01_aa13d1470dc80635af5eb09b994d4e6722479a6596e7d28a45e8cfe30b0a92ef"
        );
        assert_eq!(qos_key(1), "::,1:,:,:,,");
        assert_eq!(qos_key(DEFAULT_DEPTH), "::,:,:,:,,");
        let me = NodeIdentity { domain: 0, zid: "a1b2".into(), namespace: "/".into(), name: "lookout_head".into() };
        assert_eq!(me.token(0, Entity::Node, None), "@ros2_lv/0/a1b2/0/0/NN/%/%/lookout_head");
        let robot = NodeIdentity { namespace: "/robot1".into(), ..me };
        assert_eq!(
            robot.token(2, Entity::Subscription, Some(("/robot1/joint_states", "sensor_msgs::msg::dds_::JointState_", "RIHS01_x", "::,1:,:,:,,"))),
            "@ros2_lv/0/a1b2/0/2/MS/%/%robot1/lookout_head/%robot1%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_x/::,1:,:,:,,"
        );
    }

    #[test]
    fn attachments_and_gids_have_rmw_zenohs_layout() {
        let token = "@ros2_lv/0/a1b2/0/0/NN/%/%/lookout_head";
        let g = gid(token);
        let h = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
        assert_eq!(&g[..8], &(h as u64).to_le_bytes());
        assert_eq!(&g[8..], &((h >> 64) as u64).to_le_bytes());
        let a = attachment(7, 0x0102_0304_0506_0708, &[0xab; 16]);
        assert_eq!(a.len(), 33);
        assert_eq!((&a[..8], &a[8..16], a[16]), (&7i64.to_le_bytes()[..], &0x0102_0304_0506_0708i64.to_le_bytes()[..], 16));
    }

    #[test]
    fn payloads_round_trip_and_garbage_is_an_error() {
        let mode = HeadMode { head_mode: 5 };
        let bytes = encode(&mode).unwrap();
        assert_eq!(bytes, [0, 1, 0, 0, 5]);
        assert_eq!(decode::<HeadMode>(&bytes), Ok(mode));
        assert!(decode::<JointState>(&[0, 1, 0, 0, 9]).is_err());
        assert!(decode::<HeadMode>(&[0, 7, 0, 0, 1]).unwrap_err().contains("not plain CDR"));
        assert!(decode::<HeadMode>(&[0]).is_err());
    }
}
