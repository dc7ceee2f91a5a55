//! The spaces of an env ([`Spaces`]), a session's spec ([`EnvSpec`]) and a batch of
//! observations ([`ObservationBatch`]).

use serde::{Deserialize, Serialize};

use crate::error::DecodeError;
use crate::text;

fn malformed(what: String) -> DecodeError {
    DecodeError::Malformed(format!("EnvSpec with {what}"))
}

/// A session's spaces, its episodes and the resolved configuration: the payload of
/// `ControlReply::Opened`. The learner builds its gymnasium spaces from [`EnvSpec::spaces`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct EnvSpec {
    /// The preset the session runs.
    #[serde(deserialize_with = "text::string")]
    pub preset: String,
    /// The profile the session runs (one of the worker's `profiles`; empty for an environment
    /// without profiles).
    #[serde(deserialize_with = "text::string")]
    pub profile: String,
    /// What the env's policy reads and writes (on the wire its fields in place: bincode writes
    /// a nested struct as its fields).
    pub spaces: Spaces,
    /// Steps after which an episode is truncated (time limit).
    pub episode_steps: u32,
    /// Simulated time per env step, seconds.
    pub dt_s: f64,
    /// The per-episode metrics the environment reports, in the order of each ended
    /// episode's values in [`StepReply::episode_metrics`](crate::StepReply::episode_metrics);
    /// empty for an environment that reports none.
    pub metrics: Vec<MetricSpec>,
    /// The full resolved configuration (preset + overrides) as TOML, for run records.
    #[serde(deserialize_with = "text::string")]
    pub config_toml: String,
}

impl EnvSpec {
    /// Checks what a worker sent before a learner allocates anything for it: the spaces
    /// ([`Spaces::check_bounds`]) and the metrics ([`MetricSpec::check_all`]).
    pub fn check_bounds(&self) -> Result<(), DecodeError> {
        self.spaces.check_bounds()?;
        MetricSpec::check_all(&self.metrics).map_err(malformed)
    }
}

/// The observation and action spaces of an env: the one description of them, which a worker
/// sends in its [`EnvSpec`], a model's record holds and a deployment checks a model by.
///
/// Observations are `obs_dim` `f32`s per env, the concatenation of `obs_parts` in order; with
/// `map_shape = Some([c, r, w])` each env also has a `u8` map of `c x r x w` (channels, rows,
/// columns, row-major) and the gymnasium space is a `Dict` of both. Actions are `action_dim`
/// `f32`s per env in `[action_low, action_high]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct Spaces {
    /// Length of one env's observation vector (`f32`s); the sum of `obs_parts[..].dims`.
    pub obs_dim: u32,
    /// The named parts of the observation vector, in order.
    pub obs_parts: Vec<ObsPart>,
    /// Shape of one env's map observation, `[channels, rows, cols]`; `None` when the
    /// observation is the vector alone (a gymnasium `Box`).
    pub map_shape: Option<[u32; 3]>,
    /// Length of one env's action vector (`f32`s).
    pub action_dim: u32,
    /// Lower bound of every action component.
    pub action_low: f32,
    /// Upper bound of every action component.
    pub action_high: f32,
}

impl Spaces {
    /// The largest observation a learner accepts from a worker, floats per env.
    pub const MAX_OBS_DIM: u32 = 1 << 16;
    /// The largest action a learner accepts from a worker, floats per env.
    pub const MAX_ACTION_DIM: u32 = 1 << 10;
    /// The largest map observation a learner accepts from a worker, bytes per env.
    pub const MAX_MAP_BYTES: u64 = 1 << 24;

