//! Overrides of any parameter from a TOML or YAML file (or text).
//!
//! A file mirrors [`EnvConfig`]'s structure and may also name the preset and the profile:
//! ```toml
//! preset = "position_demo"
//! profile = "reference"
//! [reward]
//! ball_visible = 2.0
//! ```
//! Keys that [`EnvConfig`] does not have and values of the wrong type or range are errors that
//! name the dotted key.

use std::path::Path;

use serde_json::{Map, Value};

use super::{ConfigError, EnvConfig, Profile};

/// The syntax of a configuration text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigFormat {
    /// TOML.
    Toml,
    /// YAML.
    Yaml,
}

impl ConfigFormat {
    /// The format a file's extension implies (`.toml`, `.yaml`, `.yml`).
    pub fn from_path(path: &Path) -> Result<Self, ConfigError> {
        match path.extension().and_then(|e| e.to_str()) {
            Some("toml") => Ok(ConfigFormat::Toml),
            Some("yaml" | "yml") => Ok(ConfigFormat::Yaml),
            _ => Err(ConfigError::File {
                path: path.display().to_string(),
                problem: "unknown extension: use .toml, .yaml or .yml".into(),
            }),
        }
    }
}

/// A parsed configuration file: optional preset and profile, and the parameter overrides.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ConfigFile {
    /// The preset the file asks for, if any.
    pub preset: Option<String>,
    /// The profile the file asks for, if any.
    pub profile: Option<Profile>,
    overrides: Map<String, Value>,
}

impl ConfigFile {
    /// Parses configuration text; `source` names it in errors (a path or `"overrides"`).
    pub fn parse(text: &str, format: ConfigFormat, source: &str) -> Result<Self, ConfigError> {
        let file_error = |problem: String| ConfigError::File {
            path: source.to_string(),
            problem,
        };
        let tree: Value = match format {
            ConfigFormat::Toml => {
                let table: toml::Table = toml::from_str(text).map_err(|e| file_error(e.to_string()))?;
                serde_json::to_value(table).map_err(|e| file_error(e.to_string()))?
            }
            ConfigFormat::Yaml if text.trim().is_empty() => Value::Object(Map::new()),
            ConfigFormat::Yaml => serde_yaml::from_str(text).map_err(|e| file_error(e.to_string()))?,
        };
        let Value::Object(mut overrides) = tree else {
            return Err(file_error("the top level must be a table of keys".into()));
        };
        let preset = take_string(&mut overrides, "preset")?;
        let profile = take_string(&mut overrides, "profile")?
            .map(|p| p.parse())
            .transpose()?;
        Ok(ConfigFile {
            preset,
            profile,
            overrides,
        })
    }

    /// Reads and parses a `.toml`, `.yaml` or `.yml` file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let format = ConfigFormat::from_path(path)?;
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            path: path.display().to_string(),
            problem: e.to_string(),
        })?;
        Self::parse(&text, format, &path.display().to_string())
    }

    /// The final configuration: the preset and profile (explicit arguments win over the
    /// file's, which win over `pattern_base` / `default`), then the file's overrides, validated.
    pub fn resolve(&self, preset: Option<&str>, profile: Option<Profile>) -> Result<EnvConfig, ConfigError> {
        let name = preset.or(self.preset.as_deref()).unwrap_or("pattern_base");
        let profile = profile.or(self.profile).unwrap_or_default();
        let mut cfg = EnvConfig::preset(name, profile)?;
        cfg.apply_overrides(&self.overrides)?;
        Ok(cfg)
    }
}

fn take_string(map: &mut Map<String, Value>, key: &str) -> Result<Option<String>, ConfigError> {
    match map.remove(key) {
        None => Ok(None),
        Some(Value::String(s)) => Ok(Some(s)),
        Some(other) => Err(ConfigError::InvalidValue {
            key: key.to_string(),
            problem: format!("must be a string, got {other}"),
        }),
    }
}

impl EnvConfig {
    /// Applies a tree of overrides: every key must exist; the result is validated.
    fn apply_overrides(&mut self, overrides: &Map<String, Value>) -> Result<(), ConfigError> {
        let mut tree = serde_json::to_value(&*self).expect("EnvConfig serialises to JSON");
        merge(&mut tree, overrides, "")?;
        *self = serde_path_to_error::deserialize(tree).map_err(|e| ConfigError::InvalidValue {
            key: e.path().to_string(),
            problem: e.inner().to_string(),
        })?;
        self.validate()
    }
}

