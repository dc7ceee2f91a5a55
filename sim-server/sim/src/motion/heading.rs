//! The procedural robot heading: a yaw rate that is resampled now and then and stops now and
//! then (SPEC section 2, "Robot heading generator").

use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

use crate::rng::{chance, normal, uniform, SimRng};

/// Parameters of the robot heading generator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeadingTurnConfig {
    /// Probability per step of drawing a new yaw rate, 1. Default 0.1.
    pub turn_probability: f64,
    /// Standard deviation of a new yaw rate, rad/s. Default 0.5.
    pub yaw_rate_sigma_rad_s: f64,
    /// Probability per step of stopping the turn (yaw rate set to zero), 1. Default 0.01.
    pub stop_probability: f64,
}

impl HeadingTurnConfig {
    /// The thesis' robots (section 4.2.1): a new turn about every second, at most a few tenths
    /// of a radian per second.
    pub fn thesis() -> Self {
        Self {
            turn_probability: 0.1,
            yaw_rate_sigma_rad_s: 0.5,
            stop_probability: 0.01,
        }
    }
}

impl Default for HeadingTurnConfig {
    fn default() -> Self {
        Self::thesis()
    }
}

/// The state of one procedural robot heading.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct HeadingTurn {
    yaw_rad: f64,
    yaw_rate_rad_s: f64,
}

impl HeadingTurn {
    /// A heading uniform in [0, 2 pi), not turning. Draws the yaw.
    pub(super) fn new(rng: &mut SimRng) -> Self {
        Self {
            yaw_rad: uniform(rng, 0.0, TAU),
            yaw_rate_rad_s: 0.0,
        }
    }

    /// The current yaw, rad (integrated, not reduced to a range).
    pub(super) fn yaw_rad(&self) -> f64 {
        self.yaw_rad
    }

    /// One step. Draws: the turn Bernoulli, on a turn one normal, then the stop Bernoulli
    /// (both Bernoullis every step).
    pub(super) fn step(&mut self, cfg: &HeadingTurnConfig, dt_s: f64, rng: &mut SimRng) -> f64 {
        if chance(rng, cfg.turn_probability) {
            self.yaw_rate_rad_s = normal(rng) * cfg.yaw_rate_sigma_rad_s;
        }
        if chance(rng, cfg.stop_probability) {
            self.yaw_rate_rad_s = 0.0;
        }
        self.yaw_rad += self.yaw_rate_rad_s * dt_s;
        self.yaw_rad
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    const DT_S: f64 = 0.1;

    /// (rate before, rate after, yaw before, yaw after) of every step.
    fn steps(n: usize) -> Vec<(f64, f64, f64, f64)> {
        let cfg = HeadingTurnConfig::thesis();
        let mut rng = SimRng::seed_from_u64(4);
        let mut heading = HeadingTurn::new(&mut rng);
        (0..n)
            .map(|_| {
                let (rate_before, yaw_before) = (heading.yaw_rate_rad_s, heading.yaw_rad);
                heading.step(&cfg, DT_S, &mut rng);
                (rate_before, heading.yaw_rate_rad_s, yaw_before, heading.yaw_rad)
            })
            .collect()
    }

    #[test]
    fn yaw_rate_is_resampled_at_the_configured_rate_and_sigma() {
        let all = steps(200_000);
        let turns: Vec<f64> = all
            .iter()
            .filter(|(b, a, ..)| a != b && *a != 0.0)
            .map(|s| s.1)
            .collect();
        let rate = turns.len() as f64 / all.len() as f64;
        assert!((rate - 0.1 * 0.99).abs() < 0.003, "turn rate {rate}");
        let sigma = (turns.iter().map(|w| w * w).sum::<f64>() / turns.len() as f64).sqrt();
        assert!((sigma - 0.5).abs() < 0.02, "yaw rate sigma {sigma}");
    }

    #[test]
    fn turns_stop_at_the_configured_rate() {
        let all = steps(400_000);
        let turning: Vec<_> = all.iter().filter(|(b, ..)| *b != 0.0).collect();
        let stops = turning.iter().filter(|(_, a, ..)| *a == 0.0).count();
        let rate = stops as f64 / turning.len() as f64;
        assert!((rate - 0.01).abs() < 0.001, "stop rate {rate}");
    }

    #[test]
    fn yaw_integrates_the_new_rate() {
        for (_, rate_rad_s, before_rad, after_rad) in steps(1_000) {
            assert_eq!(after_rad, before_rad + rate_rad_s * DT_S);
        }
    }

    #[test]
    fn initial_heading_is_uniform_and_still() {
        let mut rng = SimRng::seed_from_u64(8);
        let headings: Vec<_> = (0..4_000).map(|_| HeadingTurn::new(&mut rng)).collect();
        assert!(headings
            .iter()
            .all(|h| h.yaw_rate_rad_s == 0.0 && (0.0..TAU).contains(&h.yaw_rad)));
        let mean_rad = headings.iter().map(|h| h.yaw_rad).sum::<f64>() / headings.len() as f64;
        assert!(
            (mean_rad - std::f64::consts::PI).abs() < 0.1,
            "mean initial yaw {mean_rad}"
        );
    }
}
