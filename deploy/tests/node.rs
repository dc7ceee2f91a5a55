//! The head-behaviour node over real Zenoh (two in-process sessions on an explicit
//! `tcp/127.0.0.1` endpoint, multicast scouting off), fed a scripted robot: it publishes the
//! goals the policy implies (its mean, or its samples from the action seed's stream), ignores
//! garbage, and holds the head on stale input; `lookout-deploy serve` logs which actions it plays.

use std::io::{BufRead, BufReader};
use std::net::TcpListener;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use lookout_deploy::node::{self, keyexpr};
use lookout_deploy::{
    action_rng, ActionMode, ActionRng, GoalStatus, HeadNode, LocalisedPose, NeckGoal, NodeSettings,
    ObjectEstimate, Policy, RobotState,
};
use lookout_node::ZenohArgs;
use lookout_proto::{decode, encode};
use lookout_sim::BasePose;
use lookout_sim::ObservationOut;
use lookout_sim::{Estimate, WorldModel};
use lookout_sim::{HeadBridge, RobotSnapshot};
use nalgebra::Vector2;
use tokio::time::timeout;

use crate::support;

const STALE: Duration = Duration::from_millis(300);
const WAIT: Duration = Duration::from_secs(10);
const SCRIPTED: u32 = 8;

fn free_endpoint() -> String {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tcp/127.0.0.1:{port}")
}

async fn session(listen: Vec<String>, connect: Vec<String>) -> zenoh::Session {
    let args = ZenohArgs {
        listen,
        connect,
        no_multicast_scouting: true,
        ..ZenohArgs::default()
    };
    zenoh::open(zenoh::Config::try_from(&args).unwrap())
        .await
        .unwrap()
}

/// The robot's state at script step `i`, its neck where the last goal sent it.
fn state(i: u32, neck_rad: (f64, f64)) -> RobotState {
    let f = f64::from(i);
    let e = |x_m: f64, confidence: f64| ObjectEstimate {
        x_m,
        y_m: 2.0 + 0.2 * f,
        confidence,
    };
    RobotState {
        stamp_s: 50.0 + 0.1 * f,
        base: LocalisedPose {
            x_m: 3.0 + 0.25 * f,
            y_m: 2.5,
            yaw_rad: 0.3 * f,
            roll_rad: 0.01,
            pitch_rad: -0.02,
        },
        neck_pan_rad: neck_rad.0,
        neck_tilt_rad: neck_rad.1,
        ball: e(4.5, 1.0 - 0.1 * f),
        robots: vec![e(1.0, 0.5), e(6.0, 0.0), e(8.5, 0.9)],
    }
}

