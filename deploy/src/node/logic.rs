//! [`HeadNode`]: the head-behaviour node's decisions, without the network, so tests drive it
//! with scripted states and clocks.
//!
//! Each valid [`RobotState`] replaces the latest snapshot. On a [`tick`](HeadNode::tick) with a
//! snapshot newer than the last goal, the node builds the observation with the sim's
//! [`HeadBridge`], runs the policy and returns a [`GoalStatus::Active`] goal (radians, inside
//! the joint range). With no valid state for longer than the staleness limit it returns a hold
//! goal instead, every tick: the last measured neck position (clamped into the joint range) with
//! [`GoalStatus::HoldStaleInput`], logging one warning when the hold starts. The bridge is reset
//! on the hold, so the policy restarts its histories (and phase) when states return, as at
//! the start of an episode. A non-finite policy output gives a
//! [`GoalStatus::HoldBadOutput`] hold. Before any valid state the node returns nothing (and
//! warns once when none came within the staleness limit).
//!
//! The policy plays its mean ([`ActionMode::Mean`], [`Policy::act_with_maps`]) or samples
//! its Gaussian ([`ActionMode::Sampled`], [`Policy::act_sampled`]) as the deployed policy
//! plays. A sampled node owns one noise stream for its whole life, [`action_rng`]`(seed, 0)`:
//! the stream game 0 of `lookout-deploy eval --sampled --action-seed <seed>` draws from, so
//! the same seed and the same states give the same goals. Each policy step draws
//! `action_dim` normals from it; holds draw nothing and do not restart it (a restarted stream
//! would replay the same noise after every hold). A model without an action std cannot make a
//! sampled node ([`HeadNode::new`] refuses it).

use std::time::{Duration, Instant};

use lookout_sim::ObservationOut;
use lookout_sim::{HeadBridge, RobotSnapshot};
use tracing::{error, info, warn};

use crate::error::DeployError;
use crate::eval::{action_rng, ActionMode, ActionRng};
use crate::node::input::{snapshot, InputError};
use crate::node::messages::{GoalStatus, NeckGoal, RobotState};
use crate::policy::Policy;
use crate::spec::EnvSpecLike;

/// Counters of a node's life, for logs and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// Valid robot states received.
    pub states: u64,
    /// States refused by validation.
    pub rejected: u64,
    /// Payloads that did not decode as a `RobotState`.
    pub malformed: u64,
    /// Policy goals returned.
    pub goals: u64,
    /// Hold goals returned.
    pub holds: u64,
}

/// The latest valid state.
struct Latest {
    snapshot: RobotSnapshot,
    stamp_s: f64,
    received: Instant,
    /// Whether a goal was already computed from it.
    used: bool,
}

/// The node's state between ticks.
pub struct HeadNode {
    policy: Policy,
    actions: ActionMode,
    /// The action noise of a sampled node (`None` for the mean).
    noise: Option<ActionRng>,
    bridge: HeadBridge,
    obs: Vec<f32>,
    maps: Vec<u8>,
    stale_after: Duration,
    latest: Option<Latest>,
    /// The first tick, and whether the missing first state was reported.
    first_tick: Option<Instant>,
    missing_reported: bool,
    holding: bool,
    stats: NodeStats,
}

impl HeadNode {
    /// A node running `policy` (loaded for `spec`) with its actions picked by `actions`,
    /// holding after `stale_after` without input. A sampled node of a model that records no
    /// action std is refused with [`DeployError::NoActionStd`].
    pub fn new(
        policy: Policy,
        spec: &EnvSpecLike,
        stale_after: Duration,
        actions: ActionMode,
    ) -> Result<Self, DeployError> {
        if let ActionMode::Sampled { .. } = actions {
            policy.sampling_std()?;
        }
        let bridge = HeadBridge::new(spec.config());
        Ok(HeadNode {
            obs: vec![0.0; bridge.layout().dim()],
            maps: vec![0; bridge.map_len()],
            policy,
            actions,
            noise: actions.seed().map(|seed| action_rng(seed, 0)),
            bridge,
            stale_after,
            latest: None,
            first_tick: None,
            missing_reported: false,
            holding: false,
            stats: NodeStats::default(),
        })
    }

    /// How the node picks its actions.
    pub fn actions(&self) -> ActionMode {
        self.actions
    }

    /// The counters so far.
    pub fn stats(&self) -> NodeStats {
        self.stats
    }