    /// Checks spaces a worker sent before a learner allocates anything for them (a
    /// 100-byte reply claiming `obs_dim = 2^31` is refused instead of costing tens of GB): an
    /// observation of 1 to [`MAX_OBS_DIM`](Self::MAX_OBS_DIM) floats that its parts add up
    /// to, an action of 1 to [`MAX_ACTION_DIM`](Self::MAX_ACTION_DIM) floats with finite
    /// bounds `low < high`, maps of 1 to [`MAX_MAP_BYTES`](Self::MAX_MAP_BYTES) bytes.
    pub fn check_bounds(&self) -> Result<(), DecodeError> {
        let parts: u64 = self.obs_parts.iter().map(|p| u64::from(p.dims)).sum();
        if !(1..=Self::MAX_OBS_DIM).contains(&self.obs_dim) || parts != u64::from(self.obs_dim) {
            return Err(malformed(format!(
                "obs_dim {} (parts {parts}; at most {})",
                self.obs_dim,
                Self::MAX_OBS_DIM
            )));
        }
        if !(1..=Self::MAX_ACTION_DIM).contains(&self.action_dim) {
            return Err(malformed(format!(
                "action_dim {} (1 to {})",
                self.action_dim,
                Self::MAX_ACTION_DIM
            )));
        }
        if let Some(shape) = self.map_shape {
            // checked: three u32 can multiply past u64 and wrap to a small number
            let bytes = shape
                .iter()
                .try_fold(1u64, |acc, &d| acc.checked_mul(u64::from(d)));
            if !bytes.is_some_and(|b| (1..=Self::MAX_MAP_BYTES).contains(&b)) {
                return Err(malformed(format!(
                    "map_shape {shape:?} (at most {} bytes)",
                    Self::MAX_MAP_BYTES
                )));
            }
        }
        let (low, high) = (self.action_low, self.action_high);
        if !(low.is_finite() && high.is_finite() && low < high) {
            return Err(malformed(format!("action bounds [{low}, {high}]")));
        }
        Ok(())
    }

    /// Bytes of one env's map observation (`c * r * w`), 0 without maps.
    pub fn map_len(&self) -> usize {
        self.map_shape.map_or(0, |[c, r, w]| {
            (c as usize).saturating_mul(r as usize).saturating_mul(w as usize)
        })
    }
}

/// A named slice of the observation vector.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct ObsPart {
    /// Name of the part, e.g. `"pole"` (its meaning and units are documented by the env).
    #[serde(deserialize_with = "text::string")]
    pub name: String,
    /// Number of `f32`s the part takes.
    pub dims: u32,
}

/// One per-episode metric an environment reports: its name, what it means and its unit. The
/// learner keys episode infos and evaluation files by `name`; summaries and comparisons key a
/// metric by its `label` with `_` for spaces and show the label itself; nothing outside the
/// environment knows what a metric measures.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct MetricSpec {
    /// Identifier, lower-case ASCII letters, digits and `_`, starting with a letter (e.g.
    /// `"pole_upright_fraction"`): the key in infos, evaluation files and reports.
    #[serde(deserialize_with = "text::string")]
    pub name: String,
    /// A few lower-case words for a table column, e.g. `"upright fraction"`.
    #[serde(deserialize_with = "text::string")]
    pub label: String,
    /// The unit of the value, e.g. `"1"` for a fraction or `"m"`.
    #[serde(deserialize_with = "text::string")]
    pub unit: String,
    /// Which way is better; a metric with [`Better::Neither`] describes an episode and is not
    /// compared or summarised.
    pub better: Better,
    /// True for the metrics a comparison shows first (its headline).
    pub headline: bool,
}

/// Which values of a [`MetricSpec`] are the better outcome (what "A beats B" compares).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(module = "lookout._wire", frozen, eq, eq_int, hash, from_py_object)
)]
pub enum Better {
    /// Larger values are better.
    Higher,
    /// Smaller values are better.
    Lower,
    /// A description of the episode, neither better nor worse (e.g. a spread).
    Neither,
}

impl Better {
    /// `"Higher"`, `"Lower"` or `"Neither"`.
    pub fn name(self) -> &'static str {
        match self {
            Better::Higher => "Higher",
            Better::Lower => "Lower",
            Better::Neither => "Neither",
        }
    }
}

