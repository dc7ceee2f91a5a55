//! Every parameter of one simulated environment, with its unit and default.
//!
//! [`EnvConfig`] gathers the sub-configurations (action, observation, reward, camera, joints,
//! head dynamics, world model, detection, noise, motion, metrics); each is defined in the module it configures and
//! re-exported here, so `config::RewardConfig` and `reward::RewardConfig` are one type. Defaults follow the thesis; [`Profile::Reference`] switches the
//! parameters where the author's reference code differs (SPEC section 11), [`Profile::Game`]
//! adds the detection model, game scenes and head dynamics (SPEC section 12). Named presets for the
//! thesis configurations ([`EnvConfig::preset`], [`preset_names`]) and overrides from TOML/YAML
//! files ([`ConfigFile`]) live in the private submodules `presets` and `overrides`.

mod overrides;
mod presets;

use serde::{Deserialize, Serialize};

use crate::camera::CameraConfig;
use crate::motion::MotionConfig;
use crate::validate::{finite, non_negative, positive, require, Invalid};

pub use crate::action::{ActionConfig, ActionKind, JointConfig, JointMotion, OutOfRangeTarget, VelocityTiltInput};
pub use crate::camera::LookAtMode;
pub use crate::detection::DetectionConfig;
pub use crate::dynamics::HeadConfig;
pub use crate::maps::MapConfig;
pub use crate::metrics::MetricsConfig;
pub use crate::motion::{GameSceneConfig, MotionSource};
pub use crate::observation::{ActionHistoryEncoding, ObservationConfig};
pub use crate::reward::RewardConfig;
pub use crate::world_model::WorldModelConfig;
pub use overrides::{ConfigFile, ConfigFormat};
pub use presets::{preset_names, Profile};

/// An invalid configuration: the message names the offending key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// A key that no configuration has (a typo, or a key of another version).
    #[error("unknown configuration key `{key}`")]
    UnknownKey {
        /// Dotted path of the key, e.g. `reward.ball_visble`.
        key: String,
    },
    /// A value outside its allowed range, or of the wrong type.
    #[error("invalid value for `{key}`: {problem}")]
    InvalidValue {
        /// Dotted path of the key.
        key: String,
        /// What is wrong and what is allowed.
        problem: String,
    },
    /// A preset name that does not exist.
    #[error("unknown preset `{name}`; available: {available}")]
    UnknownPreset {
        /// The name asked for.
        name: String,
        /// Comma-separated list of valid names.
        available: String,
    },
    /// A profile name that does not exist.
    #[error("unknown profile `{0}`; available: thesis (alias: default), game, reference")]
    UnknownProfile(String),
    /// The configuration file could not be read or parsed.
    #[error("cannot read configuration file {path}: {problem}")]
    File {
        /// The file.
        path: String,
        /// The I/O or syntax error.
        problem: String,
    },
}

/// Domain randomisation: Gaussian noise on every pose, every step (SPEC section 2).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    /// Ball position sigma per axis, metres. Default 0.005.
    pub ball_position_sigma_m: f64,
    /// Robot position sigma per axis (the agent included), metres. Default 0.02.
    pub robot_position_sigma_m: f64,
    /// Robot roll/pitch/yaw sigma with generated motion, radians. Default 0.02
    /// (reference: 0.0 in the pattern and demonstration configs, 0.05 in the others).
    pub robot_orientation_sigma_rad: f64,
    /// Robot roll/pitch/yaw sigma when replaying game logs, radians. Default 0.02.
    pub recorded_robot_orientation_sigma_rad: f64,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        NoiseConfig {
            ball_position_sigma_m: 0.005,
            robot_position_sigma_m: 0.02,
            robot_orientation_sigma_rad: 0.02,
            recorded_robot_orientation_sigma_rad: 0.02,
        }
    }
}

/// How an episode ends at its time limit, after `episode_steps`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TimeLimitEnd {
    /// A time-limit truncation (the thesis: no terminal state exists).
    Truncated,
    /// A termination without truncation flag (reference code: gym `done`).
    Terminated,
}

/// What `reset` returns.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FirstObservation {
    /// The observation of the fresh world before any step.
    FreshWorld,
    /// All zeros (reference code).
    Zeros,
}

/// The full configuration of one environment.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// Control period, seconds. Default 0.1 (10 Hz).
    pub dt_s: f64,
    /// Steps per episode. Default 4000 = 400 s (reference: 4002).
    pub episode_steps: u32,
    /// How the last step ends the episode. Default `truncated` (reference: `terminated`).
    pub episode_end: TimeLimitEnd,
    /// The reset observation. Default `fresh_world` (reference: `zeros`).
    pub first_observation: FirstObservation,
    /// Action space.
    pub action: ActionConfig,
    /// Observation parts.
    pub observation: ObservationConfig,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Camera and its kinematic chain.
    pub camera: CameraConfig,
    /// Neck joint actuation.
    pub joints: JointConfig,
    /// Head dynamics: the acceleration limit of time-optimal joints, the pose-timing error.
    pub head: HeadConfig,
    /// World model.
    pub world_model: WorldModelConfig,
    /// The detection model (off by default; on in the `game` profile).
    pub detection: DetectionConfig,
    /// Pose noise.
    pub noise: NoiseConfig,
    /// Motion sources (generators or recorded games).
    pub motion: MotionConfig,
    /// Evaluation metrics beyond the always-kept episode summary.
    pub metrics: MetricsConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            dt_s: 0.1,
            episode_steps: 4000,
            episode_end: TimeLimitEnd::Truncated,
            first_observation: FirstObservation::FreshWorld,
            action: ActionConfig::default(),
            observation: ObservationConfig::default(),
            reward: RewardConfig::default(),
            camera: CameraConfig::default(),
            joints: JointConfig::default(),
            head: HeadConfig::default(),
            world_model: WorldModelConfig::default(),
            detection: DetectionConfig::default(),
            noise: NoiseConfig::default(),
            motion: MotionConfig::default(),
            metrics: MetricsConfig::default(),
        }
    }
}

