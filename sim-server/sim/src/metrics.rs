//! Per-episode metrics: the thesis' evaluation numbers, accumulated step by step, and the
//! localised fractions of SPEC section 12.3 (defined here, once, for every evaluation output).

use serde::{Deserialize, Serialize};

use crate::field::NUM_OBSERVED_ROBOTS;
use crate::world_model::WorldModel;

/// Evaluation metrics; none changes what a policy sees or is rewarded for.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsConfig {
    /// Resolution of the per-episode field coverage counts (steps each cell spent in view),
    /// cells per metre; 0 (the default) counts nothing, which keeps training steps cheaper.
    pub coverage_cells_per_m: u32,
    /// An estimate counts as localised within this distance of the true position, metres.
    /// Default 0.5 (SPEC section 12.3).
    pub localised_radius_m: f64,
    /// An estimate counts as localised from this confidence on. Default 0.5.
    pub localised_min_confidence: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        MetricsConfig {
            coverage_cells_per_m: 0,
            localised_radius_m: 0.5,
            localised_min_confidence: 0.5,
        }
    }
}

/// What one finished episode achieved (its JSON form is the worker's `episode_summary`
/// attribute).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct EpisodeSummary {
    /// Sum of rewards.
    pub episode_return: f64,
    /// Number of steps.
    pub length: u32,
    /// Mean over steps of the ball confidence (the thesis metric).
    pub mean_ball_confidence: f64,
    /// Mean over steps of the mean robot confidence (the thesis metric).
    pub mean_robot_confidence: f64,
    /// Standard deviation over steps of the ball confidence.
    pub std_ball_confidence: f64,
    /// Standard deviation over steps of the mean robot confidence.
    pub std_robot_confidence: f64,
    /// Fraction of steps with the ball in view.
    pub ball_visible_fraction: f64,
    /// Mean number of observed robots in view per step.
    pub mean_visible_robots: f64,
    /// Fraction of steps in which the world model's ball estimate is localised: within
    /// `localised_radius_m` of the true ball with confidence at least
    /// `localised_min_confidence` (SPEC section 12.3; phantoms and stale estimates do not count).
    pub ball_localised_fraction: f64,
    /// Mean over steps of the fraction of observed robots whose estimate is localised.
    pub robots_localised_fraction: f64,
}

/// Running sums for one episode.
#[derive(Clone, Copy, Debug, Default)]
pub struct EpisodeAccumulator {
    episode_return: f64,
    length: u32,
    ball_confidence: (f64, f64),
    robot_confidence: (f64, f64),
    ball_visible_steps: u32,
    visible_robots: u64,
    ball_localised_steps: u32,
    robots_localised: u64,
}

fn mean_std((sum, sum_sq): (f64, f64), n: f64) -> (f64, f64) {
    let mean = sum / n;
    (mean, (sum_sq / n - mean * mean).max(0.0).sqrt())
}

impl EpisodeAccumulator {
    /// Adds one step; `localised` is (ball localised, number of robots localised).
    #[inline]
    pub fn add(
        &mut self,
        reward: f64,
        world_model: &WorldModel,
        ball_visible: bool,
        visible_robots: usize,
        localised: (bool, usize),
    ) {
        debug_assert!(visible_robots <= NUM_OBSERVED_ROBOTS);
        let c_ball = world_model.ball.confidence;
        let c_robots = world_model.mean_robot_confidence();
        self.episode_return += reward;
        self.length += 1;
        self.ball_confidence.0 += c_ball;
        self.ball_confidence.1 += c_ball * c_ball;
        self.robot_confidence.0 += c_robots;
        self.robot_confidence.1 += c_robots * c_robots;
        self.ball_visible_steps += u32::from(ball_visible);
        self.visible_robots += visible_robots as u64;
        self.ball_localised_steps += u32::from(localised.0);
        self.robots_localised += localised.1 as u64;
    }

    /// The summary so far (all zeros before the first step).
    pub fn summary(&self) -> EpisodeSummary {
        if self.length == 0 {
            return EpisodeSummary::default();
        }
        let n = f64::from(self.length);
        let (mean_ball_confidence, std_ball_confidence) = mean_std(self.ball_confidence, n);
        let (mean_robot_confidence, std_robot_confidence) = mean_std(self.robot_confidence, n);
        EpisodeSummary {
            episode_return: self.episode_return,
            length: self.length,
            mean_ball_confidence,
            mean_robot_confidence,
            std_ball_confidence,
            std_robot_confidence,
            ball_visible_fraction: f64::from(self.ball_visible_steps) / n,
            mean_visible_robots: self.visible_robots as f64 / n,
            ball_localised_fraction: f64::from(self.ball_localised_steps) / n,
            robots_localised_fraction: self.robots_localised as f64 / (n * NUM_OBSERVED_ROBOTS as f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_means_and_stds_over_steps() {
        let mut acc = EpisodeAccumulator::default();
        let mut wm = WorldModel::default();
        acc.add(1.0, &wm, false, 0, (false, 0));
        wm.ball.update(0.0, Some(nalgebra::Vector2::zeros()));
        acc.add(2.0, &wm, true, 3, (true, 2));
        let s = acc.summary();
        assert_eq!((s.episode_return, s.length), (3.0, 2));
        assert!((s.mean_ball_confidence - 0.5).abs() < 1e-12);
        assert!((s.std_ball_confidence - 0.5).abs() < 1e-12);
        assert_eq!(s.ball_visible_fraction, 0.5);
        assert_eq!(s.mean_visible_robots, 1.5);
        assert_eq!(s.mean_robot_confidence, 0.0);
        assert_eq!(s.ball_localised_fraction, 0.5);
        assert!((s.robots_localised_fraction - 1.0 / 3.0).abs() < 1e-12);
    }
}
