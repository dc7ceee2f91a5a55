//! [`ModelSpec`]: what a `lookout export` file says about itself (its `metadata_props`, keys
//! listed in `learner/lookout/commands/export.py` and pinned for both languages by
//! `proto/constants/shared.json`), and how it differs from the env it is to run in
//! ([`ExpectedEnv`]).
//!
//! Only [`EXPORT_FORMAT`] is read: another is refused with [`DeployError::ExportFormat`], which
//! says to export an older file again and to update `lookout-deploy` for a newer one. The recorded action std is validated when read (one finite
//! value > 0 per action dimension), so a [`ModelSpec`] that has one can always be sampled.

use std::collections::HashMap;
use std::path::Path;

use lookout_proto::{Spaces, PROTOCOL_VERSION};
use serde_json::Value;
use tract_onnx::pb::ModelProto;
use tract_onnx::prelude::Framework;

use crate::error::DeployError;
use crate::spec::ExpectedEnv;

/// The version of the metadata table this build reads (`lookout.export_format`). Format 2 added
/// the unclipped `action_mean` output and `lookout.action_std`; format 1 files are refused, and so
/// are files of a newer format.
pub const EXPORT_FORMAT: &str = "2";

/// What the `action` output is (`lookout.action_output`): the Gaussian's mean clipped to the
/// action bounds, i.e. `PPO.predict(obs, deterministic=True)`.
pub const ACTION_OUTPUT: &str = "clip(mean)";

/// How many differing configuration keys a mismatch lists before it summarises the rest.
const LISTED_CONFIG_KEYS: usize = 6;

/// The spaces and provenance a model records.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelSpec {
    /// Simulation preset of the training run.
    pub preset: String,
    /// Simulation profile of the training run.
    pub profile: String,
    /// The spaces of the env the model was trained in, as its workers described them
    /// (`lookout.obs_dim`, `obs_parts`, `map_shape`, `action_dim`, `action_low`, `action_high`).
    pub spaces: Spaces,
    /// The policy's Gaussian std per action dimension (action units; `action_dim` values, each
    /// finite and > 0), for sampling `clip(action_mean + std * N(0, 1))`; `None` when the
    /// policy has no state-independent Gaussian (gSDE, SAC, TD3, TQC): it can only play its mean.
    pub action_std: Option<Vec<f32>>,
    /// The training algorithm (rl-zoo3's name: `ppo`, `sac`, ...).
    pub algo: String,
    /// Wire protocol version of the exporting learner.
    pub protocol_version: u16,
    /// The resolved simulation configuration (TOML) of the run, when recorded.
    pub config_toml: Option<String>,
}

fn get<'a>(props: &'a HashMap<String, String>, key: &str) -> Result<&'a str, DeployError> {
    props
        .get(key)
        .map(String::as_str)
        .ok_or_else(|| DeployError::Metadata {
            key: key.to_owned(),
            problem: "missing".into(),
        })
}

fn parse<T: std::str::FromStr>(props: &HashMap<String, String>, key: &str) -> Result<T, DeployError> {
    let text = get(props, key)?;
    text.parse().map_err(|_| DeployError::Metadata {
        key: key.to_owned(),
        problem: format!("cannot parse {text:?}"),
    })
}

fn json<T: serde::de::DeserializeOwned>(
    props: &HashMap<String, String>,
    key: &str,
) -> Result<T, DeployError> {
    serde_json::from_str(get(props, key)?).map_err(|e| DeployError::Metadata {
        key: key.to_owned(),
        problem: e.to_string(),
    })
}

/// The recorded spaces, within the bounds a worker's spec must keep (`Spaces::check_bounds`,
/// named as the parts key: the parts must add up to `lookout.obs_dim`).
fn spaces(props: &HashMap<String, String>) -> Result<Spaces, DeployError> {
    let spaces = Spaces {
        obs_dim: parse(props, "lookout.obs_dim")?,
        obs_parts: json(props, "lookout.obs_parts")?,
        map_shape: json(props, "lookout.map_shape")?,
        action_dim: parse(props, "lookout.action_dim")?,
        action_low: parse(props, "lookout.action_low")?,
        action_high: parse(props, "lookout.action_high")?,
    };
    spaces.check_bounds().map_err(|e| DeployError::Metadata {
        key: "lookout.obs_parts".into(),
        problem: e.to_string(),
    })?;
    Ok(spaces)
}