impl EnvConfig {
    /// Checks every range; the error names the first offending key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check_ranges()
            .map_err(|(key, problem)| ConfigError::InvalidValue { key, problem })
    }

    fn check_ranges(&self) -> Result<(), Invalid> {
        positive("dt_s", self.dt_s)?;
        require(self.episode_steps >= 1, "episode_steps", "must be at least 1")?;
        positive("action.pattern_pan_period_s", self.action.pattern_pan_period_s)?;
        positive("action.pattern_tilt_period_s", self.action.pattern_tilt_period_s)?;
        positive("observation.phase_period_s", self.observation.phase_period_s)?;
        let maps = &self.observation.maps;
        require(
            (1..=100).contains(&maps.cells_per_m),
            "observation.maps.cells_per_m",
            "must be in 1..=100",
        )?;
        require(
            (0.0..=1.0).contains(&maps.view_decay),
            "observation.maps.view_decay",
            "must be in [0, 1]",
        )?;
        require(
            self.metrics.coverage_cells_per_m <= 20,
            "metrics.coverage_cells_per_m",
            "must be in 0..=20 (0: off)",
        )?;
        non_negative("metrics.localised_radius_m", self.metrics.localised_radius_m)?;
        require(
            (0.0..=1.0).contains(&self.metrics.localised_min_confidence),
            "metrics.localised_min_confidence",
            "must be in [0, 1]",
        )?;
        let r = &self.reward;
        for (key, v) in [
            ("reward.base", r.base),
            ("reward.ball_visible", r.ball_visible),
            ("reward.robot_visible", r.robot_visible),
            ("reward.ball_confidence", r.ball_confidence),
            ("reward.robot_confidence", r.robot_confidence),
            ("reward.coverage_mean", r.coverage_mean),
            ("reward.coverage_std", r.coverage_std),
            ("reward.demonstration", r.demonstration),
        ] {
            finite(key, v)?;
        }
        positive("reward.demonstration_period_s", r.demonstration_period_s)?;
        positive("joints.max_speed_rad_s", self.joints.max_speed_rad_s)?;
        non_negative(
            "world_model.confidence_decay_per_s",
            self.world_model.confidence_decay_per_s,
        )?;
        let n = &self.noise;
        non_negative("noise.ball_position_sigma_m", n.ball_position_sigma_m)?;
        non_negative("noise.robot_position_sigma_m", n.robot_position_sigma_m)?;
        non_negative("noise.robot_orientation_sigma_rad", n.robot_orientation_sigma_rad)?;
        non_negative(
            "noise.recorded_robot_orientation_sigma_rad",
            n.recorded_robot_orientation_sigma_rad,
        )?;
        self.camera
            .validate()
            .map_err(|(key, problem)| (format!("camera.{key}"), problem))?;
        self.detection
            .validate()
            .map_err(|(key, problem)| (format!("detection.{key}"), problem))?;
        self.head
            .validate()
            .map_err(|(key, problem)| (format!("head.{key}"), problem))?;
        self.motion
            .validate()
            .map_err(|(key, problem)| (format!("motion.{key}"), problem))
    }

    /// The orientation noise sigma in force: recorded games use their own.
    pub fn robot_orientation_sigma_rad(&self) -> f64 {
        if self.motion.game_logs.is_empty() {
            self.noise.robot_orientation_sigma_rad
        } else {
            self.noise.recorded_robot_orientation_sigma_rad
        }
    }

    /// The whole configuration as TOML text (for run records and the wire).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("EnvConfig always serialises to TOML")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_follow_the_thesis() {
        let cfg = EnvConfig::default();
        cfg.validate().unwrap();
        assert_eq!(cfg.episode_steps, 4000);
        assert_eq!(cfg.dt_s, 0.1);
        assert_eq!(cfg.reward.ball_visible, 1.0);
        assert_eq!(cfg.joints.max_speed_rad_s, 8.17);
    }

    #[test]
    fn out_of_range_values_name_their_key() {
        let mut cfg = EnvConfig::default();
        cfg.noise.ball_position_sigma_m = -1.0;
        let err = cfg.validate().unwrap_err();
        assert!(err.to_string().contains("noise.ball_position_sigma_m"), "{err}");
        let mut cfg = EnvConfig::default();
        cfg.observation.maps.view_decay = 1.5;
        assert!(cfg
            .validate()
            .unwrap_err()
            .to_string()
            .contains("observation.maps.view_decay"));
    }

    #[test]
    fn toml_round_trip_keeps_every_value() {
        let mut cfg = EnvConfig::default();
        cfg.reward.demonstration = -1.0;
        cfg.action.kind = ActionKind::Velocity;
        let back: EnvConfig = toml::from_str(&cfg.to_toml()).unwrap();
        assert_eq!(back, cfg);
    }
}
