//! The world model the agent tries to keep confident (SPEC section 5).
//!
//! For each observed object (the ball, then the observed robots in slot order) it keeps a
//! confidence in [0, 1] and the last position it was seen at. Confidence decays linearly every
//! step and jumps to 1 when the object is visible.

use nalgebra::Vector2;

use serde::{Deserialize, Serialize};

use crate::field::NUM_OBSERVED_ROBOTS;

/// The world model the agent keeps confident (SPEC section 5).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct WorldModelConfig {
    /// Linear confidence decay, 1/s. Default 0.1 (10 s from 1 to 0).
    pub confidence_decay_per_s: f64,
}

impl Default for WorldModelConfig {
    fn default() -> Self {
        WorldModelConfig {
            confidence_decay_per_s: 0.1,
        }
    }
}

/// One object's estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Last-seen position, field frame, metres. (0, 0) before the first sighting.
    pub position_m: Vector2<f64>,
    /// Confidence in [0, 1]; 0 before the first sighting.
    pub confidence: f64,
    /// Steps since the last sighting (`u32::MAX` before the first). Confidence is computed
    /// from it as `1 - n * decay`, so it reaches exactly 0 after `1 / decay` steps instead of
    /// drifting by the rounding of repeated subtraction.
    steps_unseen: u32,
}

impl Default for Estimate {
    fn default() -> Self {
        Estimate {
            position_m: Vector2::zeros(),
            confidence: 0.0,
            steps_unseen: u32::MAX,
        }
    }
}

impl Estimate {
    /// An estimate as an external world model reports it (a robot's, for the head-behaviour
    /// node): last position, metres, and confidence in [0, 1]. It carries no sighting count,
    /// so it is for building observations; [`update`](Self::update) treats it as never seen.
    pub fn reported(position_m: Vector2<f64>, confidence: f64) -> Self {
        Estimate {
            position_m,
            confidence,
            steps_unseen: u32::MAX,
        }
    }

    /// One step: decay by `decay_per_step` (never below 0), then refresh when `seen_at` is given.
    #[inline]
    pub fn update(&mut self, decay_per_step: f64, seen_at: Option<Vector2<f64>>) {
        match seen_at {
            Some(position_m) => {
                self.steps_unseen = 0;
                self.confidence = 1.0;
                self.position_m = position_m;
            }
            None => {
                self.steps_unseen = self.steps_unseen.saturating_add(1);
                self.confidence = (1.0 - f64::from(self.steps_unseen) * decay_per_step).max(0.0);
            }
        }
    }
}

/// Ball and robot estimates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WorldModel {
    /// The ball.
    pub ball: Estimate,
    /// The observed robots, in the episode's observation slot order.
    pub robots: [Estimate; NUM_OBSERVED_ROBOTS],
}

impl WorldModel {
    /// Mean confidence of the robot estimates.
    pub fn mean_robot_confidence(&self) -> f64 {
        self.robots.iter().map(|e| e.confidence).sum::<f64>() / NUM_OBSERVED_ROBOTS as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn confidence_reaches_zero_after_exactly_100_unseen_steps() {
        let decay_per_step = 0.1 * 0.1;
        let mut e = Estimate::default();
        e.update(decay_per_step, Some(Vector2::new(1.0, 2.0)));
        assert_eq!(e.confidence, 1.0);
        for step in 1..=100 {
            e.update(decay_per_step, None);
            if step < 100 {
                assert!(e.confidence > 0.0, "confidence hit 0 early, at step {step}");
            }
        }
        assert_eq!(e.confidence, 0.0);
        e.update(decay_per_step, None);
        assert_eq!(e.confidence, 0.0);
        assert_eq!(
            e.position_m,
            Vector2::new(1.0, 2.0),
            "the last-seen position is kept"
        );
    }

    #[test]
    fn sighting_refreshes_confidence_and_position() {
        let mut e = Estimate::default();
        e.update(0.01, None);
        assert_eq!(e.confidence, 0.0, "never seen stays at 0");
        e.update(0.01, Some(Vector2::new(4.0, 5.0)));
        assert_eq!((e.position_m, e.confidence), (Vector2::new(4.0, 5.0), 1.0));
        e.update(0.01, None);
        assert!((e.confidence - 0.99).abs() < 1e-12);
    }
}
