//! `lookout-deploy ros2 --profile bitbots` over DDS against a Rust robot stub (a `ros2-client`
//! node on the loopback interface, a random domain): the stub replays a traced game
//! (`eval --trace`) with the Bit-Bots' messages (`HeadPan`/`HeadTilt` joint states, `map` pose,
//! `soccer_vision_3d` arrays with player numbers) and checks every `head_motor_goals` equals
//! eval's goal to 1e-6 rad. The Bit-Bots' types have no Python wheels; their bytes are checked
//! against rosbags by `ros2_golden`.

use std::net::Ipv4Addr;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use futures::StreamExt;
use lookout_deploy::ros2::msgs::{
    Ball, BallArray, Confidence, HeadMode, Header, JointCommand, JointState, Point, PoseWithCovarianceStamped, Quaternion,
    Robot, RobotArray, RobotAttributes, RosMessage, Time, HEAD_MODE_TRACK_BALL, TEAM_OPPONENT, TEAM_OWN,
};
use nalgebra::{Rotation2, UnitQuaternion, Vector2};
use ros2_client::dds::rustdds::DomainParticipantBuilder;
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile};
use serde_json::Value;

use crate::support::fixture;

const STEPS: usize = 30;
const IDS: [(u8, u8); 3] = [(TEAM_OWN, 2), (TEAM_OPPONENT, 1), (TEAM_OPPONENT, 3)];
const EPOCH_NS: i64 = 1_000_000_000_000;

/// The trace of game 0 (seed 3) and the overrides file it was played with.
fn trace(dir: &std::path::Path) -> (std::path::PathBuf, Vec<Value>) {
    let overrides = dir.join("o.toml");
    std::fs::write(&overrides, format!("episode_steps = {STEPS}\n")).unwrap();
    let trace = dir.join("t.jsonl");
    let out = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args(["eval", "--episodes", "1", "--seed", "3", "--json", "--model"])
        .arg(fixture())
        .arg("--env-overrides")
        .arg(&overrides)
        .arg("--trace")
        .arg(&trace)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let steps = std::fs::read_to_string(&trace).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    (overrides, steps)
}

fn domain() -> u16 {
    let nanos = SystemTime::now().duration_since(UNIX_EPOCH).unwrap().subsec_nanos();
    1 + ((nanos ^ std::process::id()) % 200) as u16
}