    /// Counts a payload that did not decode.
    pub fn count_malformed(&mut self) {
        self.stats.malformed += 1;
    }

    /// Takes a robot state received at `now`; a refused state changes nothing but the counter.
    pub fn on_state(&mut self, state: &RobotState, now: Instant) -> Result<(), InputError> {
        match snapshot(state) {
            Ok(snapshot) => {
                self.stats.states += 1;
                self.latest = Some(Latest {
                    snapshot,
                    stamp_s: state.stamp_s,
                    received: now,
                    used: false,
                });
                Ok(())
            }
            Err(err) => {
                self.stats.rejected += 1;
                Err(err)
            }
        }
    }

    /// The goal to publish at `now` (`wall_s`: UNIX time for its stamp), if any.
    pub fn tick(&mut self, now: Instant, wall_s: f64) -> Option<NeckGoal> {
        let first_tick = *self.first_tick.get_or_insert(now);
        let Some(latest) = self.latest.as_mut() else {
            if !self.missing_reported && now.saturating_duration_since(first_tick) > self.stale_after {
                warn!(
                    limit_s = self.stale_after.as_secs_f64(),
                    "no valid robot state yet: the head is not driven"
                );
                self.missing_reported = true;
            }
            return None;
        };
        let (snapshot, stamp_s, fresh) = (latest.snapshot, latest.stamp_s, !latest.used);
        latest.used = true;
        let age = now.saturating_duration_since(latest.received);
        if age > self.stale_after {
            if !self.holding {
                warn!(
                    age_s = age.as_secs_f64(),
                    limit_s = self.stale_after.as_secs_f64(),
                    "no valid robot state within the limit: holding the head"
                );
                self.holding = true;
                self.bridge.reset();
            }
            return Some(self.hold(&snapshot, stamp_s, wall_s, GoalStatus::HoldStaleInput));
        }
        if self.holding {
            info!("robot state is back: the policy resumes from a fresh start");
            self.holding = false;
        }
        if !fresh {
            return None;
        }
        match self.goal(&snapshot) {
            Some((pan_rad, tilt_rad)) => {
                self.stats.goals += 1;
                Some(NeckGoal {
                    stamp_s: wall_s,
                    state_stamp_s: stamp_s,
                    pan_rad,
                    tilt_rad,
                    status: GoalStatus::Active,
                })
            }
            None => Some(self.hold(&snapshot, stamp_s, wall_s, GoalStatus::HoldBadOutput)),
        }
    }

    /// A hold goal: the measured neck position of `snapshot`, clamped into the joint range.
    fn hold(
        &mut self,
        snapshot: &RobotSnapshot,
        state_stamp_s: f64,
        wall_s: f64,
        status: GoalStatus,
    ) -> NeckGoal {
        self.stats.holds += 1;
        let limits = self.bridge.limits();
        NeckGoal {
            stamp_s: wall_s,
            state_stamp_s,
            pan_rad: limits.clamp_pan_rad(snapshot.neck_pan_rad),
            tilt_rad: limits.clamp_tilt_rad(snapshot.neck_tilt_rad),
            status,
        }
    }

    /// Observation, policy, joint mapping; `None` (logged) when the policy gives no usable
    /// action, in which case the bridge does not advance.
    fn goal(&mut self, snapshot: &RobotSnapshot) -> Option<(f64, f64)> {
        let has_maps = !self.maps.is_empty();
        self.bridge.observe(
            snapshot,
            ObservationOut {
                vec: &mut self.obs,
                maps: has_maps.then_some(&mut self.maps[..]),
            },
        );
        let played = match self.noise.as_mut() {
            Some(rng) => self.policy.act_sampled(&self.obs, &self.maps, rng),
            None => self.policy.act_with_maps(&self.obs, &self.maps),
        };
        let action = match played {
            Ok(action) if action.iter().all(|x| x.is_finite()) => action,
            Ok(action) => {
                error!(?action, "the policy's action is not finite: holding the head");
                return None;
            }
            Err(err) => {
                error!(cause = %err, "the policy failed: holding the head");
                return None;
            }
        };
        let (pan_rad, tilt_rad) = self.bridge.neck_goal_rad(snapshot, action);
        let limits = self.bridge.limits();
        if !(limits.contains_pan_rad(pan_rad) && limits.contains_tilt_rad(tilt_rad)) {
            error!(
                pan_rad,
                tilt_rad, "the neck goal left the joint range: holding the head"
            );
            return None;
        }
        self.bridge.record_action(action);
        Some((pan_rad, tilt_rad))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::messages::{LocalisedPose, ObjectEstimate};

    const STALE: Duration = Duration::from_millis(300);

    fn spec() -> EnvSpecLike {
        EnvSpecLike::for_preset("position_history", lookout_sim::Profile::Thesis).unwrap()
    }

    const MODEL: &str = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/position_history.onnx"
    );

