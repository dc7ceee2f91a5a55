//! Named presets for the thesis configurations (tables 5.1-5.3) and the two profiles.
//!
//! A preset is `<action>_<observation>` with action `pattern | position | velocity | absolute`
//! and observation `base | history | demo`, optionally followed by `_maps` for the feature-map
//! (CNN study) variant: `pattern_base`, `position_demo_maps`, ... The `default` profile follows
//! the thesis; the `reference` profile reproduces the author's code (SPEC section 11).

use serde::{Deserialize, Serialize};

use super::{
    ActionHistoryEncoding, ActionKind, ConfigError, EnvConfig, EpisodeEnd, FirstObservation, JointMotion,
    OutOfRangeTarget, VelocityTiltInput,
};
use crate::camera::{CameraChain, LookAtMode};

/// Which set of behaviours the simulation follows where thesis and reference code differ.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq, Default)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// The thesis' description (URDF chain, clipped and speed-limited joints, ...).
    #[default]
    Default,
    /// The author's reference implementation (point camera, instant joints, ...).
    Reference,
}

impl std::str::FromStr for Profile {
    type Err = ConfigError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "default" => Ok(Profile::Default),
            "reference" => Ok(Profile::Reference),
            other => Err(ConfigError::UnknownProfile(other.to_string())),
        }
    }
}

impl Profile {
    /// The profile's name as written in configuration files.
    pub fn name(self) -> &'static str {
        match self {
            Profile::Default => "default",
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
        if profile == Profile::Reference {
            apply_reference_profile(&mut cfg, observation);
        }
        Ok(cfg)
    }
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
    cfg.episode_end = EpisodeEnd::Terminated;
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
            for profile in [Profile::Default, Profile::Reference] {
                EnvConfig::preset(&name, profile).unwrap().validate().unwrap();
            }
        }
        assert_eq!(preset_names().len(), 24);
    }

    #[test]
    fn presets_set_the_thesis_parts() {
        let demo = EnvConfig::preset("position_demo", Profile::Default).unwrap();
        assert_eq!(demo.action.kind, ActionKind::Position);
        assert!(demo.observation.phase && !demo.observation.neck_history);
        assert_eq!((demo.reward.base, demo.reward.demonstration), (1.0, -1.0));
        let hist = EnvConfig::preset("velocity_history", Profile::Default).unwrap();
        assert!(hist.observation.neck_history && hist.observation.action_history);
        assert_eq!(hist.reward.demonstration, 0.0);
        let maps = EnvConfig::preset("pattern_base_maps", Profile::Default).unwrap();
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
        let err = EnvConfig::preset("pattern_bsae", Profile::Default)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("pattern_bsae") && err.contains("position_demo"),
            "{err}"
        );
        assert!("refrence".parse::<Profile>().is_err());
    }
}
