//! Named presets for the thesis configurations (tables 5.1-5.3) and the three profiles.
//!
//! A preset is `<action>_<observation>` with action `pattern | position | velocity | absolute`
//! and observation `base | history | demo`, optionally followed by `_maps` for the feature-map
//! (CNN study) variant: `pattern_base`, `position_demo_maps`, ... The `thesis` profile (also
//! accepted as `default`, its name before the `game` profile existed) follows the thesis; the
//! `reference` profile reproduces the author's code (SPEC section 11); the `game` profile is
//! the thesis profile plus the detection model, game scenes and head dynamics (SPEC section 12).

use serde::{Deserialize, Serialize};

use super::{
    ActionHistoryEncoding, ActionKind, ConfigError, EnvConfig, TimeLimitEnd, FirstObservation, JointMotion,
    OutOfRangeTarget, VelocityTiltInput,
};
use crate::camera::{CameraChain, LookAtMode};
use crate::detection::DetectionConfig;
use crate::dynamics::HeadConfig;
use crate::motion::MotionSource;

/// Which set of behaviours the simulation follows: the thesis, the reference code where it
/// differs, or the thesis plus what a deployed head faces.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// The thesis' description (URDF chain, clipped and speed-limited joints, perfect
    /// detection, random-walk objects). Named `thesis`; `default` is accepted as an alias
    /// (its name before the `game` profile existed). The default when none is named.
    #[default]
    #[serde(alias = "default")]
    Thesis,
    /// The thesis profile plus the detection model (SPEC 12.1), game scenes (SPEC 12.2) and
    /// head dynamics (SPEC 12.5).
    Game,
    /// The author's reference implementation (point camera, instant joints, ...).
    Reference,
}

impl std::str::FromStr for Profile {
    type Err = ConfigError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "thesis" | "default" => Ok(Profile::Thesis),
            "game" => Ok(Profile::Game),
            "reference" => Ok(Profile::Reference),
            other => Err(ConfigError::UnknownProfile(other.to_string())),
        }
    }
}

impl Profile {
    /// Every profile.
    pub const ALL: [Profile; 3] = [Profile::Thesis, Profile::Game, Profile::Reference];

    /// The profile's name as written in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            Profile::Thesis => "thesis",
            Profile::Game => "game",
            Profile::Reference => "reference",
        }
    }
}

/// The observation variants of the thesis.
#[derive(Clone, Copy, PartialEq, Eq)]
enum ObservationVariant {
    Base,
    History,
    Demonstration,
}

const ACTIONS: [(&str, ActionKind); 4] = [
    ("pattern", ActionKind::Pattern),
    ("position", ActionKind::Position),
    ("velocity", ActionKind::Velocity),
    ("absolute", ActionKind::Absolute),
];
const OBSERVATIONS: [(&str, ObservationVariant); 3] = [
    ("base", ObservationVariant::Base),
    ("history", ObservationVariant::History),
    ("demo", ObservationVariant::Demonstration),
];

/// Every preset name, the `_maps` variants included.
pub fn preset_names() -> Vec<String> {
    let mut names = Vec::new();
    for (action, _) in ACTIONS {
        for (observation, _) in OBSERVATIONS {
            names.push(format!("{action}_{observation}"));
            names.push(format!("{action}_{observation}_maps"));
        }
    }
    names
}

fn parse_preset(name: &str) -> Option<(ActionKind, ObservationVariant, bool)> {
    let (stem, maps) = match name.strip_suffix("_maps") {
        Some(stem) => (stem, true),
        None => (name, false),
    };
    let (action, observation) = stem.split_once('_')?;
    let action = ACTIONS.iter().find(|(n, _)| *n == action)?.1;
    let observation = OBSERVATIONS.iter().find(|(n, _)| *n == observation)?.1;
    Some((action, observation, maps))
}

impl EnvConfig {
    /// The configuration of a named preset under a profile.
    pub fn preset(name: &str, profile: Profile) -> Result<EnvConfig, ConfigError> {
        let (action, observation, maps) = parse_preset(name).ok_or_else(|| ConfigError::UnknownPreset {
            name: name.to_string(),
            available: preset_names().join(", "),
        })?;
        let mut cfg = EnvConfig::default();
        cfg.action.kind = action;
        match observation {
            ObservationVariant::Base => {}
            ObservationVariant::History => {
                cfg.observation.neck_history = true;
                cfg.observation.action_history = true;
            }
            ObservationVariant::Demonstration => {
                cfg.observation.phase = true;
                cfg.reward.base = 1.0;
                cfg.reward.demonstration = -1.0;
            }
        }
        cfg.observation.maps.enabled = maps;
        match profile {
            Profile::Thesis => {}
            Profile::Game => apply_game_profile(&mut cfg),
            Profile::Reference => apply_reference_profile(&mut cfg, observation),
        }
        Ok(cfg)
    }
}

/// SPEC section 12: the thesis profile plus the detection model, game scenes and the head
/// dynamics (time-optimal joints, pose timing).
fn apply_game_profile(cfg: &mut EnvConfig) {
    cfg.detection = DetectionConfig::game();
    cfg.motion.source = MotionSource::Game;
    cfg.joints.motion = JointMotion::TimeOptimal;
    cfg.head = HeadConfig::game();
}

