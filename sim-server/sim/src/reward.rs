//! The reward (SPEC section 9), computed from the state after the step.
//!
//! r = base + w_ball_vis [ball visible] + w_robot_vis (visible robots / 3)
//!   + w_ball_conf c_ball + w_robot_conf mean(c_robots)
//!   + w_ball_loc [ball localised] + w_robots_loc (localised robots / 3)
//!   + w_cov_mean mean(view history)/255 + w_cov_std std(view history)/255
//!   + w_demo (pan_n - (sin(2 pi t / 10 s) + 1)/2)^2

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::field::NUM_OBSERVED_ROBOTS;
use crate::world_model::WorldModel;

/// Reward weights (SPEC section 9). All dimensionless, per step.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Constant added every step. Default 0 (Demonstration configurations: 1).
    pub base: f64,
    /// Weight of [ball visible]. Default 1.
    pub ball_visible: f64,
    /// Weight of (visible robots / 3). Default 1.
    pub robot_visible: f64,
    /// Weight of the ball's world-model confidence. Default 0.
    pub ball_confidence: f64,
    /// Weight of the mean robot confidence. Default 0.
    pub robot_confidence: f64,
    /// Weight of [the ball is localised] (SPEC 12.3: its estimate within
    /// `metrics.localised_radius_m` of the truth at confidence >= `localised_min_confidence`;
    /// a training signal from the simulation's ground truth). Default 0.
    pub ball_localised: f64,
    /// Weight of (localised robots / 3), as `ball_localised`. Default 0.
    pub robots_localised: f64,
    /// Weight of mean(view history) / 255. Default 0.
    pub coverage_mean: f64,
    /// Weight of std(view history) / 255. Default 0.
    pub coverage_std: f64,
    /// Weight of (pan_n - demonstration)^2. Default 0 (Demonstration configurations: -1).
    pub demonstration: f64,
    /// Period of the pan demonstration sine, seconds. Default 10.
    pub demonstration_period_s: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            base: 0.0,
            ball_visible: 1.0,
            robot_visible: 1.0,
            ball_confidence: 0.0,
            robot_confidence: 0.0,
            ball_localised: 0.0,
            robots_localised: 0.0,
            coverage_mean: 0.0,
            coverage_std: 0.0,
            demonstration: 0.0,
            demonstration_period_s: 10.0,
        }
    }
}

impl RewardConfig {
    /// Whether the reward needs the view history (coverage terms).
    pub fn uses_coverage(&self) -> bool {
        self.coverage_mean != 0.0 || self.coverage_std != 0.0
    }
}

/// What the reward is computed from.
#[derive(Clone, Copy, Debug)]
pub struct RewardInputs<'a> {
    /// Whether the ball is in view this step.
    pub ball_visible: bool,
    /// Number of observed robots in view this step.
    pub visible_robots: usize,
    /// The world model after this step's update.
    pub world_model: &'a WorldModel,
    /// Whether the ball is localised, and how many observed robots are (SPEC 12.3).
    pub localised: (bool, usize),
    /// Mean and std of the view history in [0, 255] (zeros when no coverage term is used).
    pub view_mean_std: (f64, f64),
    /// Current pan, normalised.
    pub pan_n: f64,
    /// Time of the demonstration, seconds (t = k dt with k already advanced).
    pub t_s: f64,
}

/// The demonstration's pan target at time `t_s`.
pub fn demonstration_pan_n(cfg: &RewardConfig, t_s: f64) -> f64 {
    ((TAU * t_s / cfg.demonstration_period_s).sin() + 1.0) / 2.0
}

/// The localisation terms; exactly 0 when both weights are (the thesis' reward is unchanged
/// to the bit).
fn localised_terms(cfg: &RewardConfig, (ball, robots): (bool, usize)) -> f64 {
    if cfg.ball_localised == 0.0 && cfg.robots_localised == 0.0 {
        return 0.0;
    }
    cfg.ball_localised * f64::from(u8::from(ball)) + cfg.robots_localised * robots as f64 / NUM_OBSERVED_ROBOTS as f64
}

/// The reward of one step.
pub fn reward(cfg: &RewardConfig, inputs: &RewardInputs) -> f64 {
    let wm = inputs.world_model;
    let ball_visible = if inputs.ball_visible { 1.0 } else { 0.0 };
    let demonstration = if cfg.demonstration == 0.0 {
        0.0
    } else {
        let error = inputs.pan_n - demonstration_pan_n(cfg, inputs.t_s);
        cfg.demonstration * error * error
    };
    cfg.base
        + cfg.ball_visible * ball_visible
        + cfg.robot_visible * inputs.visible_robots as f64 / NUM_OBSERVED_ROBOTS as f64
        + cfg.ball_confidence * wm.ball.confidence
        + cfg.robot_confidence * wm.mean_robot_confidence()
        + localised_terms(cfg, inputs.localised)
        + cfg.coverage_mean * inputs.view_mean_std.0 / 255.0
        + cfg.coverage_std * inputs.view_mean_std.1 / 255.0
        + demonstration
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(wm: &WorldModel) -> RewardInputs<'_> {
        RewardInputs {
            ball_visible: true,
            visible_robots: 2,
            world_model: wm,
            localised: (true, 1),
            view_mean_std: (51.0, 25.5),
            pan_n: 1.0,
            t_s: 2.5,
        }
    }

    #[test]
    fn thesis_weights_reward_visibility_only() {
        let wm = WorldModel::default();
        let r = reward(&RewardConfig::default(), &inputs(&wm));
        assert!((r - (1.0 + 2.0 / 3.0)).abs() < 1e-12);
    }

    #[test]
    fn every_weight_enters() {
        let mut wm = WorldModel::default();
        wm.ball.update(0.0, Some(nalgebra::Vector2::new(1.0, 1.0)));
        let cfg = RewardConfig {
            base: 1.0,
            ball_visible: 0.0,
            robot_visible: 0.0,
            ball_confidence: 2.0,
            robot_confidence: 3.0,
            ball_localised: 0.5,
            robots_localised: 0.3,
            coverage_mean: 5.0,
            coverage_std: 10.0,
            demonstration: -1.0,
            demonstration_period_s: 10.0,
        };
        let mut i = inputs(&wm);
        i.pan_n = 0.5;
        let r = reward(&cfg, &i);
        let expected = 1.0 + 2.0 * 1.0 + 3.0 * 0.0 + 0.5 + 0.3 / 3.0 + 5.0 * 0.2 + 10.0 * 0.1 - 0.25;
        assert!((r - expected).abs() < 1e-12, "{r} vs {expected}");
    }

    #[test]
    fn demonstration_has_a_10_s_period() {
        let cfg = RewardConfig::default();
        assert!((demonstration_pan_n(&cfg, 2.5) - 1.0).abs() < 1e-12);
        assert!((demonstration_pan_n(&cfg, 7.5) - 0.0).abs() < 1e-12);
        assert!((demonstration_pan_n(&cfg, 3.0) - demonstration_pan_n(&cfg, 13.0)).abs() < 1e-12);
    }
}
