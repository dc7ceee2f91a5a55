//! The entropy-based sampling baseline (SPEC section 10, thesis 5.1).
//!
//! Each step it draws 20 joint samples q ~ N(q_last, 0.1^2) per joint, clipped to [0, 1], and
//! scores each: [ball estimate has c > 0.9 and would be visible from q] + (fraction of robot
//! estimates with c > 0.9 that would be visible from q) - ||q - q_last||. The best sample is
//! commanded and becomes q_last. It plans on the world-model estimates and the agent's pose as
//! the observation gives them (position and heading, no sway), not on the true world.

use nalgebra::Vector2;

use super::{write_position_action, HeadPolicy};
use crate::camera::{BasePose, Camera};
use crate::env::EnvView;
use crate::field::NUM_OBSERVED_ROBOTS;
use crate::rng::{normal, SimRng};
use crate::world_model::{Estimate, WorldModel};

/// Joint samples per step.
const SAMPLES: usize = 20;
/// Sampling sigma per joint, normalised units.
const SAMPLE_SIGMA_N: f64 = 0.1;
/// Only estimates more confident than this are planned for.
const CONFIDENT: f64 = 0.9;

/// Entropy-based sampling of the next joint position.
pub struct EntropyBaseline {
    rng: SimRng,
    /// The last commanded (pan_n, tilt_n).
    last_n: (f64, f64),
}

impl EntropyBaseline {
    /// Starts looking straight ahead at mid tilt, drawing from `rng`.
    pub fn new(rng: SimRng) -> Self {
        EntropyBaseline {
            rng,
            last_n: (0.5, 0.5),
        }
    }

    fn score(camera: &Camera, base: &BasePose, wm: &WorldModel, q: (f64, f64), last_n: (f64, f64)) -> f64 {
        let limits = camera.limits();
        let pose = camera.pose(base, limits.pan_rad(q.0), limits.tilt_rad(q.1));
        let confident_visible = |e: &Estimate| e.confidence > CONFIDENT && pose.is_visible(e.position_m);
        let ball = if confident_visible(&wm.ball) { 1.0 } else { 0.0 };
        let robots =
            wm.robots.iter().filter(|e| confident_visible(e)).count() as f64 / NUM_OBSERVED_ROBOTS as f64;
        ball + robots - Vector2::new(q.0 - last_n.0, q.1 - last_n.1).norm()
    }

    /// The next commanded (pan_n, tilt_n) for a planning pose and world model.
    pub fn choose(&mut self, camera: &Camera, base: &BasePose, wm: &WorldModel) -> (f64, f64) {
        let mut best = (f64::NEG_INFINITY, self.last_n);
        for _ in 0..SAMPLES {
            let q = (
                (self.last_n.0 + SAMPLE_SIGMA_N * normal(&mut self.rng)).clamp(0.0, 1.0),
                (self.last_n.1 + SAMPLE_SIGMA_N * normal(&mut self.rng)).clamp(0.0, 1.0),
            );
            let s = Self::score(camera, base, wm, q, self.last_n);
            if s > best.0 {
                best = (s, q);
            }
        }
        self.last_n = best.1;
        best.1
    }
}

impl HeadPolicy for EntropyBaseline {
    fn reset(&mut self) {
        self.last_n = (0.5, 0.5);
    }

    fn act(&mut self, env: &EnvView, action: &mut [f32]) {
        let agent = env.robots()[0];
        let planning_pose = BasePose {
            x_m: agent.x_m,
            y_m: agent.y_m,
            yaw_rad: agent.yaw_rad,
            ..BasePose::default()
        };
        write_position_action(
            self.choose(env.camera(), &planning_pose, env.world_model()),
            action,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraConfig;
    use crate::rng::episode_rng;

    #[test]
    fn turns_towards_a_confident_ball_and_ignores_unconfident_ones() {
        let camera = Camera::new(&CameraConfig::default());
        let base = BasePose {
            x_m: 4.5,
            y_m: 3.0,
            ..BasePose::default()
        };
        let mut wm = WorldModel::default();
        wm.ball.update(0.0, Some(Vector2::new(5.5, 4.2)));
        let mut policy = EntropyBaseline::new(episode_rng(0, 0, 0));
        let mut seen = 0;
        for _ in 0..50 {
            let q = policy.choose(&camera, &base, &wm);
            let limits = camera.limits();
            seen += usize::from(
                camera
                    .pose(&base, limits.pan_rad(q.0), limits.tilt_rad(q.1))
                    .is_visible(wm.ball.position_m),
            );
        }
        assert!(seen > 40, "keeps a confident ball in view ({seen}/50)");

        let mut idle = EntropyBaseline::new(episode_rng(0, 0, 0));
        let empty = WorldModel::default();
        let q = idle.choose(&camera, &base, &empty);
        assert!(
            (q.0 - 0.5).abs() < 0.1 && (q.1 - 0.5).abs() < 0.1,
            "with nothing to see it barely moves: {q:?}"
        );
    }
}
