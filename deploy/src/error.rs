//! [`DeployError`]: why a model cannot be loaded or run, and why an evaluation failed.

use std::path::PathBuf;

use lookout_sim::ConfigError;
use lookout_sim::SimError;

/// What went wrong in the deploy runtime. Every message names the file or the mismatch and
/// says what to do.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DeployError {
    /// The model file could not be read or is not an ONNX model.
    #[error("cannot read the ONNX model {path}: {problem}")]
    Read {
        /// The model file.
        path: PathBuf,
        /// The I/O or protobuf error.
        problem: String,
    },
    /// The model lacks lookout metadata, or a value cannot be parsed (not a `lookout export` file?).
    #[error(
        "model metadata `{key}`: {problem} (export the model with `lookout export`, which records the preset \
         and the observation layout)"
    )]
    Metadata {
        /// The `metadata_props` key.
        key: String,
        /// What is missing or wrong.
        problem: String,
    },
    /// The model was written in another export format than this build reads. An older file (a
    /// format-1 file has no `action_mean` output and no `lookout.action_std`) is to be exported
    /// again; a newer one needs a newer `lookout-deploy`.
    #[error(
        "the model is export format {found:?}, this build reads format {reads:?}{}",
        export_format_advice(.found, .reads)
    )]
    ExportFormat {
        /// The file's `lookout.export_format`.
        found: String,
        /// The format this build reads.
        reads: &'static str,
    },
    /// Sampled actions were asked of a model that records no action std.
    #[error(
        "this export records no action std (algo {algo}): it can only play its mean (its noise is not a \
         state-independent Gaussian: gSDE, SAC, TD3 or TQC); play it without sampling"
    )]
    NoActionStd {
        /// The model's training algorithm (`lookout.algo`).
        algo: String,
    },
    /// The model does not fit the simulation preset it is asked to run in.
    #[error("model {path} does not fit preset {preset} ({profile}): {}", differences.join("; "))]
    Mismatch {
        /// The model file.
        path: PathBuf,
        /// The preset it was checked against.
        preset: String,
        /// The profile it was checked against.
        profile: String,
        /// Each difference, in words ("model expects 22 observation values ...").
        differences: Vec<String>,
    },
    /// tract could not analyse, optimise or plan the graph.
    #[error("cannot prepare the ONNX model {path} for inference: {problem}")]
    Model {
        /// The model file.
        path: PathBuf,
        /// tract's error chain.
        problem: String,
    },
    /// An observation of the wrong length was passed to the policy.
    #[error("the policy takes {expected} {what}, got {got}")]
    InputLength {
        /// `"observation values"` or `"map bytes"`.
        what: &'static str,
        /// What the model takes.
        expected: usize,
        /// What arrived.
        got: usize,
    },
    /// tract failed while running the graph.
    #[error("inference failed: {0}")]
    Inference(String),
    /// A Zenoh operation failed.
    #[error("cannot {what}: {problem}")]
    Transport {
        /// What the node was doing.
        what: &'static str,
        /// Zenoh's error.
        problem: String,
    },
    /// A setting is out of range.
    #[error("{0}")]
    Settings(String),
    /// The simulation preset or configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The simulation failed (a game log, an env).
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// What to do about a model of export format `found` when this build reads `reads`: update
/// `lookout-deploy` when the file is newer (a larger format number), else export it again.
fn export_format_advice(found: &str, reads: &str) -> &'static str {
    match (found.trim().parse::<u64>(), reads.parse::<u64>()) {
        (Ok(found), Ok(reads)) if found > reads => {
            ": the file is newer than this build; update lookout-deploy (build it from the lookout \
             version that exported the model)"
        }
        _ => {
            " (format 2 adds the unclipped `action_mean` output and `lookout.action_std`): re-export it \
             with `lookout export RUN --out FILE`"
        }
    }
}