impl MetricSpec {
    /// The most metrics an environment may report.
    pub const MAX_METRICS: usize = 64;
    /// The longest metric name, label or unit, bytes.
    pub const MAX_TEXT_BYTES: usize = 64;

    /// Checks a list of metrics a worker sent: at most [`MAX_METRICS`](Self::MAX_METRICS),
    /// names that are identifiers and distinct, texts of at most
    /// [`MAX_TEXT_BYTES`](Self::MAX_TEXT_BYTES).
    pub fn check_all(metrics: &[MetricSpec]) -> Result<(), String> {
        if metrics.len() > Self::MAX_METRICS {
            return Err(format!(
                "{} metrics (at most {})",
                metrics.len(),
                Self::MAX_METRICS
            ));
        }
        for (i, m) in metrics.iter().enumerate() {
            let identifier = m.name.as_bytes().first().is_some_and(u8::is_ascii_lowercase)
                && m.name
                    .bytes()
                    .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_');
            let words = !m.label.is_empty()
                && m.label.split(' ').all(|w| {
                    !w.is_empty() && w.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit())
                });
            if !identifier {
                return Err(format!(
                    "metric name {:?} (lower-case letters, digits and _, from a letter)",
                    m.name
                ));
            }
            if !words {
                return Err(format!(
                    "metric label {:?} (lower-case words, one space apart)",
                    m.label
                ));
            }
            if [&m.name, &m.label, &m.unit]
                .iter()
                .any(|t| t.len() > Self::MAX_TEXT_BYTES)
            {
                return Err(format!(
                    "metric {:?} with a text over {} bytes",
                    m.name,
                    Self::MAX_TEXT_BYTES
                ));
            }
            if metrics[..i]
                .iter()
                .any(|o| o.name == m.name || o.label == m.label)
            {
                return Err(format!("metric {:?} (or its label) listed twice", m.name));
            }
        }
        Ok(())
    }
}

