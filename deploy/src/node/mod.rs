//! `lookout-deploy serve`: the head-behaviour node over Zenoh, and its messages.
//!
//! It subscribes to [`keyexpr::robot_state`] (`lookout/<ns>/robot/<rid>/state`), where the
//! robot publishes [`RobotState`]s, and publishes [`NeckGoal`]s on [`keyexpr::neck_goal`]
//! (`lookout/<ns>/robot/<rid>/neck_goal`). A timer ticks at `rate_hz`; each tick runs the
//! policy once on the latest state if a new one arrived since the last goal (with
//! `on_update`, the policy runs as each state arrives instead, and the ticks only watch for
//! staleness). What a tick decides is [`HeadNode`]'s job (see the private `logic` module): policy
//! goals, or holds after `stale_after` without a valid state. A state that does not decode or
//! does not validate is counted, logged (the first and then every 100th) and ignored.
//!
//! The policy plays its mean or, as deployed, actions sampled from its Gaussian from one
//! seeded noise stream ([`ActionMode`](crate::eval::ActionMode); `serve --sampled
//! --action-seed N`), chosen when the [`HeadNode`] is made: a model without an action std is
//! refused then, before [`serve`] declares anything. The start-up log line names the mode
//! (`actions=mean`, or `actions=sampled action_seed=N`).
//!
//! # Layout
//! - `messages`: [`RobotState`] (with [`LocalisedPose`] and [`ObjectEstimate`]) and
//!   [`NeckGoal`] (with [`GoalStatus`]), the node's wire messages; [`keyexpr`]: their keys.
//! - `input`: a state to the simulation's snapshot ([`InputError`]); `logic`: [`HeadNode`].
//! - This file: [`NodeSettings`] and [`serve`], the Zenoh loop.

mod input;
pub mod keyexpr;
mod logic;
mod messages;

use std::future::Future;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use lookout_proto::{decode, encode_into, validate_segment, KeyError};
use tokio::time::MissedTickBehavior;
use tracing::{info, warn};

pub use self::input::InputError;
pub use self::logic::{HeadNode, NodeStats};
pub use self::messages::{GoalStatus, LocalisedPose, NeckGoal, ObjectEstimate, RobotState};
use crate::error::DeployError;

/// Log a refused or malformed input once per this many.
const LOG_EVERY: u64 = 100;

/// The tick rates the node accepts, Hz: from one tick every 100 s up to 1 kHz (tokio's timer
/// resolution is 1 ms; a faster rate rounds the period to zero, which tokio refuses by panicking).
pub const RATE_HZ_RANGE: std::ops::RangeInclusive<f64> = 0.01..=1000.0;

/// Where and how fast the node runs.
#[derive(Clone, Debug, PartialEq)]
pub struct NodeSettings {
    /// Namespace of the keys (a valid key segment).
    pub namespace: String,
    /// The robot's id, `<rid>` of the keys (a valid key segment).
    pub robot_id: String,
    /// Ticks per second, within [`RATE_HZ_RANGE`]. Default 10 (the simulation's 0.1 s step).
    pub rate_hz: f64,
    /// Run the policy on each state update instead of on the ticks.
    pub on_update: bool,
}

impl NodeSettings {
    /// Settings for robot `robot_id` in `namespace`, at 10 Hz on the ticks.
    pub fn new(namespace: &str, robot_id: &str) -> Result<Self, KeyError> {
        validate_segment(namespace)?;
        validate_segment(robot_id)?;
        Ok(NodeSettings {
            namespace: namespace.to_owned(),
            robot_id: robot_id.to_owned(),
            rate_hz: 10.0,
            on_update: false,
        })
    }
}

fn wall_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn transport(what: &'static str) -> impl FnOnce(zenoh::Error) -> DeployError {
    move |err| DeployError::Transport {
        what,
        problem: err.to_string(),
    }
}

/// Runs `node` on `session` until `shutdown` completes; returns the node's counters.
pub async fn serve(
    session: zenoh::Session,
    settings: NodeSettings,
    mut node: HeadNode,
    shutdown: impl Future<Output = ()>,
) -> Result<NodeStats, DeployError> {
    if !RATE_HZ_RANGE.contains(&settings.rate_hz) {
        return Err(DeployError::Settings(format!(
            "--rate-hz must be at least {} and at most {}, got {}",
            RATE_HZ_RANGE.start(),
            RATE_HZ_RANGE.end(),
            settings.rate_hz
        )));
    }
    let state_key = keyexpr::robot_state(&settings.namespace, &settings.robot_id);
    let goal_key = keyexpr::neck_goal(&settings.namespace, &settings.robot_id);
    let states = session
        .declare_subscriber(&state_key)
        .await
        .map_err(transport("declare the robot-state subscriber"))?;
    let goals = session
        .declare_publisher(&goal_key)
        .await
        .map_err(transport("declare the neck-goal publisher"))?;
    let mut ticks = tokio::time::interval(Duration::from_secs_f64(1.0 / settings.rate_hz));
    ticks.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let mut buf = Vec::new();
    let actions = node.actions();
    info!(
        state = %state_key,
        goal = %goal_key,
        rate_hz = settings.rate_hz,
        actions = %actions.name(),
        action_seed = actions.seed(),
        "head-behaviour node running"
    );
    tokio::pin!(shutdown);
    loop {
        let goal = tokio::select! {
            () = &mut shutdown => break,
            _ = ticks.tick() => node.tick(Instant::now(), wall_s()),
            sample = states.recv_async() => {
                let Ok(sample) = sample else { break };
                receive(&mut node, &sample.payload().to_bytes());
                if settings.on_update { node.tick(Instant::now(), wall_s()) } else { None }
            }
        };
        if let Some(goal) = goal {
            publish(&goals, &goal, &mut buf).await;
        }
    }
    let stats = node.stats();
    info!(?stats, "head-behaviour node stopped");
    Ok(stats)
}

/// Decodes and validates one payload into the node.
fn receive(node: &mut HeadNode, payload: &[u8]) {
    match decode::<RobotState>(payload) {
        Ok(state) => {
            if let Err(err) = node.on_state(&state, Instant::now()) {
                let n = node.stats().rejected;
                if n % LOG_EVERY == 1 {
                    warn!(cause = %err, refused = n, "robot state refused");
                }
            }
        }
        Err(err) => {
            node.count_malformed();
            let n = node.stats().malformed;
            if n % LOG_EVERY == 1 {
                warn!(cause = %err, malformed = n, "payload on the robot-state key is not a RobotState");
            }
        }
    }
}

async fn publish(goals: &zenoh::pubsub::Publisher<'_>, goal: &NeckGoal, buf: &mut Vec<u8>) {
    encode_into(goal, buf);
    if let Err(err) = goals.put(buf.as_slice()).await {
        warn!(cause = %err, "publishing a neck goal failed");
    }
}