/// The reference code's behaviour, SPEC section 11, one line per table row.
fn apply_reference_profile(cfg: &mut EnvConfig, observation: ObservationVariant) {
    cfg.camera.chain = CameraChain::PointCamera;
    cfg.joints.out_of_range_target = OutOfRangeTarget::Ignore;
    cfg.action.velocity_tilt_input = VelocityTiltInput::Pan;
    cfg.action.look_at = LookAtMode::ReferenceRelative;
    cfg.joints.motion = JointMotion::Instant;
    cfg.noise.robot_orientation_sigma_rad = reference_orientation_sigma_rad(cfg.action.kind, observation);
    cfg.observation.maps.robot_channel = false;
    cfg.observation.action_history_encoding = ActionHistoryEncoding::ReferenceDoubleMapped;
    cfg.episode_steps = 4002;
    cfg.episode_end = TimeLimitEnd::Terminated;
    cfg.first_observation = FirstObservation::Zeros;
    cfg.motion.robot.initial_y_min_m = 1.0;
}

/// Orientation noise of the reference config files in generator mode: 0.0 in the pattern and
/// demonstration configs, 0.05 rad in all others (the baselines' included).
fn reference_orientation_sigma_rad(action: ActionKind, observation: ObservationVariant) -> f64 {
    if action == ActionKind::Pattern || observation == ObservationVariant::Demonstration {
        0.0
    } else {
        0.05
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_preset_builds_and_validates_in_both_profiles() {
        for name in preset_names() {
            for profile in Profile::ALL {
                EnvConfig::preset(&name, profile).unwrap().validate().unwrap();
            }
        }
        assert_eq!(preset_names().len(), 24);
    }

    #[test]
    fn presets_set_the_thesis_parts() {
        let demo = EnvConfig::preset("position_demo", Profile::Thesis).unwrap();
        assert_eq!(demo.action.kind, ActionKind::Position);
        assert!(demo.observation.phase && !demo.observation.neck_history);
        assert_eq!((demo.reward.base, demo.reward.demonstration), (1.0, -1.0));
        let hist = EnvConfig::preset("velocity_history", Profile::Thesis).unwrap();
        assert!(hist.observation.neck_history && hist.observation.action_history);
        assert_eq!(hist.reward.demonstration, 0.0);
        let maps = EnvConfig::preset("pattern_base_maps", Profile::Thesis).unwrap();
        assert!(maps.observation.maps.enabled && !maps.observation.maps.robot_channel);
    }

    #[test]
    fn reference_profile_switches_every_listed_difference() {
        let r = EnvConfig::preset("position_base", Profile::Reference).unwrap();
        assert_eq!(r.camera.chain, CameraChain::PointCamera);
        assert_eq!(r.joints.motion, JointMotion::Instant);
        assert_eq!(r.episode_steps, 4002);
        assert_eq!(r.first_observation, FirstObservation::Zeros);
        assert_eq!(r.noise.robot_orientation_sigma_rad, 0.05);
        assert_eq!(r.motion.robot.initial_y_min_m, 1.0);
        let p = EnvConfig::preset("pattern_base", Profile::Reference).unwrap();
        assert_eq!(p.noise.robot_orientation_sigma_rad, 0.0);
    }

    #[test]
    fn unknown_preset_lists_the_valid_ones() {
        let err = EnvConfig::preset("pattern_bsae", Profile::Thesis)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("pattern_bsae") && err.contains("position_demo"),
            "{err}"
        );
        assert!("refrence".parse::<Profile>().is_err());
    }

    #[test]
    fn profiles_by_name_with_default_an_alias_of_thesis() {
        for profile in Profile::ALL {
            assert_eq!(profile.name().parse::<Profile>().unwrap(), profile);
        }
        assert_eq!("default".parse::<Profile>().unwrap(), Profile::Thesis);
        assert_eq!(serde_json::from_str::<Profile>(r#""default""#).unwrap(), Profile::Thesis);
        assert_eq!(Profile::default(), Profile::Thesis);
        let err = "gaem".parse::<Profile>().unwrap_err().to_string();
        assert!(err.contains("thesis") && err.contains("game") && err.contains("reference"), "{err}");
    }

    #[test]
    fn game_profile_is_the_thesis_profile_plus_detection_game_scenes_and_head_dynamics() {
        let thesis = EnvConfig::preset("position_base", Profile::Thesis).unwrap();
        let mut game = EnvConfig::preset("position_base", Profile::Game).unwrap();
        assert!(game.detection.enabled);
        assert_eq!(game.motion.source, MotionSource::Game);
        assert_eq!(game.joints.motion, JointMotion::TimeOptimal);
        assert_eq!((game.head.max_acceleration_rad_s2, game.head.pose_timing_sigma_s), (14.0, 0.002));
        game.detection = thesis.detection.clone();
        game.motion.source = thesis.motion.source;
        game.joints.motion = thesis.joints.motion;
        game.head = thesis.head.clone();
        assert_eq!(game, thesis, "nothing else differs");
    }
}