/// The observations of every env of a session: the payload of `ControlReply::Reset`.
///
/// Wire, after the header and the reply's `u32` variant index (1): `session_id` at offset 11,
/// `num_envs` at 19, then `obs` (its `u64` count at 23, data at 31) and `maps`.
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(module = "lookout._wire", frozen, eq, new = "from_fields", from_py_object)
)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationBatch {
    /// The session.
    pub session_id: u64,
    /// Envs in the session (K).
    pub num_envs: u32,
    /// Observations, `num_envs x obs_dim`, row-major (env after env).
    pub obs: Vec<f32>,
    /// Map observations, `num_envs x channels x rows x cols`, row-major; empty without maps.
    pub maps: Vec<u8>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode, ControlReply};

    #[test]
    fn reset_reply_obs_start_at_offset_31() {
        let batch = ObservationBatch {
            session_id: 5,
            num_envs: 2,
            obs: vec![1.0, 2.0],
            maps: vec![7],
        };
        let bytes = encode(&ControlReply::Reset(batch.clone()));
        assert_eq!(&bytes[7..11], &1u32.to_le_bytes());
        assert_eq!(&bytes[11..19], &5u64.to_le_bytes());
        assert_eq!(&bytes[19..23], &2u32.to_le_bytes());
        assert_eq!(&bytes[23..31], &2u64.to_le_bytes());
        assert_eq!(&bytes[31..35], &1.0f32.to_le_bytes());
        assert_eq!(&bytes[39..47], &1u64.to_le_bytes());
        assert_eq!(bytes[47], 7);
        assert_eq!(decode::<ControlReply>(&bytes), Ok(ControlReply::Reset(batch)));
    }

    #[test]
    fn spaces_out_of_bounds_are_refused_before_anything_is_allocated() {
        let good = EnvSpec {
            preset: "p".into(),
            profile: "game".into(),
            spaces: Spaces {
                obs_dim: 3,
                obs_parts: vec![ObsPart {
                    name: "x".into(),
                    dims: 3,
                }],
                map_shape: Some([1, 2, 3]),
                action_dim: 2,
                action_low: -1.0,
                action_high: 1.0,
            },
            episode_steps: 10,
            dt_s: 0.1,
            metrics: vec![MetricSpec {
                name: "upright_fraction".into(),
                label: "upright".into(),
                unit: "1".into(),
                better: Better::Higher,
                headline: true,
            }],
            config_toml: String::new(),
        };
        assert_eq!(good.check_bounds(), Ok(()));
        let spaced = |spaces: Spaces| EnvSpec {
            spaces,
            ..good.clone()
        };
        let refused = |spec: EnvSpec, what: &str| match spec.check_bounds() {
            Err(DecodeError::Malformed(text)) => assert!(text.contains(what), "{text}"),
            other => panic!("{what}: {other:?}"),
        };
        refused(
            spaced(Spaces {
                obs_dim: 1 << 31,
                ..good.spaces.clone()
            }),
            "obs_dim 2147483648",
        );
        refused(
            spaced(Spaces {
                obs_dim: 4,
                ..good.spaces.clone()
            }),
            "parts 3",
        );
        refused(
            spaced(Spaces {
                action_dim: 0,
                ..good.spaces.clone()
            }),
            "action_dim 0",
        );
        refused(
            spaced(Spaces {
                map_shape: Some([u32::MAX; 3]),
                ..good.spaces.clone()
            }),
            "map_shape",
        );
        // 968973220 x 49477 x 384773 = 2^64 + 4: a wrapping product would read 4 bytes
        let wrapping = spaced(Spaces {
            map_shape: Some([968_973_220, 49_477, 384_773]),
            ..good.spaces.clone()
        });
        assert_eq!(wrapping.spaces.map_len(), usize::MAX);
        refused(wrapping, "map_shape");
        refused(
            spaced(Spaces {
                action_low: f32::NAN,
                ..good.spaces.clone()
            }),
            "action bounds",
        );
        refused(
            spaced(Spaces {
                action_high: -1.0,
                ..good.spaces.clone()
            }),
            "action bounds [-1, -1]",
        );
        let metric = |name: &str, label: &str| MetricSpec {
            name: name.into(),
            label: label.into(),
            ..good.metrics[0].clone()
        };
        refused(
            EnvSpec {
                metrics: vec![metric("Upright", "upright")],
                ..good.clone()
            },
            "metric name \"Upright\"",
        );
        refused(
            EnvSpec {
                metrics: vec![metric("upright", "up  right")],
                ..good.clone()
            },
            "metric label",
        );
        refused(
            EnvSpec {
                metrics: vec![metric("a", "x"), metric("b", "x")],
                ..good.clone()
            },
            "listed twice",
        );
        refused(
            EnvSpec {
                metrics: (0..65)
                    .map(|i| metric(&format!("m{i}"), &format!("m{i}")))
                    .collect(),
                ..good
            },
            "65 metrics",
        );
    }

    #[test]
    fn map_len_multiplies_the_shape() {
        let mut spec = EnvSpec {
            preset: "p".into(),
            profile: "default".into(),
            spaces: Spaces {
                obs_dim: 2,
                obs_parts: vec![ObsPart {
                    name: "x".into(),
                    dims: 2,
                }],
                map_shape: Some([2, 3, 4]),
                action_dim: 2,
                action_low: -1.0,
                action_high: 1.0,
            },
            episode_steps: 10,
            dt_s: 0.05,
            metrics: Vec::new(),
            config_toml: String::new(),
        };
        assert_eq!(spec.spaces.map_len(), 24);
        spec.spaces.map_shape = None;
        assert_eq!(spec.spaces.map_len(), 0);
    }
}
