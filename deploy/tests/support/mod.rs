//! Shared helpers: the committed fixture model, hand-edited copies of it, the simulation's
//! env-spec records, and the models `support/make_models.py` exports with the real Python
//! exporter (once per test run, when a Python with the learner's dependencies is found).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use lookout_deploy::{EnvSpecLike, ExpectedEnv};
use lookout_sim::Profile;
use prost::Message;
use serde_json::{json, Value};
use tract_onnx::pb::{ModelProto, StringStringEntryProto};
use tract_onnx::prelude::Framework;

/// The crate's folder.
pub fn manifest_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// `tests/fixtures/position_history.onnx`: a 64-64 ReLU PPO policy for `position_history`
/// (default profile) exported by `lookout export`, without a recorded config (so changes of
/// unrelated simulation defaults do not invalidate it). Regenerate with
/// `cargo test -p lookout-deploy --test deploy -- --ignored regenerate_fixture`.
pub fn fixture() -> PathBuf {
    manifest_dir().join("tests/fixtures/position_history.onnx")
}

/// Writes to `target` a copy of the fixture whose metadata `changes` set (`Some`, adding the key
/// when missing) or remove (`None`), and whose graph `edit` then changes.
pub fn edited_fixture(target: &Path, changes: &[(&str, Option<&str>)], edit: impl FnOnce(&mut ModelProto)) {
    let mut proto = tract_onnx::onnx().proto_model_for_path(fixture()).unwrap();
    for &(key, value) in changes {
        proto.metadata_props.retain(|p| p.key != key);
        if let Some(value) = value {
            proto.metadata_props.push(StringStringEntryProto {
                key: key.to_owned(),
                value: value.to_owned(),
            });
        }
    }
    edit(&mut proto);
    std::fs::write(target, proto.encode_to_vec()).unwrap();
}

/// The spec of `preset` (default profile).
pub fn spec(preset: &str) -> EnvSpecLike {
    EnvSpecLike::for_preset(preset, Profile::Thesis).unwrap()
}

/// The `env_spec` a worker reports for `preset` (what `run.json` records), built from the sim.
pub fn spec_record(preset: &str, with_config: bool) -> Value {
    let spec = spec(preset);
    let mut record = serde_json::to_value(spec.spaces()).unwrap();
    let rest = json!({
        "preset": preset,
        "profile": spec.profile().name(),
        "episode_steps": spec.config().episode_steps,
        "dt_s": spec.config().dt_s,
        "config_toml": with_config.then(|| spec.config().to_toml()),
    });
    record
        .as_object_mut()
        .unwrap()
        .extend(rest.as_object().unwrap().clone());
    record
}

/// The Python that runs the exporter: `$LOOKOUT_PYTHON`, else the repository's `.venv`;
/// `None` when neither has torch, stable-baselines3, onnx and onnxruntime. Under CI (`CI` set),
/// where `make test` creates the venv first, a missing one is a failure, not a skip.
pub fn python() -> Option<PathBuf> {
    let candidates = std::env::var_os("LOOKOUT_PYTHON")
        .map(PathBuf::from)
        .into_iter()
        .chain([manifest_dir().join("../.venv/bin/python")]);
    let found = candidates.into_iter().find(|python| {
        Command::new(python)
            .args(["-c", "import torch, stable_baselines3, onnx, onnxruntime"])
            .output()
            .is_ok_and(|out| out.status.success())
    });
    assert!(
        found.is_some() || std::env::var_os("CI").is_none(),
        "CI is set but no Python with torch, stable-baselines3, onnx and onnxruntime was found: run `make venv`"
    );
    found
}

/// Runs `make_models.py` with `specs` into `out` (the learner package from this checkout).
pub fn make_models(python: &Path, specs: &Value, out: &Path) {
    let specs_path = out.join("specs.json");
    std::fs::write(&specs_path, specs.to_string()).unwrap();
    let script = manifest_dir().join("tests/support/make_models.py");
    let result = Command::new(python)
        .arg(&script)
        .arg(&specs_path)
        .arg(out)
        .env("PYTHONPATH", manifest_dir().join("../learner"))
        .output()
        .expect("the Python exporter starts");
    assert!(
        result.status.success(),
        "{} failed:\n{}",
        script.display(),
        String::from_utf8_lossy(&result.stderr)
    );
}

/// The folder of Python-exported models (see `make_models.py`), or `None` (with a message
/// saying why the test is skipped) when no suitable Python is found.
pub fn python_models() -> Option<&'static Path> {
    static MODELS: OnceLock<Option<tempfile::TempDir>> = OnceLock::new();
    let dir = MODELS.get_or_init(|| {
        let python = python()?;
        let dir = tempfile::tempdir().unwrap();
        let specs = json!({
            "position_base": spec_record("position_base", true),
            "position_history": spec_record("position_history", true),
            "pattern_base_maps": spec_record("pattern_base_maps", true),
        });
        make_models(&python, &specs, dir.path());
        Some(dir)
    });
    if dir.is_none() {
        eprintln!(
            "SKIPPED: no Python with torch, stable-baselines3, onnx and onnxruntime (set $LOOKOUT_PYTHON or \
             create .venv) — the exporter parity tests need one"
        );
    }
    dir.as_ref().map(tempfile::TempDir::path)
}
