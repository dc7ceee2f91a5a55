//! The `track-search` baseline (SPEC section 12.4) as the Bit-Bots head mover
//! (`bitbots_head_mover`) runs it on the robot: while the world model's ball confidence is at
//! least [`TRACK_MIN_CONFIDENCE`], look at the ball's estimated position (the look-at of the
//! Absolute action) at [`LOOK_AT_SPEED_RAD_S`]; otherwise search: the scan pattern's keyframes
//! as goals at [`SEARCH_SPEED_RAD_S`], starting from the keyframe nearest the current head
//! position. As the head mover does, the axis with the shorter way is slowed so that both
//! would arrive together at their cruise speeds (the acceleration limit makes it approximate),
//! and the speeds go to the joints with the goals (the env's joint dynamics apply on top).
//! Like the entropy baseline it plans on the world model and the agent's pose as the
//! observation gives them (position and heading, no sway). Instant joints (the `reference`
//! profile) take no speeds, so there the search jumps from keyframe to keyframe, one a step.

use super::static_pattern::{nearest_keyframe, KEYFRAMES, REACHED_N};
use super::{write_position_action, HeadPolicy};
use crate::action::{SpeedCap, NO_SPEED_CAP};
use crate::camera::{BasePose, JointLimits, LookAtMode};
use crate::env::EnvView;

/// The ball is tracked while its confidence is at least this.
pub const TRACK_MIN_CONFIDENCE: f64 = 0.5;
/// Joint speed while looking at the ball, rad/s (the head mover's look-at speed).
pub const LOOK_AT_SPEED_RAD_S: f64 = 6.0;
/// Joint speed while searching, rad/s (the head mover's search-pattern speed).
pub const SEARCH_SPEED_RAD_S: f64 = 3.0;

/// Tracks a confident ball, searches with the scan pattern's keyframes otherwise.
#[derive(Clone, Debug)]
pub struct TrackSearchBaseline {
    /// The keyframe the search heads to; `None` while tracking.
    search: Option<usize>,
    /// The speeds of the last goal.
    cap: SpeedCap,
}

impl Default for TrackSearchBaseline {
    fn default() -> Self {
        Self { search: None, cap: NO_SPEED_CAP }
    }
}

impl TrackSearchBaseline {
    /// A fresh behaviour (it decides on the first step whether to track or search).
    pub fn new() -> Self {
        Self::default()
    }

    /// The search's next keyframe from the head at `neck_n`: the nearest one when the search
    /// starts, the one after it once within reach.
    fn search_keyframe(&mut self, neck_n: (f64, f64)) -> (f64, f64) {
        let index = *self.search.get_or_insert_with(|| nearest_keyframe(neck_n));
        let keyframe = KEYFRAMES[index];
        if (neck_n.0 - keyframe.0).abs() < REACHED_N && (neck_n.1 - keyframe.1).abs() < REACHED_N {
            let next = (index + 1) % KEYFRAMES.len();
            self.search = Some(next);
            return KEYFRAMES[next];
        }
        keyframe
    }
}

/// The joint speeds that move both axes from `from_rad` to `to_rad` (pan, tilt) in the same
/// time, the longer way at `speed_rad_s` (the head mover's speed adjustment).
fn synchronised(from_rad: (f64, f64), to_rad: (f64, f64), speed_rad_s: f64) -> SpeedCap {
    let (pan, tilt) = ((to_rad.0 - from_rad.0).abs(), (to_rad.1 - from_rad.1).abs());
    if pan > tilt {
        [speed_rad_s, speed_rad_s * tilt / pan]
    } else if tilt > 0.0 {
        [speed_rad_s * pan / tilt, speed_rad_s]
    } else {
        [speed_rad_s; 2]
    }
}

impl HeadPolicy for TrackSearchBaseline {
    fn reset(&mut self) {
        *self = Self::new();
    }

