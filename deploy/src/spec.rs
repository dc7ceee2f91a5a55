//! [`EnvSpecLike`]: what a deployment expects of a model, built from the simulation library
//! (the numbers a worker's `EnvSpec` carries for the same preset).

use std::path::Path;
use std::sync::Arc;

use lookout_sim::{
    map_shape, ConfigError, ConfigFile, EnvConfig, ObservationLayout, Profile, ACTION_HIGH, ACTION_LOW,
};

/// The observation and action spaces, and the full configuration, of a simulation preset.
#[derive(Clone, Debug)]
pub struct EnvSpecLike {
    preset: String,
    profile: Profile,
    config: Arc<EnvConfig>,
    layout: ObservationLayout,
    map_shape: Option<[usize; 3]>,
}

impl EnvSpecLike {
    /// The spec of preset `name` under `profile`, as `EnvConfig::preset` builds it.
    pub fn for_preset(name: &str, profile: Profile) -> Result<Self, ConfigError> {
        Self::from_config(name, profile, EnvConfig::preset(name, profile)?)
    }

    /// The spec of preset `name` with the overrides of a TOML/YAML file (as the training run's
    /// `--env-overrides`), or of the preset alone when `overrides` is `None`.
    pub fn with_overrides(
        name: &str,
        profile: Profile,
        overrides: Option<&Path>,
    ) -> Result<Self, ConfigError> {
        match overrides {
            None => Self::for_preset(name, profile),
            Some(path) => {
                let cfg = ConfigFile::load(path)?.resolve(Some(name), Some(profile))?;
                Self::from_config(name, profile, cfg)
            }
        }
    }

    /// The spec of a resolved configuration, named `name` (its preset) under `profile`.
    pub fn from_config(name: &str, profile: Profile, config: EnvConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let map_shape = map_shape(&config.observation.maps);
        Ok(EnvSpecLike {
            preset: name.to_owned(),
            profile,
            layout: ObservationLayout::new(&config.observation),
            config: Arc::new(config),
            map_shape,
        })
    }

    /// The preset's name.
    pub fn preset(&self) -> &str {
        &self.preset
    }

    /// The simulation profile.
    pub fn profile(&self) -> Profile {
        self.profile
    }

    /// The full configuration.
    pub fn config(&self) -> &Arc<EnvConfig> {
        &self.config
    }

    /// The observation layout.
    pub fn layout(&self) -> &ObservationLayout {
        &self.layout
    }

    /// Floats in the vector observation.
    pub fn obs_dim(&self) -> usize {
        self.layout.dim()
    }

    /// Shape of the map observation, `[channels, rows, cols]`, when the preset has maps.
    pub fn map_shape(&self) -> Option<[usize; 3]> {
        self.map_shape
    }

    /// Bytes of the map observation (0 without maps).
    pub fn map_len(&self) -> usize {
        self.map_shape.map_or(0, |[c, r, w]| c * r * w)
    }

    /// Action values per step.
    pub fn action_dim(&self) -> usize {
        self.config.action.kind.dims()
    }

    /// Bounds of every action value.
    pub fn action_bounds(&self) -> (f32, f32) {
        (ACTION_LOW, ACTION_HIGH)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_give_the_thesis_spaces() {
        let base = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        assert_eq!(
            (base.obs_dim(), base.action_dim(), base.map_shape()),
            (18, 2, None)
        );
        let maps = EnvSpecLike::for_preset("pattern_history_maps", Profile::Reference).unwrap();
        assert_eq!((maps.obs_dim(), maps.action_dim()), (22, 4));
        assert_eq!(
            (maps.map_shape(), maps.map_len()),
            (Some([2, 60, 90]), 2 * 60 * 90)
        );
        assert!(EnvSpecLike::for_preset("position_bsae", Profile::Thesis).is_err());
    }

    #[test]
    fn overrides_change_the_config() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("o.toml");
        std::fs::write(&path, "[reward]\nball_visible = 2.0\n").unwrap();
        let spec = EnvSpecLike::with_overrides("position_base", Profile::Thesis, Some(&path)).unwrap();
        assert_eq!(spec.config().reward.ball_visible, 2.0);
    }
}
