//! What a deployment checks a model against ([`ExpectedEnv`]): the spaces and configuration of
//! an env, either [`EnvSpecLike`], built from the simulation library (its spaces are the ones a
//! soccer worker's `EnvSpec` carries for the same preset: both are `lookout_sim::spaces`), or a
//! worker's own `lookout_proto::EnvSpec` (any env a worker serves).

use std::path::Path;
use std::sync::Arc;

use lookout_proto::Spaces;
use lookout_sim::{ConfigError, ConfigFile, ConfigFormat, EnvConfig, ObservationLayout, Profile};

/// The spaces and configuration a model must match, however the deployment knows them.
pub trait ExpectedEnv {
    /// The preset's name.
    fn preset(&self) -> &str;
    /// The profile's name.
    fn profile_name(&self) -> &str;
    /// Whether a model recorded with profile `recorded` was trained in this profile.
    fn is_profile(&self, recorded: &str) -> bool;
    /// The observation and action spaces.
    fn spaces(&self) -> &Spaces;
    /// The run's configuration (`config_toml`, the TOML a model records) and this one's, as
    /// JSON values to compare leaf by leaf; the error says why the run's cannot be read.
    fn configs(&self, run_toml: &str) -> Result<(serde_json::Value, serde_json::Value), String>;
}

impl ExpectedEnv for EnvSpecLike {
    fn preset(&self) -> &str {
        &self.preset
    }

    fn profile_name(&self) -> &str {
        self.profile.name()
    }

    /// A profile name the simulation accepts names that profile (`default` is `thesis`).
    fn is_profile(&self, recorded: &str) -> bool {
        recorded.parse::<Profile>().ok() == Some(self.profile)
    }

    fn spaces(&self) -> &Spaces {
        &self.spaces
    }

    /// The run's TOML resolved over this preset and profile, so defaults compare as values.
    fn configs(&self, run_toml: &str) -> Result<(serde_json::Value, serde_json::Value), String> {
        let run = ConfigFile::parse(run_toml, ConfigFormat::Toml, "lookout.config_toml")
            .and_then(|file| file.resolve(Some(&self.preset), Some(self.profile)))
            .map_err(|e| e.to_string())?;
        let to_value = |cfg: &EnvConfig| serde_json::to_value(cfg).expect("EnvConfig serialises to JSON");
        Ok((to_value(&run), to_value(&self.config)))
    }
}

impl ExpectedEnv for lookout_proto::EnvSpec {
    fn preset(&self) -> &str {
        &self.preset
    }

    fn profile_name(&self) -> &str {
        &self.profile
    }

    /// The worker names its profiles by their own names.
    fn is_profile(&self, recorded: &str) -> bool {
        recorded == self.profile
    }

    fn spaces(&self) -> &Spaces {
        &self.spaces
    }

    /// Both TOML texts as they are: the worker's is its resolved configuration, as the run's.
    fn configs(&self, run_toml: &str) -> Result<(serde_json::Value, serde_json::Value), String> {
        let value = |text: &str, whose: &str| {
            toml::from_str::<serde_json::Value>(text)
                .map_err(|e| format!("{whose} configuration is not TOML: {e}"))
        };
        Ok((
            value(run_toml, "the run's")?,
            value(&self.config_toml, "the worker's")?,
        ))
    }
}

/// The observation and action spaces, and the full configuration, of a simulation preset.
#[derive(Clone, Debug)]
pub struct EnvSpecLike {
    preset: String,
    profile: Profile,
    config: Arc<EnvConfig>,
    layout: ObservationLayout,
    spaces: Spaces,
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
        Ok(EnvSpecLike {
            preset: name.to_owned(),
            profile,
            layout: ObservationLayout::new(&config.observation),
            spaces: lookout_sim::spaces(&config),
            config: Arc::new(config),
        })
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
        self.spaces.obs_dim as usize
    }

    /// Bytes of the map observation (0 without maps).
    pub fn map_len(&self) -> usize {
        self.spaces.map_len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_give_the_thesis_spaces() {
        let base = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        let spaces = base.spaces();
        assert_eq!(
            (spaces.obs_dim, spaces.action_dim, spaces.map_shape),
            (18, 2, None)
        );
        assert_eq!(base.obs_dim(), 18);
        let maps = EnvSpecLike::for_preset("pattern_history_maps", Profile::Reference).unwrap();
        assert_eq!((maps.spaces().obs_dim, maps.spaces().action_dim), (22, 4));
        assert_eq!(
            (maps.spaces().map_shape, maps.map_len()),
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