    fn node_playing(actions: ActionMode) -> HeadNode {
        HeadNode::new(Policy::load(MODEL, &spec()).unwrap(), &spec(), STALE, actions).unwrap()
    }

    fn node() -> HeadNode {
        node_playing(ActionMode::Mean)
    }

    fn state(i: u32) -> RobotState {
        let f = f64::from(i);
        let e = |x_m: f64| ObjectEstimate {
            x_m,
            y_m: 1.0 + 0.1 * f,
            confidence: (0.2 * f) % 1.0,
        };
        RobotState {
            stamp_s: 100.0 + 0.1 * f,
            base: LocalisedPose {
                x_m: 2.0 + 0.3 * f,
                y_m: 3.0,
                yaw_rad: 0.4 * f,
                roll_rad: 0.0,
                pitch_rad: 0.0,
            },
            neck_pan_rad: 0.1 * f - 0.5,
            neck_tilt_rad: 0.3,
            ball: e(4.0),
            robots: vec![e(1.0), e(5.0), e(8.0)],
        }
    }

    #[test]
    fn nothing_is_published_before_a_state_or_twice_for_one() {
        let mut n = node();
        let t0 = Instant::now();
        assert_eq!(n.tick(t0, 0.0), None);
        n.on_state(&state(0), t0).unwrap();
        let goal = n.tick(t0, 1.0).unwrap();
        assert_eq!(
            (goal.status, goal.stamp_s, goal.state_stamp_s),
            (GoalStatus::Active, 1.0, 100.0)
        );
        let limits = n.bridge.limits();
        assert!(limits.contains_pan_rad(goal.pan_rad) && limits.contains_tilt_rad(goal.tilt_rad));
        assert_eq!(
            n.tick(t0 + Duration::from_millis(100), 1.1),
            None,
            "one goal per state"
        );
    }

    #[test]
    fn ticks_use_the_latest_state_and_goals_follow_the_bridge() {
        let mut n = node();
        let mut bridge = HeadBridge::new(spec().config());
        let mut policy = Policy::load(MODEL, &spec()).unwrap();
        let mut obs = vec![0.0; 22];
        let t0 = Instant::now();
        for i in 0..10 {
            let now = t0 + Duration::from_millis(100 * u64::from(i));
            n.on_state(&state(2 * i), now).unwrap();
            n.on_state(&state(2 * i + 1), now).unwrap();
            let goal = n.tick(now, 0.0).unwrap();
            let snapshot = snapshot(&state(2 * i + 1)).unwrap();
            bridge.observe(
                &snapshot,
                ObservationOut {
                    vec: &mut obs,
                    maps: None,
                },
            );
            let action = policy.act(&obs).unwrap().to_vec();
            assert_eq!(
                (goal.pan_rad, goal.tilt_rad),
                bridge.neck_goal_rad(&snapshot, &action),
                "tick {i}"
            );
            bridge.record_action(&action);
        }
        assert_eq!(
            n.stats(),
            NodeStats {
                states: 20,
                goals: 10,
                ..NodeStats::default()
            }
        );
    }

    #[test]
    fn stale_input_holds_the_measured_neck_and_a_return_starts_fresh() {
        let mut n = node();
        let t0 = Instant::now();
        for i in 0..3 {
            n.on_state(&state(i), t0).unwrap();
            n.tick(t0, 0.0).unwrap();
        }
        let late = t0 + STALE + Duration::from_millis(1);
        for k in 0..3 {
            let hold = n.tick(late + Duration::from_millis(100 * k), 0.0).unwrap();
            assert_eq!(hold.status, GoalStatus::HoldStaleInput);
            assert_eq!(
                (hold.pan_rad, hold.tilt_rad, hold.state_stamp_s),
                (state(2).neck_pan_rad, 0.3, state(2).stamp_s)
            );
        }
        n.on_state(&state(7), late).unwrap();
        let resumed = n.tick(late, 0.0).unwrap();
        let mut fresh = node();
        fresh.on_state(&state(7), t0).unwrap();
        assert_eq!(
            resumed,
            fresh.tick(t0, 0.0).unwrap(),
            "histories restart after a hold"
        );
        assert_eq!(n.stats().holds, 3);
    }