fn node_process(overrides: &std::path::Path, domain: u16) -> Child {
    Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args(["ros2", "--profile", "bitbots", "--model"])
        .arg(fixture())
        .arg("--env-overrides")
        .arg(overrides)
        .args(["--ros-args", "-r", "__ns:=/robot", "-p", "joint_layout:=pan_tilt", "-p", "robot_ids:=['own:2', 'opponent:1', 'opponent:3']"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn header(k_stamp_ns: i64, frame: &str) -> Header {
    Header { stamp: Time::from_ns(EPOCH_NS + k_stamp_ns), frame_id: frame.into() }
}

struct Stub {
    node: Node,
    joints: ros2_client::Publisher<JointState>,
    pose: ros2_client::Publisher<PoseWithCovarianceStamped>,
    balls: ros2_client::Publisher<BallArray>,
    robots: ros2_client::Publisher<RobotArray>,
    mode: ros2_client::Publisher<HeadMode>,
    goals: ros2_client::Subscription<JointCommand>,
}

fn publisher<M: RosMessage>(node: &mut Node, name: &str) -> ros2_client::Publisher<M> {
    let topic = node.create_topic(&Name::parse(name).unwrap(), MessageTypeName::new(M::PACKAGE, M::NAME), &QosProfile::publisher_default()).unwrap();
    node.create_publisher(&topic, None).unwrap()
}

impl Stub {
    fn new(domain: u16) -> Self {
        let participant = DomainParticipantBuilder::new(domain).with_only_networks([Ipv4Addr::LOCALHOST]).build().unwrap();
        let context = Context::from_domain_participant(participant).unwrap();
        let mut node = context.new_node(NodeName::new("/robot", "bitbots_stub").unwrap(), NodeOptions::new()).unwrap();
        tokio::spawn(node.spinner().unwrap().spin());
        let goals_topic = node
            .create_topic(&Name::parse("/robot/head_motor_goals").unwrap(), MessageTypeName::new(JointCommand::PACKAGE, JointCommand::NAME), &QosProfile::publisher_default())
            .unwrap();
        let goals = node.create_subscription(&goals_topic, Some(QosProfile::publisher_default())).unwrap();
        Stub {
            joints: publisher(&mut node, "/robot/joint_states"),
            pose: publisher(&mut node, "/robot/pose_with_covariance"),
            balls: publisher(&mut node, "/robot/balls_relative"),
            robots: publisher(&mut node, "/robot/robots_relative"),
            mode: publisher(&mut node, "/robot/head_mode"),
            goals,
            node,
        }
    }

    fn matched(&self) -> bool {
        let n = &self.node;
        self.joints.get_subscription_count(n) > 0
            && self.pose.get_subscription_count(n) > 0
            && self.balls.get_subscription_count(n) > 0
            && self.robots.get_subscription_count(n) > 0
            && self.mode.get_subscription_count(n) > 0
            && self.goals.get_publisher_count(n) > 0
    }

    fn publish(&self, step: &Value) {
        let s = step["stamp_ns"].as_i64().unwrap();
        let a: Vec<f64> = step["agent"].as_array().unwrap().iter().map(f).collect();
        let (x, y, roll, pitch, yaw) = (a[0], a[1], a[2], a[3], a[4]);
        let relative = |px: f64, py: f64| Rotation2::new(-yaw) * (Vector2::new(px, py) - Vector2::new(x, y));
        let neck = &step["neck_rad"];
        let joints = JointState { header: header(s, ""), name: vec!["HeadPan".into(), "HeadTilt".into()], position: vec![f(&neck[0]), -f(&neck[1])], ..JointState::default() };
        self.joints.publish(joints).unwrap();
        let mut pose = PoseWithCovarianceStamped { header: header(s, "map"), ..PoseWithCovarianceStamped::default() };
        pose.pose.pose.position = Point { x: x - 4.5, y: y - 3.0, z: 0.0 };
        let q = UnitQuaternion::from_euler_angles(roll, pitch, yaw);
        pose.pose.pose.orientation = Quaternion { x: q.i, y: q.j, z: q.k, w: q.w };
        self.pose.publish(pose).unwrap();
        let balls = step["ball_m"]
            .as_array()
            .map(|b| {
                let r = relative(f(&b[0]), f(&b[1]));
                vec![Ball { center: Point { x: r.x, y: r.y, z: 0.0765 }, confidence: Confidence { confidence: 0.9 } }]
            })
            .unwrap_or_default();
        self.balls.publish(BallArray { header: header(s, "base_footprint"), balls }).unwrap();
        let robots = step["robots"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                let (team, player_number) = IDS[r[0].as_u64().unwrap() as usize];
                let at = relative(f(&r[1]), f(&r[2]));
                let mut robot = Robot { attributes: RobotAttributes { team, player_number, ..RobotAttributes::default() }, ..Robot::default() };
                robot.bb.center.position = Point { x: at.x, y: at.y, z: 0.5 };
                robot
            })
            .collect();
        self.robots.publish(RobotArray { header: header(s, "base_footprint"), robots }).unwrap();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_bitbots_profile_plays_evals_goals_over_dds() {
    let dir = tempfile::tempdir().unwrap();
    let (overrides, steps) = trace(dir.path());
    let domain = domain();
    let mut child = node_process(&overrides, domain);
    let stub = Stub::new(domain);
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    while !stub.matched() {
        assert!(std::time::Instant::now() < deadline, "the node's endpoints did not match within 30 s");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    stub.mode.publish(HeadMode { head_mode: HEAD_MODE_TRACK_BALL }).unwrap();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let mut goals = Box::pin(stub.goals.async_stream());
    for step in &steps {
        stub.publish(step);
        let (goal, _) = tokio::time::timeout(Duration::from_secs(2), goals.next()).await.expect("a goal for each step").unwrap().unwrap();
        let expected = &step["goal_rad"];
        let (pan, tilt) = (f(&expected[0]), f(&expected[1]));
        assert_eq!(goal.joint_names, ["HeadPan", "HeadTilt"]);
        assert!((goal.positions[0] - pan).abs() <= 1e-6 && (goal.positions[1] + tilt).abs() <= 1e-6, "step {}: {:?} vs ({pan}, {tilt})", step["k"], goal.positions);
        assert_eq!(goal.header.stamp, Time::from_ns(EPOCH_NS + step["stamp_ns"].as_i64().unwrap()));
        assert_eq!((goal.velocities.as_slice(), goal.accelerations.as_slice()), (&[8.17, 8.17][..], &[14.0, 14.0][..]));
    }
    assert!(child.try_wait().unwrap().is_none(), "the node is still running");
    child.kill().unwrap();
    child.wait().unwrap();
}