/// `lookout.action_std`: `null`, or `action_dim` finite values > 0.
fn action_std(props: &HashMap<String, String>, action_dim: usize) -> Result<Option<Vec<f32>>, DeployError> {
    const KEY: &str = "lookout.action_std";
    let std: Option<Vec<f32>> = json(props, KEY)?;
    let bad = |problem: String| DeployError::Metadata {
        key: KEY.to_owned(),
        problem,
    };
    if let Some(values) = &std {
        if values.len() != action_dim {
            return Err(bad(format!(
                "{} values for {action_dim} action dimensions",
                values.len()
            )));
        }
        if let Some((dim, value)) = values
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v > 0.0))
        {
            return Err(bad(format!(
                "the std of action dimension {dim} is {value}, it must be finite and > 0"
            )));
        }
    }
    Ok(std)
}

/// Reads an ONNX file's protobuf (graph and metadata).
pub(crate) fn read_proto(path: &Path) -> Result<ModelProto, DeployError> {
    tract_onnx::onnx()
        .proto_model_for_path(path)
        .map_err(|e| DeployError::Read {
            path: path.to_owned(),
            problem: format!("{e:#}"),
        })
}

impl ModelSpec {
    /// What the model file at `path` records.
    pub fn read(path: &Path) -> Result<Self, DeployError> {
        Self::of_proto(&read_proto(path)?)
    }

    /// What a model's protobuf records.
    pub(crate) fn of_proto(proto: &ModelProto) -> Result<Self, DeployError> {
        let props: HashMap<String, String> = proto
            .metadata_props
            .iter()
            .map(|p| (p.key.clone(), p.value.clone()))
            .collect();
        Self::from_metadata(&props)
    }

    /// Reads the `lookout.*` keys of a model's `metadata_props`.
    pub fn from_metadata(props: &HashMap<String, String>) -> Result<Self, DeployError> {
        let format = get(props, "lookout.export_format")?;
        if format != EXPORT_FORMAT {
            return Err(DeployError::ExportFormat {
                found: format.to_owned(),
                reads: EXPORT_FORMAT,
            });
        }
        let action_output = get(props, "lookout.action_output")?;
        if action_output != ACTION_OUTPUT {
            return Err(DeployError::Metadata {
                key: "lookout.action_output".into(),
                problem: format!(
                    "{action_output:?}, this build runs models whose action is {ACTION_OUTPUT:?}"
                ),
            });
        }
        let spaces = spaces(props)?;
        Ok(ModelSpec {
            preset: get(props, "lookout.preset")?.to_owned(),
            profile: get(props, "lookout.profile")?.to_owned(),
            action_std: action_std(props, spaces.action_dim as usize)?,
            spaces,
            algo: get(props, "lookout.algo")?.to_owned(),
            protocol_version: parse(props, "lookout.protocol_version")?,
            config_toml: props.get("lookout.config_toml").cloned(),
        })
    }

    /// The std to sample actions with, or [`DeployError::NoActionStd`] naming the algorithm
    /// when the export records none.
    pub fn sampling_std(&self) -> Result<&[f32], DeployError> {
        self.action_std
            .as_deref()
            .ok_or_else(|| DeployError::NoActionStd {
                algo: self.algo.clone(),
            })
    }

    /// Every way the model differs from `expected`, in words; empty when it fits.
    pub fn differences(&self, expected: &dyn ExpectedEnv) -> Result<Vec<String>, DeployError> {
        let mut out = Vec::new();
        let (preset, profile) = (expected.preset(), expected.profile_name());
        if self.preset != preset {
            out.push(format!(
                "model was trained on preset {}, not {preset}",
                self.preset
            ));
        }
        if !expected.is_profile(&self.profile) {
            out.push(format!(
                "model was trained with profile {}, not {profile}",
                self.profile
            ));
        }
        out.extend(space_differences(
            &self.spaces,
            &self.preset,
            expected.spaces(),
            preset,
        ));
        if self.protocol_version != PROTOCOL_VERSION {
            out.push(format!(
                "model was exported at protocol v{}, this build speaks v{PROTOCOL_VERSION}",
                self.protocol_version
            ));
        }
        if let Some(toml) = &self.config_toml {
            out.extend(self.config_differences(toml, expected)?);
        }
        Ok(out)
    }

