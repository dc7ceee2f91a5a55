//! The procedural robot position: a random walk whose velocity is resampled now and then,
//! stops now and then, and is pushed back into the field (SPEC section 2, "Robot position
//! generator").

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::push_back::push_back;
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};
use crate::rng::{chance, normal, uniform, SimRng};

/// Parameters of the robot position generator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotWalkConfig {
    /// Probability per step of drawing a new walk velocity, 1. Default 0.1.
    pub walk_probability: f64,
    /// Standard deviation of each walk velocity component, m/s. Default 0.3.
    pub walk_speed_sigma_m_s: f64,
    /// Probability per step of stopping (velocity set to zero), 1. Default 0.01.
    pub stop_probability: f64,
    /// Velocity at the start of an episode, m/s. Default [-0.1, -0.1].
    pub initial_velocity_m_s: [f64; 2],
    /// Lower bound of the uniform initial y, m (the upper bound is the field width, 6 m).
    /// Default 0.0; the `reference` profile uses 1.0.
    pub initial_y_min_m: f64,
    /// Speed per out-of-field axis that pushes the robot back onto the field, m/s. Default 1.0.
    pub push_back_speed_m_s: f64,
}

impl RobotWalkConfig {
    /// The thesis' robots (section 4.2.1): a new direction about every second at a walking
    /// pace of a few tenths of a m/s, starting anywhere on the field.
    pub fn thesis() -> Self {
        Self {
            walk_probability: 0.1,
            walk_speed_sigma_m_s: 0.3,
            stop_probability: 0.01,
            initial_velocity_m_s: [-0.1, -0.1],
            initial_y_min_m: 0.0,
            push_back_speed_m_s: 1.0,
        }
    }
}

impl Default for RobotWalkConfig {
    fn default() -> Self {
        Self::thesis()
    }
}

/// The state of one procedural robot position.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct RobotWalk {
    position_m: Vector2<f64>,
    velocity_m_s: Vector2<f64>,
}

impl RobotWalk {
    /// A robot at a uniform position, with the initial velocity. Draws x, then y.
    pub(super) fn new(cfg: &RobotWalkConfig, rng: &mut SimRng) -> Self {
        let x_m = uniform(rng, 0.0, FIELD_LENGTH_M);
        let y_m = uniform(rng, cfg.initial_y_min_m, FIELD_WIDTH_M);
        Self {
            position_m: Vector2::new(x_m, y_m),
            velocity_m_s: Vector2::from(cfg.initial_velocity_m_s),
        }
    }

    /// The current position, m.
    pub(super) fn position_m(&self) -> Vector2<f64> {
        self.position_m
    }

    /// One step. Draws: the walk Bernoulli, on a walk the normals n1, n2, then the stop
    /// Bernoulli (both Bernoullis every step).
    pub(super) fn step(&mut self, cfg: &RobotWalkConfig, dt_s: f64, rng: &mut SimRng) -> Vector2<f64> {
        if chance(rng, cfg.walk_probability) {
            let n1 = normal(rng);
            let n2 = normal(rng);
            self.velocity_m_s = cfg.walk_speed_sigma_m_s * Vector2::new(n1, n2);
        }
        if chance(rng, cfg.stop_probability) {
            self.velocity_m_s = Vector2::zeros();
        }
        self.position_m += self.velocity_m_s * dt_s;
        push_back(
            &mut self.position_m,
            &mut self.velocity_m_s,
            cfg.push_back_speed_m_s,
            dt_s,
        );
        self.position_m
    }
}

#[cfg(test)]
mod tests {
    use super::super::push_back::distance_outside_field_m;
    use super::*;
    use rand::SeedableRng;

    const DT_S: f64 = 0.1;

    /// (velocity before, velocity after) of every step, with the robot put back to the field
    /// centre before each step so that push-back never interferes.
    fn velocity_pairs(steps: usize) -> Vec<(Vector2<f64>, Vector2<f64>)> {
        let cfg = RobotWalkConfig::thesis();
        let mut rng = SimRng::seed_from_u64(5);
        let mut robot = RobotWalk::new(&cfg, &mut rng);
        (0..steps)
            .map(|_| {
                robot.position_m = Vector2::new(4.5, 3.0);
                let before = robot.velocity_m_s;
                robot.step(&cfg, DT_S, &mut rng);
                (before, robot.velocity_m_s)
            })
            .collect()
    }

    #[test]
    fn walk_velocity_is_resampled_at_the_configured_rate() {
        let pairs = velocity_pairs(200_000);
        let walks = pairs
            .iter()
            .filter(|(b, a)| a != b && *a != Vector2::zeros())
            .count();
        let rate = walks as f64 / pairs.len() as f64;
        assert!((rate - 0.1 * 0.99).abs() < 0.003, "walk rate {rate}");
    }

    #[test]
    fn robots_stop_at_the_configured_rate() {
        let pairs = velocity_pairs(400_000);
        let moving: Vec<_> = pairs.iter().filter(|(b, _)| *b != Vector2::zeros()).collect();
        let stops = moving.iter().filter(|(_, a)| *a == Vector2::zeros()).count();
        let rate = stops as f64 / moving.len() as f64;
        assert!((rate - 0.01).abs() < 0.001, "stop rate {rate}");
    }

    #[test]
    fn walk_components_have_the_configured_sigma() {
        let resampled: Vec<f64> = velocity_pairs(200_000)
            .iter()
            .filter(|(b, a)| a != b && *a != Vector2::zeros())
            .flat_map(|(_, a)| [a.x, a.y])
            .collect();
        let variance = resampled.iter().map(|v| v * v).sum::<f64>() / resampled.len() as f64;
        assert!(
            (variance.sqrt() - 0.3).abs() < 0.01,
            "walk sigma {}",
            variance.sqrt()
        );
    }

    #[test]
    fn robots_stay_on_the_field_within_a_few_centimetres() {
        let cfg = RobotWalkConfig::thesis();
        let mut rng = SimRng::seed_from_u64(9);
        let mut robot = RobotWalk::new(&cfg, &mut rng);
        let mut max_out_m: f64 = 0.0;
        for _ in 0..200_000 {
            let p_m = robot.step(&cfg, DT_S, &mut rng);
            max_out_m = max_out_m.max(distance_outside_field_m(p_m));
        }
        assert!(max_out_m < 0.05, "robot {max_out_m} m outside the field");
    }

    #[test]
    fn initial_state_follows_the_config() {
        let cfg = RobotWalkConfig {
            initial_y_min_m: 1.0,
            ..RobotWalkConfig::thesis()
        };
        let mut rng = SimRng::seed_from_u64(2);
        let robots: Vec<_> = (0..2_000).map(|_| RobotWalk::new(&cfg, &mut rng)).collect();
        assert!(robots.iter().all(|r| r.velocity_m_s == Vector2::new(-0.1, -0.1)));
        assert!(robots
            .iter()
            .all(|r| (1.0..6.0).contains(&r.position_m.y) && (0.0..9.0).contains(&r.position_m.x)));
        let min_y_m = robots
            .iter()
            .map(|r| r.position_m.y)
            .fold(f64::INFINITY, f64::min);
        assert!(
            min_y_m < 1.05,
            "initial y does not reach its lower bound: {min_y_m}"
        );
    }
}