fn merge(base: &mut Value, overrides: &Map<String, Value>, prefix: &str) -> Result<(), ConfigError> {
    for (key, value) in overrides {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        let Some(slot) = base.as_object_mut().and_then(|m| m.get_mut(key)) else {
            return Err(ConfigError::UnknownKey { key: path });
        };
        match (slot.is_object(), value) {
            (true, Value::Object(inner)) => merge(slot, inner, &path)?,
            (true, _) => {
                return Err(ConfigError::InvalidValue {
                    key: path,
                    problem: "must be a table".into(),
                })
            }
            (false, _) => *slot = value.clone(),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ActionKind;

    fn resolve(text: &str, format: ConfigFormat) -> Result<EnvConfig, ConfigError> {
        ConfigFile::parse(text, format, "test")?.resolve(None, None)
    }

    #[test]
    fn toml_overrides_change_only_the_named_keys() {
        let cfg = resolve(
            "preset = \"position_demo\"\n[reward]\nball_visible = 2.5\n",
            ConfigFormat::Toml,
        )
        .unwrap();
        let mut expected = EnvConfig::preset("position_demo", Profile::Thesis).unwrap();
        expected.reward.ball_visible = 2.5;
        assert_eq!(cfg, expected);
    }

    #[test]
    fn yaml_overrides_and_profile_work() {
        let cfg = resolve(
            "profile: reference\naction:\n  kind: velocity\nepisode_steps: 50\n",
            ConfigFormat::Yaml,
        )
        .unwrap();
        assert_eq!(cfg.action.kind, ActionKind::Velocity);
        assert_eq!(cfg.episode_steps, 50);
        assert_eq!(cfg.joints.max_speed_rad_s, 8.17);
        assert_eq!(cfg.first_observation, crate::config::FirstObservation::Zeros);
    }

    #[test]
    fn explicit_preset_wins_over_the_file() {
        let file = ConfigFile::parse("preset = \"velocity_base\"", ConfigFormat::Toml, "t").unwrap();
        assert_eq!(
            file.resolve(Some("absolute_base"), None).unwrap().action.kind,
            ActionKind::Absolute
        );
    }

    #[test]
    fn unknown_keys_are_named() {
        let err = resolve("[reward]\nball_visble = 1.0\n", ConfigFormat::Toml).unwrap_err();
        assert_eq!(
            err,
            ConfigError::UnknownKey {
                key: "reward.ball_visble".into()
            }
        );
        let err = resolve("camera:\n  fov: 3\n", ConfigFormat::Yaml).unwrap_err();
        assert_eq!(
            err,
            ConfigError::UnknownKey {
                key: "camera.fov".into()
            }
        );
    }

    #[test]
    fn wrong_types_and_ranges_are_named() {
        let err = resolve("[noise]\nball_position_sigma_m = \"big\"\n", ConfigFormat::Toml).unwrap_err();
        assert!(err.to_string().contains("noise.ball_position_sigma_m"), "{err}");
        let err = resolve("[joints]\nmax_speed_rad_s = -2.0\n", ConfigFormat::Toml).unwrap_err();
        assert!(err.to_string().contains("joints.max_speed_rad_s"), "{err}");
        let err = resolve("[action]\nkind = \"teleport\"\n", ConfigFormat::Toml).unwrap_err();
        assert!(err.to_string().contains("action.kind"), "{err}");
        let err = resolve("reward = 3\n", ConfigFormat::Toml).unwrap_err();
        assert!(err.to_string().contains("reward"), "{err}");
    }

    #[test]
    fn files_are_read_by_extension_and_errors_name_the_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("run.yaml");
        std::fs::write(&path, "reward:\n  base: 0.5\n").unwrap();
        assert_eq!(
            ConfigFile::load(&path)
                .unwrap()
                .resolve(None, None)
                .unwrap()
                .reward
                .base,
            0.5
        );
        let missing = dir.path().join("missing.toml");
        assert!(ConfigFile::load(&missing)
            .unwrap_err()
            .to_string()
            .contains("missing.toml"));
        std::fs::write(dir.path().join("bad.toml"), "[reward\n").unwrap();
        assert!(ConfigFile::load(&dir.path().join("bad.toml"))
            .unwrap_err()
            .to_string()
            .contains("bad.toml"));
    }
}