    /// The configuration keys whose values differ between the run's config and `expected`'s.
    fn config_differences(&self, toml: &str, expected: &dyn ExpectedEnv) -> Result<Vec<String>, DeployError> {
        let (run, deployment) = expected.configs(toml).map_err(|problem| DeployError::Metadata {
            key: "lookout.config_toml".into(),
            problem,
        })?;
        let mut keys = Vec::new();
        diff_leaves(&run, &deployment, "", &mut keys);
        if keys.is_empty() {
            return Ok(Vec::new());
        }
        let more = keys.len().saturating_sub(LISTED_CONFIG_KEYS);
        keys.truncate(LISTED_CONFIG_KEYS);
        let tail = if more > 0 {
            format!(" and {more} more")
        } else {
            String::new()
        };
        Ok(vec![format!(
            "the run's simulation config differs from the deployment's at {}{tail} (pass the run's \
             overrides with --env-overrides)",
            keys.join(", ")
        )])
    }
}

/// Every way the spaces a model was trained in (`model`, of preset `model_preset`) differ from
/// `env`'s, of preset `preset`.
fn space_differences(model: &Spaces, model_preset: &str, env: &Spaces, preset: &str) -> Vec<String> {
    let mut out = Vec::new();
    if model.obs_dim != env.obs_dim {
        out.push(format!(
            "model expects {} observation values ({model_preset}), preset {preset} has {}",
            model.obs_dim, env.obs_dim
        ));
    }
    let parts = |spaces: &Spaces| {
        spaces
            .obs_parts
            .iter()
            .map(|p| format!("{}:{}", p.name, p.dims))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (ours, theirs) = (parts(model), parts(env));
    if ours != theirs {
        out.push(format!(
            "observation parts differ: model [{ours}], preset [{theirs}]"
        ));
    }
    if model.map_shape != env.map_shape {
        out.push(format!(
            "model map observation is {:?}, preset {preset} has {:?}",
            model.map_shape, env.map_shape
        ));
    }
    if model.action_dim != env.action_dim {
        out.push(format!(
            "model outputs {} action values, preset {preset} takes {}",
            model.action_dim, env.action_dim,
        ));
    }
    if (model.action_low, model.action_high) != (env.action_low, env.action_high) {
        out.push(format!(
            "model acts in [{}, {}], the env in [{}, {}]",
            model.action_low, model.action_high, env.action_low, env.action_high
        ));
    }
    out
}

/// Appends `key (model A, deployment B)` for every leaf where `a` and `b` differ.
fn diff_leaves(a: &Value, b: &Value, prefix: &str, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (key, va) in x {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                diff_leaves(va, y.get(key).unwrap_or(&Value::Null), &path, out);
            }
        }
        _ if a != b => out.push(format!("{prefix} (model {a}, deployment {b})")),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use lookout_sim::Profile;

    use crate::spec::EnvSpecLike;

    use super::*;

    fn props(spec: &EnvSpecLike, preset: &str) -> HashMap<String, String> {
        let spaces = spec.spaces();
        [
            ("lookout.export_format", EXPORT_FORMAT.to_owned()),
            ("lookout.preset", preset.to_owned()),
            ("lookout.profile", "default".to_owned()),
            ("lookout.obs_dim", spaces.obs_dim.to_string()),
            (
                "lookout.obs_parts",
                serde_json::to_string(&spaces.obs_parts).unwrap(),
            ),
            ("lookout.map_shape", "null".to_owned()),
            ("lookout.action_dim", spaces.action_dim.to_string()),
            ("lookout.action_low", "-1.0".to_owned()),
            ("lookout.action_high", "1.0".to_owned()),
            ("lookout.action_output", ACTION_OUTPUT.to_owned()),
            ("lookout.action_std", "[0.25, 0.5]".to_owned()),
            ("lookout.algo", "ppo".to_owned()),
            ("lookout.protocol_version", PROTOCOL_VERSION.to_string()),
            ("lookout.config_toml", spec.config().to_toml()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_owned(), v))
        .collect()
    }

    /// `proto/constants/shared.json`, the table `lookout export`'s tests check too.
    fn shared_metadata() -> Value {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../proto/constants/shared.json");
        let table: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        table["onnx_metadata"].clone()
    }

    #[test]
    fn the_keys_and_values_read_match_the_shared_table() {
        let shared = shared_metadata();
        assert_eq!(shared["export_format"], EXPORT_FORMAT);
        assert_eq!(shared["action_output"], ACTION_OUTPUT);
        let spec = EnvSpecLike::for_preset("position_history", Profile::Thesis).unwrap();
        let all = props(&spec, "position_history");
        let required: Vec<&str> = shared["required_keys"]
            .as_array()
            .unwrap()
            .iter()
            .map(|k| k.as_str().unwrap())
            .collect();
        let optional = shared["optional_keys"].as_array().unwrap();
        assert_eq!(
            required.len() + optional.len(),
            all.len(),
            "every key read is in the table"
        );
        let only_required: HashMap<String, String> = all
            .iter()
            .filter(|(k, _)| required.contains(&k.as_str()))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        assert!(
            ModelSpec::from_metadata(&only_required).is_ok(),
            "the optional keys are optional"
        );
        for key in required {
            let mut missing = only_required.clone();
            missing.remove(key);
            let err = ModelSpec::from_metadata(&missing).unwrap_err().to_string();
            assert!(err.contains(key), "{key} is required: {err}");
        }
    }

    #[test]
    fn a_model_of_the_preset_fits() {
        let spec = EnvSpecLike::for_preset("position_history", Profile::Thesis).unwrap();
        let model = ModelSpec::from_metadata(&props(&spec, "position_history")).unwrap();
        assert_eq!(model.differences(&spec).unwrap(), Vec::<String>::new());
    }

    #[test]
    fn a_worker_spec_of_another_env_is_named_as_a_preset_is() {
        let trained = EnvSpecLike::for_preset("position_history", Profile::Thesis).unwrap();
        let model = ModelSpec::from_metadata(&props(&trained, "position_history")).unwrap();
        let cartpole = lookout_proto::EnvSpec {
            preset: "cartpole".into(),
            profile: "default".into(),
            spaces: Spaces {
                obs_dim: 4,
                obs_parts: vec![lookout_proto::ObsPart {
                    name: "cart".into(),
                    dims: 4,
                }],
                map_shape: None,
                action_dim: 1,
                action_low: -1.0,
                action_high: 1.0,
            },
            episode_steps: 500,
            dt_s: 0.02,
            metrics: Vec::new(),
            config_toml: "episode_steps = 500\n".into(),
        };
        let text = model.differences(&cartpole).unwrap().join("; ");
        for said in [
            "model was trained on preset position_history, not cartpole",
            "episode_steps (model 4000, deployment 500)",
            "model expects 22 observation values (position_history), preset cartpole has 4",
            "model outputs 2 action values, preset cartpole takes 1",
        ] {
            assert!(text.contains(said), "{said}: {text}");
        }
    }

    #[test]
    fn differences_are_named() {
        let trained = EnvSpecLike::for_preset("position_history", Profile::Thesis).unwrap();
        let model = ModelSpec::from_metadata(&props(&trained, "position_history")).unwrap();
        let base = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        let text = model.differences(&base).unwrap().join("; ");
        assert!(
            text.contains("model was trained on preset position_history, not position_base"),
            "{text}"
        );
        assert!(
            text.contains(
                "model expects 22 observation values (position_history), preset position_base has 18"
            ),
            "{text}"
        );
        assert!(
            text.contains("observation.neck_history (model true, deployment false)"),
            "{text}"
        );
        let pattern = EnvSpecLike::for_preset("pattern_history", Profile::Thesis).unwrap();
        let text = model.differences(&pattern).unwrap().join("; ");
        assert!(
            text.contains("model outputs 2 action values, preset pattern_history takes 4"),
            "{text}"
        );
    }

    #[test]
    fn missing_or_bad_metadata_is_named() {
        let spec = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        let mut p = props(&spec, "position_base");
        p.remove("lookout.obs_dim");
        let err = ModelSpec::from_metadata(&p).unwrap_err().to_string();
        assert!(err.contains("`lookout.obs_dim`: missing"), "{err}");
        p.insert("lookout.obs_dim".into(), "eighteen".into());
        assert!(ModelSpec::from_metadata(&p)
            .unwrap_err()
            .to_string()
            .contains("eighteen"));
        p.insert("lookout.obs_dim".into(), "19".into());
        let err = ModelSpec::from_metadata(&p).unwrap_err().to_string();
        assert!(
            err.contains("`lookout.obs_parts`") && err.contains("obs_dim 19 (parts 18"),
            "{err}"
        );
    }

    #[test]
    fn a_format_1_model_is_refused_saying_to_export_it_again() {
        let spec = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        let mut p = props(&spec, "position_base");
        p.insert("lookout.export_format".into(), "1".into());
        let err = ModelSpec::from_metadata(&p).unwrap_err();
        assert!(
            matches!(err, DeployError::ExportFormat { ref found, .. } if found == "1"),
            "{err:?}"
        );
        let text = err.to_string();
        assert!(
            text.contains("export format \"1\"") && text.contains("reads format \"2\""),
            "{text}"
        );
        assert!(text.contains("re-export it with `lookout export"), "{text}");
    }

    #[test]
    fn a_newer_format_is_refused_saying_to_update_lookout_deploy() {
        let spec = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        let mut p = props(&spec, "position_base");
        for newer in ["3", "10"] {
            p.insert("lookout.export_format".into(), newer.into());
            let text = ModelSpec::from_metadata(&p).unwrap_err().to_string();
            assert!(
                text.contains(&format!(
                    "export format \"{newer}\", this build reads format \"2\""
                )),
                "{text}"
            );
            assert!(
                text.contains("the file is newer than this build; update lookout-deploy"),
                "{text}"
            );
            assert!(!text.contains("re-export"), "{text}");
        }
        for other in ["0", "two", ""] {
            p.insert("lookout.export_format".into(), other.into());
            let text = ModelSpec::from_metadata(&p).unwrap_err().to_string();
            assert!(
                text.contains("re-export it with `lookout export"),
                "{other:?}: {text}"
            );
            assert!(!text.contains("update lookout-deploy"), "{other:?}: {text}");
        }
    }

    #[test]
    fn the_action_std_is_read_and_a_missing_one_refuses_sampling() {
        let spec = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        let mut p = props(&spec, "position_base");
        let model = ModelSpec::from_metadata(&p).unwrap();
        assert_eq!(model.action_std.as_deref(), Some(&[0.25f32, 0.5][..]));
        assert_eq!(model.sampling_std().unwrap(), [0.25, 0.5]);
        p.insert("lookout.action_std".into(), "null".into());
        p.insert("lookout.algo".into(), "sac".into());
        let model = ModelSpec::from_metadata(&p).unwrap();
        assert_eq!(model.action_std, None);
        let err = model.sampling_std().unwrap_err().to_string();
        assert!(
            err.contains("this export records no action std (algo sac): it can only play its mean"),
            "{err}"
        );
    }

    #[test]
    fn a_damaged_action_std_is_refused_naming_the_key() {
        let spec = EnvSpecLike::for_preset("position_base", Profile::Thesis).unwrap();
        for (value, problem) in [
            ("[0.25]", "1 values for 2 action dimensions"),
            ("[0.25, 0.5, 1.0]", "3 values for 2 action dimensions"),
            (
                "[0.25, -0.5]",
                "the std of action dimension 1 is -0.5, it must be finite and > 0",
            ),
            (
                "[0.0, 0.5]",
                "the std of action dimension 0 is 0, it must be finite and > 0",
            ),
            (
                "[1e-50, 0.5]",
                "the std of action dimension 0 is 0, it must be finite and > 0",
            ),
            ("[0.25, 1e40]", "number out of range"),
            ("[NaN, 0.5]", "expected value"),
            ("[0.25, \"wide\"]", "invalid type"),
            ("0.25", "invalid type"),
        ] {
            let mut p = props(&spec, "position_base");
            p.insert("lookout.action_std".into(), value.into());
            let err = ModelSpec::from_metadata(&p).unwrap_err();
            assert!(
                matches!(err, DeployError::Metadata { ref key, .. } if key == "lookout.action_std"),
                "{value}: {err:?}"
            );
            let text = err.to_string();
            assert!(
                text.contains("`lookout.action_std`") && text.contains(problem),
                "{value}: {text}"
            );
        }
    }
}