/// The snapshot the node builds from `s` (positions inside the field, as scripted).
fn snapshot(s: &RobotState) -> RobotSnapshot {
    let est = |e: &ObjectEstimate| Estimate::reported(Vector2::new(e.x_m, e.y_m), e.confidence);
    RobotSnapshot {
        agent: BasePose {
            x_m: s.base.x_m,
            y_m: s.base.y_m,
            roll_rad: s.base.roll_rad,
            pitch_rad: s.base.pitch_rad,
            yaw_rad: s.base.yaw_rad,
        },
        neck_pan_rad: s.neck_pan_rad,
        neck_tilt_rad: s.neck_tilt_rad,
        world_model: WorldModel {
            ball: est(&s.ball),
            robots: [est(&s.robots[0]), est(&s.robots[1]), est(&s.robots[2])],
        },
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_node_publishes_the_policys_goals_and_holds_on_stale_input() {
    let spec = support::spec("position_history");
    let policy = Policy::load(support::fixture(), &spec).unwrap();
    let endpoint = free_endpoint();
    let node_session = session(vec![endpoint.clone()], vec![]).await;
    let robot = session(vec![], vec![endpoint]).await;
    let ns = format!("t-{}", std::process::id());
    let mut settings = NodeSettings::new(&ns, "r1").unwrap();
    settings.rate_hz = 20.0;
    settings.on_update = true;
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let serve = node::serve(
        node_session,
        settings,
        HeadNode::new(policy, &spec, STALE, ActionMode::Mean).unwrap(),
        async {
            stopped.await.ok();
        },
    );

    let script = async {
        let goals = robot
            .declare_subscriber(keyexpr::neck_goal(&ns, "r1"))
            .await
            .unwrap();
        let states = robot
            .declare_publisher(keyexpr::robot_state(&ns, "r1"))
            .await
            .unwrap();
        let next_goal = || async {
            let sample = timeout(WAIT, goals.recv_async())
                .await
                .expect("a goal in time")
                .unwrap();
            decode::<NeckGoal>(&sample.payload().to_bytes()).unwrap()
        };
        // Warm up until the node answers (sessions connect, declarations propagate).
        let probe = state(0, (0.2, 0.1));
        let mut warm = None;
        for _ in 0..50 {
            states.put(encode(&probe)).await.unwrap();
            if let Ok(Ok(sample)) = timeout(Duration::from_millis(200), goals.recv_async()).await {
                warm = Some(decode::<NeckGoal>(&sample.payload().to_bytes()).unwrap());
                break;
            }
        }
        assert_eq!(warm.expect("the node answers").status, GoalStatus::Active);
        // Silence: a hold at the last measured neck position.
        let hold = loop {
            let goal = next_goal().await;
            if goal.status != GoalStatus::Active {
                break goal;
            }
        };
        assert_eq!(
            (hold.status, hold.pan_rad, hold.tilt_rad),
            (GoalStatus::HoldStaleInput, 0.2, 0.1)
        );

        // The scripted robot, closing the loop; garbage in between changes nothing.
        let mut bridge = HeadBridge::new(spec.config());
        let mut reference = Policy::load(support::fixture(), &spec).unwrap();
        let mut obs = vec![0.0; spec.obs_dim()];
        let (mut neck, mut measured) = ((0.0, 0.0), (0.0, 0.0));
        for i in 0..SCRIPTED {
            let s = state(i, neck);
            measured = neck;
            states.put(encode(&s)).await.unwrap();
            let mut nan = s.clone();
            nan.base.yaw_rad = f64::NAN;
            states.put(encode(&nan)).await.unwrap();
            states.put(b"not a robot state".to_vec()).await.unwrap();
            let goal = loop {
                let goal = next_goal().await;
                if goal.status == GoalStatus::Active {
                    break goal;
                }
            };
            let snap = snapshot(&s);
            bridge.observe(
                &snap,
                ObservationOut {
                    vec: &mut obs,
                    maps: None,
                },
            );
            let action = reference.act(&obs).unwrap().to_vec();
            let expected = bridge.neck_goal_rad(&snap, &action);
            bridge.record_action(&action);
            assert_eq!((goal.pan_rad, goal.tilt_rad), expected, "goal {i}");
            assert_eq!(goal.state_stamp_s, s.stamp_s);
            neck = expected;
        }
        let hold = next_goal().await;
        let last = state(SCRIPTED - 1, (0.0, 0.0)).stamp_s;
        assert_eq!(
            (hold.status, hold.state_stamp_s),
            (GoalStatus::HoldStaleInput, last)
        );
        assert_eq!(
            (hold.pan_rad, hold.tilt_rad),
            measured,
            "held where the head was last measured"
        );
        stop.send(()).unwrap();
    };
    let (stats, ()) = tokio::join!(serve, script);
    let stats = stats.unwrap();
    assert_eq!(stats.rejected, u64::from(SCRIPTED), "{stats:?}");
    assert_eq!(stats.malformed, u64::from(SCRIPTED), "{stats:?}");
    assert_eq!(stats.goals, stats.states, "one goal per valid state: {stats:?}");
    assert!(stats.holds >= 2, "{stats:?}");
}

/// Waits until `publisher` sees a subscriber.
async fn until_matched(publisher: &zenoh::pubsub::Publisher<'_>) {
    let start = Instant::now();
    while !publisher.matching_status().await.unwrap().matching() {
        assert!(
            start.elapsed() < WAIT,
            "no subscriber on {} in time",
            publisher.key_expr()
        );
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// The open-loop script of [`served_goals`]: state `i` (valid up to 10: the ball's confidence
/// falls by 0.1 a step) with the neck at a scripted position.
fn open_loop_state(i: u32) -> RobotState {
    state(i, (0.05 * f64::from(i) - 0.3, 0.2))
}

/// The goals a node playing `actions` publishes over Zenoh for the first `count` open-loop
/// states, one state at a time. The robot waits for the routes both ways before its first
/// state (no probe states, which would draw noise), and the staleness limit is long, so the
/// node sees exactly these states and never holds.
async fn served_goals(actions: ActionMode, count: u32) -> Vec<(f64, f64)> {
    static RUN: AtomicU32 = AtomicU32::new(0);
    let spec = support::spec("position_history");
    let policy = Policy::load(support::fixture(), &spec).unwrap();
    let endpoint = free_endpoint();
    let node_session = session(vec![endpoint.clone()], vec![]).await;
    let robot = session(vec![], vec![endpoint]).await;
    let ns = format!("s-{}-{}", std::process::id(), RUN.fetch_add(1, Ordering::Relaxed));
    let goals = robot
        .declare_subscriber(keyexpr::neck_goal(&ns, "r1"))
        .await
        .unwrap();
    {
        let route = node_session
            .declare_publisher(keyexpr::neck_goal(&ns, "r1"))
            .await
            .unwrap();
        until_matched(&route).await;
    }
    let mut settings = NodeSettings::new(&ns, "r1").unwrap();
    settings.on_update = true;
    let node = HeadNode::new(policy, &spec, Duration::from_secs(60), actions).unwrap();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let serve = node::serve(node_session, settings, node, async {
        stopped.await.ok();
    });
    let script = async {
        let states = robot
            .declare_publisher(keyexpr::robot_state(&ns, "r1"))
            .await
            .unwrap();
        until_matched(&states).await;
        let mut out = Vec::new();
        for i in 0..count {
            let s = open_loop_state(i);
            states.put(encode(&s)).await.unwrap();
            let sample = timeout(WAIT, goals.recv_async())
                .await
                .expect("a goal in time")
                .unwrap();
            let goal = decode::<NeckGoal>(&sample.payload().to_bytes()).unwrap();
            assert_eq!((goal.status, goal.state_stamp_s), (GoalStatus::Active, s.stamp_s));
            out.push((goal.pan_rad, goal.tilt_rad));
        }
        stop.send(()).unwrap();
        out
    };
    let (stats, out) = tokio::join!(serve, script);
    let stats = stats.unwrap();
    assert_eq!(
        (stats.states, stats.goals, stats.holds),
        (u64::from(count), u64::from(count), 0)
    );
    out
}

/// The goals of the open-loop script computed without a node: the bridge and the policy's
/// mean, or its samples from `noise`.
fn reference_goals(mut noise: Option<ActionRng>, count: u32) -> Vec<(f64, f64)> {
    let spec = support::spec("position_history");
    let mut policy = Policy::load(support::fixture(), &spec).unwrap();
    let mut bridge = HeadBridge::new(spec.config());
    let mut obs = vec![0.0; spec.obs_dim()];
    (0..count)
        .map(|i| {
            let snap = snapshot(&open_loop_state(i));
            bridge.observe(
                &snap,
                ObservationOut {
                    vec: &mut obs,
                    maps: None,
                },
            );
            let action = match noise.as_mut() {
                Some(rng) => policy.act_sampled(&obs, &[], rng).unwrap().to_vec(),
                None => policy.act(&obs).unwrap().to_vec(),
            };
            let goal = bridge.neck_goal_rad(&snap, &action);
            bridge.record_action(&action);
            goal
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sampled_node_publishes_other_goals_than_the_mean_and_the_same_for_its_seed() {
    const COUNT: u32 = 10;
    let mean = served_goals(ActionMode::Mean, COUNT).await;
    let sampled = served_goals(ActionMode::Sampled { seed: 3 }, COUNT).await;
    let again = served_goals(ActionMode::Sampled { seed: 3 }, COUNT).await;
    let other = served_goals(ActionMode::Sampled { seed: 4 }, COUNT).await;
    assert_eq!(mean, reference_goals(None, COUNT), "the mean node plays the mean");
    assert_eq!(
        sampled,
        reference_goals(Some(action_rng(3, 0)), COUNT),
        "a sampled node samples from action_rng(seed, 0)"
    );
    assert_eq!(sampled, again, "the same seed and states, the same goals");
    for (what, goals) in [("the mean's", &mean), ("seed 4's", &other)] {
        let differ = sampled.iter().zip(goals).filter(|(a, b)| a != b).count();
        assert!(
            differ > COUNT as usize / 2,
            "{differ} of {COUNT} sampled goals differ from {what}"
        );
    }
}

/// The fields of `lookout-deploy serve`'s start-up log line (`--log-json`) for `extra` flags.
fn startup_line(extra: &[&str]) -> serde_json::Value {
    let mut child = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args([
            "serve",
            "--log-json",
            "--no-multicast-scouting",
            "--listen",
            &free_endpoint(),
        ])
        .args(extra)
        .arg("--model")
        .arg(support::fixture())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = BufReader::new(child.stderr.take().unwrap());
    let mut seen = Vec::new();
    let mut line = None;
    for text in stderr.lines() {
        let text = text.unwrap();
        let parsed: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
        if parsed["fields"]["message"] == "head-behaviour node running" {
            line = Some(parsed["fields"].clone());
            break;
        }
        seen.push(text);
    }
    child.kill().unwrap();
    child.wait().unwrap();
    line.unwrap_or_else(|| panic!("no start-up line in {seen:#?}"))
}

#[test]
fn serve_logs_which_actions_it_plays() {
    let mean = startup_line(&[]);
    assert_eq!(mean["actions"], "mean", "{mean}");
    assert!(mean.get("action_seed").is_none(), "{mean}");
    let sampled = startup_line(&["--sampled", "--action-seed", "5"]);
    assert_eq!(
        (&sampled["actions"], &sampled["action_seed"]),
        (&"sampled".into(), &5.into()),
        "{sampled}"
    );
}