    #[test]
    fn refused_states_change_nothing() {
        let mut n = node();
        let t0 = Instant::now();
        let mut bad = state(0);
        bad.ball.confidence = f64::NAN;
        assert_eq!(n.on_state(&bad, t0), Err(InputError::NotFinite("ball")));
        assert_eq!(n.tick(t0, 0.0), None);
        n.count_malformed();
        assert_eq!(
            n.stats(),
            NodeStats {
                rejected: 1,
                malformed: 1,
                ..NodeStats::default()
            }
        );
    }

    /// The goals `n` answers to `count` scripted states, one tick per state.
    fn goals(n: &mut HeadNode, count: u32) -> Vec<(f64, f64)> {
        let t0 = Instant::now();
        (0..count)
            .map(|i| {
                let now = t0 + Duration::from_millis(100 * u64::from(i));
                n.on_state(&state(i), now).unwrap();
                let goal = n.tick(now, 0.0).unwrap();
                assert_eq!(goal.status, GoalStatus::Active, "goal {i}");
                (goal.pan_rad, goal.tilt_rad)
            })
            .collect()
    }

    /// The goals a bridge and the policy sampling from `rng` give for the scripted states
    /// `from..to`.
    fn sampled_reference(rng: &mut ActionRng, from: u32, to: u32) -> Vec<(f64, f64)> {
        let mut bridge = HeadBridge::new(spec().config());
        let mut policy = Policy::load(MODEL, &spec()).unwrap();
        let mut obs = vec![0.0; 22];
        (from..to)
            .map(|i| {
                let snapshot = snapshot(&state(i)).unwrap();
                bridge.observe(
                    &snapshot,
                    ObservationOut {
                        vec: &mut obs,
                        maps: None,
                    },
                );
                let action = policy.act_sampled(&obs, &[], rng).unwrap().to_vec();
                let goal = bridge.neck_goal_rad(&snapshot, &action);
                bridge.record_action(&action);
                goal
            })
            .collect()
    }

    #[test]
    fn a_sampled_node_draws_from_the_action_stream_of_its_seed() {
        const STEPS: u32 = 20;
        let sampled = ActionMode::Sampled { seed: 3 };
        let mut n = node_playing(sampled);
        assert_eq!(n.actions(), sampled);
        let first = goals(&mut n, STEPS);
        assert_eq!(
            first,
            sampled_reference(&mut action_rng(3, 0), 0, STEPS),
            "the policy's samples from action_rng(seed, 0)"
        );
        assert_eq!(
            first,
            goals(&mut node_playing(sampled), STEPS),
            "the same seed, the same goals"
        );
        let mean = goals(&mut node(), STEPS);
        let other = goals(&mut node_playing(ActionMode::Sampled { seed: 4 }), STEPS);
        for (what, goals) in [("the mean's", &mean), ("another seed's", &other)] {
            let differ = first.iter().zip(goals).filter(|(a, b)| a != b).count();
            assert!(
                differ > STEPS as usize / 2,
                "{differ} of {STEPS} goals differ from {what}"
            );
        }
    }

    #[test]
    fn a_hold_restarts_the_histories_but_not_the_noise() {
        let mut n = node_playing(ActionMode::Sampled { seed: 7 });
        let t0 = Instant::now();
        for i in 0..3 {
            n.on_state(&state(i), t0).unwrap();
            n.tick(t0, 0.0).unwrap();
        }
        let late = t0 + STALE + Duration::from_millis(1);
        assert_eq!(n.tick(late, 0.0).unwrap().status, GoalStatus::HoldStaleInput);
        n.on_state(&state(3), late).unwrap();
        let resumed = n.tick(late, 0.0).unwrap();
        let mut rng = action_rng(7, 0);
        sampled_reference(&mut rng, 0, 3);
        assert_eq!(
            vec![(resumed.pan_rad, resumed.tilt_rad)],
            sampled_reference(&mut rng, 3, 4),
            "fresh histories, the stream continued"
        );
    }
}
