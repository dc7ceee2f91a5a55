//! The procedural ball: rare random kicks, friction, and a push back into the field
//! (SPEC section 2, "Ball generator").

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use super::push_back::push_back;
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};
use crate::rng::{chance, normal, uniform, SimRng};

/// Parameters of the ball generator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BallGeneratorConfig {
    /// Probability per step of a kick while the ball is (nearly) at rest, 1. Default 0.01.
    pub kick_probability: f64,
    /// Standard deviation of each kick velocity component, m/s. Default 5.0.
    pub kick_speed_sigma_m_s: f64,
    /// The ball can only be kicked while its speed is at most this, m/s. Default 0.01.
    pub kick_max_speed_m_s: f64,
    /// Factor the velocity is multiplied by every step, 1 (1 = no friction). Default 0.8.
    pub friction: f64,
    /// Speed per out-of-field axis that pushes the ball back onto the field, m/s. Default 1.0.
    pub push_back_speed_m_s: f64,
}

impl BallGeneratorConfig {
    /// The thesis' ball (section 4.2.1): about one kick every 10 s of rest, stopping in ~3 s.
    pub fn thesis() -> Self {
        Self {
            kick_probability: 0.01,
            kick_speed_sigma_m_s: 5.0,
            kick_max_speed_m_s: 0.01,
            friction: 0.8,
            push_back_speed_m_s: 1.0,
        }
    }
}

impl Default for BallGeneratorConfig {
    fn default() -> Self {
        Self::thesis()
    }
}

/// The state of one procedural ball.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct BallGenerator {
    position_m: Vector2<f64>,
    velocity_m_s: Vector2<f64>,
}

impl BallGenerator {
    /// A ball at rest at a uniform position on the field. Draws x, then y.
    pub(super) fn new(rng: &mut SimRng) -> Self {
        let x_m = uniform(rng, 0.0, FIELD_LENGTH_M);
        let y_m = uniform(rng, 0.0, FIELD_WIDTH_M);
        Self {
            position_m: Vector2::new(x_m, y_m),
            velocity_m_s: Vector2::zeros(),
        }
    }

    /// The current position, m.
    pub(super) fn position_m(&self) -> Vector2<f64> {
        self.position_m
    }

