//! Every parameter of one simulated environment, with its unit and default.
//!
//! [`EnvConfig`] gathers the sub-configurations (action, observation, reward, camera, joints,
//! world model, noise, motion). Defaults follow the thesis; [`Profile::Reference`] switches the
//! parameters where the author's reference code differs (SPEC section 11). Named presets for the
//! thesis configurations ([`EnvConfig::preset`], [`preset_names`]) and overrides from TOML/YAML
//! files ([`ConfigFile`]) live in the private submodules `presets` and `overrides`.

mod overrides;
mod presets;

use serde::{Deserialize, Serialize};

use crate::camera::{CameraConfig, LookAtMode};
use crate::motion::MotionConfig;
use crate::validate::{finite, non_negative, positive, require, Invalid};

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
    #[error("unknown profile `{0}`; available: default, reference")]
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

/// How the policy's action maps to neck joint targets (SPEC section 7).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// Normalised joint positions, 2 dims.
    Position,
    /// Normalised joint velocities, 2 dims (at most 0.05 per step).
    Velocity,
    /// Amplitudes and offsets of a sine scan pattern, 4 dims.
    Pattern,
    /// A field point to look at, 2 dims.
    Absolute,
}

impl ActionKind {
    /// Number of action dimensions, each in [-1, 1].
    pub fn dims(self) -> usize {
        match self {
            ActionKind::Pattern => 4,
            _ => 2,
        }
    }
}

/// Which action component drives the tilt joint of the Velocity action.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum VelocityTiltInput {
    /// Tilt follows a1 (the thesis).
    Own,
    /// Tilt follows a0 like the pan (the reference code's behaviour).
    Pan,
}

/// Action space parameters.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ActionConfig {
    /// The action space. Default: `pattern`.
    pub kind: ActionKind,
    /// Velocity action: the input of the tilt joint. Default `own` (reference: `pan`).
    pub velocity_tilt_input: VelocityTiltInput,
    /// Absolute action: how an unreachable look-at target is handled. Default
    /// `nearest_reachable` (reference: `reference_relative`).
    pub look_at: LookAtMode,
    /// Pattern action: period of the pan sine, seconds. Default 4.
    pub pattern_pan_period_s: f64,
    /// Pattern action: period of the tilt sine, seconds. Default 8 (half the pan frequency).
    pub pattern_tilt_period_s: f64,
}

impl Default for ActionConfig {
    fn default() -> Self {
        ActionConfig {
            kind: ActionKind::Pattern,
            velocity_tilt_input: VelocityTiltInput::Own,
            look_at: LookAtMode::NearestReachable,
            pattern_pan_period_s: 4.0,
            pattern_tilt_period_s: 8.0,
        }
    }
}

/// How the action-history observation encodes the previous action.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ActionHistoryEncoding {
    /// The action a in [0, 1] (the thesis).
    Unit,
    /// (a + 1) / 2 applied to the already mapped action, range [0.5, 1] (reference code).
    ReferenceDoubleMapped,
}

/// The optional two-channel feature maps (SPEC section 8).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    /// Whether the observation carries the maps (a dict observation). Default false.
    pub enabled: bool,
    /// Grid resolution, cells per metre. Default 10 (60 x 90 cells).
    pub cells_per_m: u32,
    /// Per-step multiplicative decay of the view history before truncation. Default 0.99.
    pub view_decay: f64,
    /// Whether channel 1 shows the world-model robot estimates (off in the thesis' CNN
    /// presets: channel 1 stays zero). Default false.
    pub robot_channel: bool,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            enabled: false,
            cells_per_m: 10,
            view_decay: 0.99,
            robot_channel: false,
        }
    }
}

/// Optional observation parts (SPEC section 8); base position, heading, neck joints and the
/// world-model estimates are always present.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ObservationConfig {
    /// Neck joints of the previous step (History configurations). Default false.
    pub neck_history: bool,
    /// Phase of the demonstration sine (Demonstration configurations). Default false.
    pub phase: bool,
    /// The previous action (History configurations). Default false.
    pub action_history: bool,
    /// Encoding of the action history. Default `unit` (reference: `reference_double_mapped`).
    pub action_history_encoding: ActionHistoryEncoding,
    /// Period of the phase sine, seconds. Default 10 (in phase with the demonstration).
    pub phase_period_s: f64,
    /// The feature maps.
    pub maps: MapConfig,
}

impl Default for ObservationConfig {
    fn default() -> Self {
        ObservationConfig {
            neck_history: false,
            phase: false,
            action_history: false,
            action_history_encoding: ActionHistoryEncoding::Unit,
            phase_period_s: 10.0,
            maps: MapConfig::default(),
        }
    }
}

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

/// What happens to a joint target outside the joint range.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum OutOfRangeTarget {
    /// Clipped to the range (the thesis).
    Clip,
    /// Ignored: the joint keeps its value on that axis (reference code).
    Ignore,
}

/// How joints reach their targets.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum JointMotion {
    /// At most `max_speed_rad_s` (the URDF limit).
    SpeedLimited,
    /// Instantly (reference code).
    Instant,
}

/// Neck joint actuation.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct JointConfig {
    /// Out-of-range targets. Default `clip` (reference: `ignore`).
    pub out_of_range_target: OutOfRangeTarget,
    /// Joint motion model. Default `speed_limited` (reference: `instant`).
    pub motion: JointMotion,
    /// Joint velocity limit, rad/s. Default 8.17 (Wolfgang-OP URDF).
    pub max_speed_rad_s: f64,
}

impl Default for JointConfig {
    fn default() -> Self {
        JointConfig {
            out_of_range_target: OutOfRangeTarget::Clip,
            motion: JointMotion::SpeedLimited,
            max_speed_rad_s: 8.17,
        }
    }
}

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

/// How an episode ends after `episode_steps`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeEnd {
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
    pub episode_end: EpisodeEnd,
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
    /// World model.
    pub world_model: WorldModelConfig,
    /// Pose noise.
    pub noise: NoiseConfig,
    /// Motion sources (generators or recorded games).
    pub motion: MotionConfig,
    /// Evaluation metrics beyond the always-kept episode summary.
    pub metrics: MetricsConfig,
}

/// Optional evaluation metrics; none changes what a policy sees or is rewarded for.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MetricsConfig {
    /// Resolution of the per-episode field coverage counts (steps each cell spent in view),
    /// cells per metre; 0 (the default) counts nothing, which keeps training steps cheaper.
    pub coverage_cells_per_m: u32,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            dt_s: 0.1,
            episode_steps: 4000,
            episode_end: EpisodeEnd::Truncated,
            first_observation: FirstObservation::FreshWorld,
            action: ActionConfig::default(),
            observation: ObservationConfig::default(),
            reward: RewardConfig::default(),
            camera: CameraConfig::default(),
            joints: JointConfig::default(),
            world_model: WorldModelConfig::default(),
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
