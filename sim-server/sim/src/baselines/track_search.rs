//! The `track-search` baseline (SPEC section 12.4), the shape of a hand-written RoboCup head
//! behaviour: while the world model's ball confidence is at least `TRACK_MIN_CONFIDENCE`, look
//! at the ball's estimated position (the look-at of the Absolute action; the env's joint speed
//! limit applies); otherwise run the static search pattern, starting from the keyframe nearest
//! the current head position. Like the entropy baseline it plans on the world model and the
//! agent's pose as the observation gives them (position and heading, no sway).

use super::static_pattern::StaticPatternBaseline;
use super::{write_position_action, HeadPolicy};
use crate::camera::BasePose;
use crate::env::EnvView;

/// The ball is tracked while its confidence is at least this.
pub const TRACK_MIN_CONFIDENCE: f64 = 0.5;

/// Tracks a confident ball, searches with the scan pattern otherwise.
#[derive(Clone, Debug, Default)]
pub struct TrackSearchBaseline {
    /// The search pattern while searching; `None` while tracking.
    search: Option<StaticPatternBaseline>,
}

impl TrackSearchBaseline {
    /// A fresh behaviour (it decides on the first step whether to track or search).
    pub fn new() -> Self {
        Self::default()
    }
}

impl HeadPolicy for TrackSearchBaseline {
    fn reset(&mut self) {
        *self = Self::new();
    }

    fn act(&mut self, env: &EnvView, action: &mut [f32]) {
        let ball = env.world_model().ball;
        let target_n = if ball.confidence >= TRACK_MIN_CONFIDENCE {
            self.search = None;
            let agent = env.robots()[0];
            let planning_pose = BasePose {
                x_m: agent.x_m,
                y_m: agent.y_m,
                yaw_rad: agent.yaw_rad,
                ..BasePose::default()
            };
            let camera = env.camera();
            let (pan_rad, tilt_rad) = env.neck_rad();
            let mode = crate::camera::LookAtMode::NearestReachable;
            let (pan_rad, tilt_rad) = camera.look_at(&planning_pose, ball.position_m, pan_rad, tilt_rad, mode);
            let limits = camera.limits();
            (limits.pan_n(pan_rad).clamp(0.0, 1.0), limits.tilt_n(tilt_rad).clamp(0.0, 1.0))
        } else {
            self.search
                .get_or_insert_with(|| StaticPatternBaseline::starting_nearest(env.neck_n()))
                .next_target()
        };
        write_position_action(target_n, action);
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
        for _ in 0..3000 {
            policy.act(&env.view(), &mut action);
            let tracking = policy.search.is_none();
            env.step(&action, ObservationOut { vec: &mut obs, maps: None });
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
}