    /// One step. Draws, only while |v| <= `kick_max_speed_m_s`: the kick Bernoulli, then on a
    /// kick the normals n1, n2. Nothing else is random.
    pub(super) fn step(&mut self, cfg: &BallGeneratorConfig, dt_s: f64, rng: &mut SimRng) -> Vector2<f64> {
        if self.velocity_m_s.norm() <= cfg.kick_max_speed_m_s && chance(rng, cfg.kick_probability) {
            let n1 = normal(rng);
            let n2 = normal(rng);
            self.velocity_m_s = cfg.kick_speed_sigma_m_s * Vector2::new(n1, n2);
        }
        self.position_m += self.velocity_m_s * dt_s;
        self.velocity_m_s *= cfg.friction;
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
    use crate::field::is_inside_field;
    use rand::SeedableRng;

    const DT_S: f64 = 0.1;
    const CENTRE_M: Vector2<f64> = Vector2::new(4.5, 3.0);

    /// Runs `steps` steps with the ball put back to the centre before each one (so push-back
    /// never interferes) and returns (velocity before, velocity after) of every step.
    fn velocity_pairs(steps: usize) -> Vec<(Vector2<f64>, Vector2<f64>)> {
        let cfg = BallGeneratorConfig::thesis();
        let mut rng = SimRng::seed_from_u64(7);
        let mut ball = BallGenerator::new(&mut rng);
        (0..steps)
            .map(|_| {
                ball.position_m = CENTRE_M;
                let before = ball.velocity_m_s;
                ball.step(&cfg, DT_S, &mut rng);
                (before, ball.velocity_m_s)
            })
            .collect()
    }

    fn is_kick(cfg: &BallGeneratorConfig, before: Vector2<f64>, after: Vector2<f64>) -> bool {
        after != before * cfg.friction
    }

    #[test]
    fn kicks_happen_at_the_configured_rate_while_the_ball_rests() {
        let cfg = BallGeneratorConfig::thesis();
        let pairs = velocity_pairs(400_000);
        let resting: Vec<_> = pairs
            .iter()
            .filter(|(b, _)| b.norm() <= cfg.kick_max_speed_m_s)
            .collect();
        let kicks = resting.iter().filter(|(b, a)| is_kick(&cfg, *b, *a)).count();
        let rate = kicks as f64 / resting.len() as f64;
        assert!(resting.len() > 100_000, "the ball should rest most of the time");
        assert!((rate - 0.01).abs() < 0.001, "kick rate {rate}");
    }

    #[test]
    fn kick_components_have_the_configured_sigma() {
        let cfg = BallGeneratorConfig::thesis();
        let kicks: Vec<f64> = velocity_pairs(400_000)
            .iter()
            .filter(|(b, a)| is_kick(&cfg, *b, *a))
            .flat_map(|(_, a)| [a.x / cfg.friction, a.y / cfg.friction])
            .collect();
        let variance = kicks.iter().map(|v| v * v).sum::<f64>() / kicks.len() as f64;
        assert!(
            (variance.sqrt() - 5.0).abs() < 0.3,
            "kick sigma {}",
            variance.sqrt()
        );
    }

    #[test]
    fn a_moving_ball_is_never_kicked_and_slows_by_exactly_the_friction() {
        let cfg = BallGeneratorConfig::thesis();
        let moving: Vec<_> = velocity_pairs(100_000)
            .into_iter()
            .filter(|(b, _)| b.norm() > cfg.kick_max_speed_m_s)
            .collect();
        assert!(moving.len() > 1_000);
        for (before, after) in moving {
            assert_eq!(after, before * 0.8);
        }
    }

    #[test]
    fn the_ball_starts_at_rest_anywhere_on_the_field() {
        let mut rng = SimRng::seed_from_u64(3);
        let balls: Vec<_> = (0..2_000).map(|_| BallGenerator::new(&mut rng)).collect();
        assert!(balls
            .iter()
            .all(|b| b.velocity_m_s == Vector2::zeros() && is_inside_field(b.position_m)));
        let max_x_m = balls.iter().map(|b| b.position_m.x).fold(0.0, f64::max);
        let max_y_m = balls.iter().map(|b| b.position_m.y).fold(0.0, f64::max);
        assert!(
            max_x_m > 8.9 && max_y_m > 5.9,
            "not spread over the field: {max_x_m} {max_y_m}"
        );
    }

    #[test]
    fn the_ball_is_pushed_back_and_stays_near_the_field() {
        let cfg = BallGeneratorConfig::thesis();
        let mut rng = SimRng::seed_from_u64(11);
        let mut ball = BallGenerator::new(&mut rng);
        let mut outside_steps = 0;
        for _ in 0..200_000 {
            let p_m = ball.step(&cfg, DT_S, &mut rng);
            let out_m = distance_outside_field_m(p_m);
            assert!(out_m < 2.0, "ball {out_m} m outside the field");
            outside_steps += usize::from(out_m > 0.0);
        }
        assert!(
            outside_steps < 1_500,
            "ball outside the field in {outside_steps} steps"
        );
    }

    #[test]
    fn push_back_sets_the_back_velocity_and_moves_once_more() {
        let cfg = BallGeneratorConfig::thesis();
        let mut rng = SimRng::seed_from_u64(0);
        let mut ball = BallGenerator {
            position_m: Vector2::new(8.95, 3.0),
            velocity_m_s: Vector2::new(1.0, 0.0),
        };
        let p_m = ball.step(&cfg, DT_S, &mut rng);
        assert_eq!(ball.velocity_m_s, Vector2::new(-1.0, 0.0));
        assert!((p_m.x - (8.95 + 0.1 - 0.1)).abs() < 1e-12 && p_m.y == 3.0);
    }
}