    fn act(&mut self, env: &EnvView, action: &mut [f32]) {
        let ball = env.world_model().ball;
        let camera = env.camera();
        let limits: JointLimits = camera.limits();
        let neck_rad = env.neck_rad();
        let (goal_rad, speed_rad_s) = if ball.confidence >= TRACK_MIN_CONFIDENCE {
            self.search = None;
            let agent = env.robots()[0];
            let planning_pose = BasePose {
                x_m: agent.x_m,
                y_m: agent.y_m,
                yaw_rad: agent.yaw_rad,
                ..BasePose::default()
            };
            let goal = camera.look_at(&planning_pose, ball.position_m, neck_rad.0, neck_rad.1, LookAtMode::NearestReachable);
            (goal, LOOK_AT_SPEED_RAD_S)
        } else {
            let (pan_n, tilt_n) = self.search_keyframe(env.neck_n());
            ((limits.pan_rad(pan_n), limits.tilt_rad(tilt_n)), SEARCH_SPEED_RAD_S)
        };
        self.cap = synchronised(neck_rad, goal_rad, speed_rad_s);
        write_position_action(limits.joints_n(goal_rad), action);
    }

    fn speed_cap_rad_s(&self) -> SpeedCap {
        self.cap
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::config::{EnvConfig, Profile};
    use crate::env::{ObservationOut, SoccerEnv};

    #[test]
    fn tracks_a_confident_ball_and_searches_when_it_is_lost() {
        let mut cfg = EnvConfig::preset("position_base", Profile::Game).unwrap();
        cfg.episode_steps = 3000;
        let mut env = SoccerEnv::new(Arc::new(cfg), Arc::from(vec![]), 4, 0).unwrap();
        let mut obs = vec![0.0; env.layout().dim()];
        let mut policy = TrackSearchBaseline::new();
        let mut action = [0.0f32; 2];
        let (mut tracked, mut tracked_in_view, mut searched) = (0, 0, 0);
        let mut before_rad_s = [0.0f64; 2];
        for _ in 0..3000 {
            policy.act(&env.view(), &mut action);
            let tracking = policy.search.is_none();
            let cap = policy.speed_cap_rad_s();
            assert!(cap[0].max(cap[1]) == if tracking { LOOK_AT_SPEED_RAD_S } else { SEARCH_SPEED_RAD_S });
            env.step_capped(&action, cap, ObservationOut { vec: &mut obs, maps: None });
            // Each joint keeps to its speed, or brakes down to it at the full 14 rad/s^2 (after a
            // lower cap: the search after tracking, the other axis' way grown longer).
            let after_rad_s = env.view().neck_velocity_rad_s();
            for axis in 0..2 {
                let (v, before) = (after_rad_s[axis].abs(), before_rad_s[axis].abs());
                assert!(v <= LOOK_AT_SPEED_RAD_S + 1e-9, "axis {axis}: {v} rad/s");
                assert!(v <= cap[axis] + 1e-9 || before - v >= 1.4 - 1e-9, "axis {axis}: {before} -> {v} rad/s, cap {}", cap[axis]);
            }
            before_rad_s = after_rad_s;
            if tracking {
                tracked += 1;
                tracked_in_view += usize::from(env.view().ball_visible());
            } else {
                searched += 1;
            }
        }
        assert!(tracked > 300 && searched > 30, "tracked {tracked}, searched {searched} steps");
        let in_view = tracked_in_view as f64 / tracked as f64;
        assert!(in_view > 0.6, "a tracked ball is in view {in_view:.2} of the steps");
    }

    #[test]
    fn both_axes_arrive_together_the_longer_at_the_given_speed() {
        assert_eq!(synchronised((0.0, 0.0), (1.0, 0.5), 6.0), [6.0, 3.0]);
        let [pan, tilt] = synchronised((0.0, 0.0), (-0.2, 0.8), 3.0);
        assert!((pan - 0.75).abs() < 1e-12 && tilt == 3.0);
        assert_eq!(synchronised((0.3, 0.2), (0.3, 0.2), 3.0), [3.0, 3.0]);
    }

    #[test]
    fn the_search_heads_to_the_nearest_keyframe_then_cycles() {
        let mut policy = TrackSearchBaseline::new();
        assert_eq!(policy.search_keyframe((0.8, 0.45)), (1.0, 0.5), "the nearest first");
        assert_eq!(policy.search_keyframe((0.95, 0.5)), (0.0, 0.5), "reached: the next one");
        assert_eq!(policy.search_keyframe((0.5, 0.5)), (0.0, 0.5), "on the way");
    }
}
