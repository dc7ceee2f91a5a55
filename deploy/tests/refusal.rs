//! Models that do not fit the preset are refused with the difference named: other spaces, a
//! damaged graph or metadata, an older or a newer export format; and a model without an
//! action std is refused sampling, in `eval` and in a node, before it starts.

use std::net::TcpListener;
use std::process::Command;
use std::time::Duration;

use lookout_deploy::{evaluate, ActionMode, DeployError, HeadNode, Policy, SharedPolicy};

use crate::support;

/// The metadata edits that make the fixture an export without an action std (a SAC policy),
/// and what refusing to sample it says.
const WITHOUT_STD: [(&str, Option<&str>); 2] = [
    ("lookout.action_std", Some("null")),
    ("lookout.algo", Some("sac")),
];
const NO_STD_SAID: &str = "this export records no action std (algo sac): it can only play its mean";

fn refusal(model: &std::path::Path, preset: &str) -> String {
    match Policy::load(model, &support::spec(preset)) {
        Ok(_) => panic!("{} was accepted for {preset}", model.display()),
        Err(err) => err.to_string(),
    }
}

#[test]
fn a_model_of_another_observation_size_is_refused() {
    let err = refusal(&support::fixture(), "position_base");
    assert!(
        err.contains("does not fit preset position_base (thesis)"),
        "{err}"
    );
    assert!(
        err.contains("model expects 22 observation values (position_history), preset position_base has 18"),
        "{err}"
    );
    assert!(
        err.contains("model was trained on preset position_history, not position_base"),
        "{err}"
    );
}

#[test]
fn a_vector_model_is_refused_for_a_map_preset() {
    let err = refusal(&support::fixture(), "position_history_maps");
    assert!(
        err.contains("model map observation is None, preset position_history_maps has Some([2, 60, 90])"),
        "{err}"
    );
    assert!(
        err.contains(r#"the graph's inputs are ["obs"], preset position_history_maps needs ["map", "vec"]"#),
        "{err}"
    );
}

#[test]
fn the_fixture_fits_its_own_preset() {
    let mut policy = Policy::load(support::fixture(), &support::spec("position_history")).unwrap();
    let action = policy.act(&[0.5; 22]).unwrap().to_vec();
    assert_eq!(action.len(), 2);
    assert!(action.iter().all(|a| (-1.0..=1.0).contains(a)));
    assert!(matches!(
        policy.act(&[0.5; 18]),
        Err(DeployError::InputLength {
            expected: 22,
            got: 18,
            ..
        })
    ));
}

#[test]
fn wrong_preset_metadata_is_refused() {
    let Some(models) = support::python_models() else {
        return;
    };
    let err = refusal(&models.join("mislabelled.onnx"), "position_base");
    assert!(
        err.contains("model was trained on preset velocity_base, not position_base"),
        "{err}"
    );
    assert!(!err.contains("observation values"), "the sizes agree: {err}");
}

#[test]
fn a_graph_that_contradicts_its_metadata_is_refused() {
    let Some(models) = support::python_models() else {
        return;
    };
    let err = refusal(&models.join("tampered.onnx"), "position_base");
    assert!(
        err.contains("the graph's input `obs` is ONNX type 1 of shape [batch, 22], but its metadata says type 1 of shape [batch, 18]"),
        "{err}"
    );
}

#[test]
fn a_run_with_other_simulation_parameters_is_refused() {
    let Some(models) = support::python_models() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let overrides = dir.path().join("o.toml");
    std::fs::write(&overrides, "[reward]\nball_visible = 2.0\n").unwrap();
    let spec = lookout_deploy::EnvSpecLike::with_overrides(
        "position_base",
        lookout_sim::Profile::Thesis,
        Some(&overrides),
    )
    .unwrap();
    let err = Policy::load(models.join("position_base.onnx"), &spec)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("reward.ball_visible (model 1.0, deployment 2.0)"),
        "{err}"
    );
}

#[test]
fn a_file_that_is_not_onnx_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.onnx");
    std::fs::write(&path, b"not a model").unwrap();
    let err = refusal(&path, "position_base");
    assert!(
        err.starts_with(&format!("cannot read the ONNX model {}", path.display())),
        "{err}"
    );
}

/// The fixture with metadata `changes`, loaded for its own preset.
fn load_edited(
    changes: &[(&str, Option<&str>)],
) -> (tempfile::TempDir, std::path::PathBuf, Result<Policy, DeployError>) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.onnx");
    support::edited_fixture(&path, changes, |_| {});
    let loaded = Policy::load(&path, &support::spec("position_history"));
    (dir, path, loaded)
}

#[test]
fn a_format_1_model_is_refused_saying_to_export_it_again() {
    // What a format-1 export records: no action std, and another format number.
    let (_dir, path, loaded) =
        load_edited(&[("lookout.export_format", Some("1")), ("lookout.action_std", None)]);
    let err = loaded.unwrap_err();
    assert!(
        matches!(err, DeployError::ExportFormat { ref found, reads: "2" } if found == "1"),
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("the model is export format \"1\", this build reads format \"2\""),
        "{text}"
    );
    assert!(
        text.contains("re-export it with `lookout export RUN --out FILE`"),
        "{text}"
    );
    assert!(!text.contains("update lookout-deploy"), "{text}");
    let out = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args(["eval", "--episodes", "1", "--model"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("re-export it with `lookout export"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_newer_format_model_is_refused_saying_to_update_lookout_deploy() {
    let (_dir, path, loaded) = load_edited(&[("lookout.export_format", Some("3"))]);
    let err = loaded.unwrap_err();
    assert!(
        matches!(err, DeployError::ExportFormat { ref found, reads: "2" } if found == "3"),
        "{err:?}"
    );
    let said = "the model is export format \"3\", this build reads format \"2\": the file is newer than \
                this build; update lookout-deploy";
    let text = err.to_string();
    assert!(text.contains(said), "{text}");
    assert!(!text.contains("re-export"), "{text}");
    for subcommand in ["eval", "serve"] {
        let out = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
            .args([subcommand, "--model"])
            .arg(&path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && stderr.contains(said),
            "{subcommand}: {stderr}"
        );
    }
}

#[test]
fn a_damaged_action_std_is_refused_naming_the_key() {
    for (value, problem) in [
        (Some("[0.1]"), "1 values for 2 action dimensions"),
        (
            Some("[0.1, -0.3]"),
            "the std of action dimension 1 is -0.3, it must be finite and > 0",
        ),
        (Some("[NaN, 0.3]"), "expected value"),
        (None, "missing"),
    ] {
        let (_dir, _path, loaded) = load_edited(&[("lookout.action_std", value)]);
        let err = loaded.unwrap_err();
        assert!(
            matches!(err, DeployError::Metadata { ref key, .. } if key == "lookout.action_std"),
            "{value:?}: {err:?}"
        );
        let text = err.to_string();
        assert!(
            text.contains("model metadata `lookout.action_std`: ") && text.contains(problem),
            "{value:?}: {text}"
        );
    }
}

#[test]
fn a_graph_without_the_action_mean_output_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.onnx");
    support::edited_fixture(&path, &[], |proto| {
        proto.graph.as_mut().unwrap().output.truncate(2);
    });
    let err = refusal(&path, "position_history");
    assert!(
        err.contains(
            r#"the graph's outputs are ["action", "value"], a lookout export has ["action", "value", "action_mean"]"#
        ),
        "{err}"
    );
}

#[test]
fn a_model_without_an_action_std_plays_its_mean_and_refuses_sampling() {
    let (_dir, path, loaded) = load_edited(&WITHOUT_STD);
    let mut policy = loaded.unwrap();
    assert_eq!(policy.spec().action_std, None);
    let mean = policy.act(&[0.5; 22]).unwrap().to_vec();
    let mut rng = lookout_deploy::action_rng(0, 0);
    let err = policy.act_sampled(&[0.5; 22], &[], &mut rng).unwrap_err();
    assert!(
        matches!(err, DeployError::NoActionStd { ref algo } if algo == "sac"),
        "{err:?}"
    );
    assert!(err.to_string().contains(NO_STD_SAID), "{err}");
    assert_eq!(policy.act(&[0.5; 22]).unwrap(), mean, "the mean still plays");

    let spec = support::spec("position_history");
    let shared = SharedPolicy::load(&path, &spec).unwrap();
    let err = evaluate(&shared, &spec, 0, 1, ActionMode::Sampled { seed: 0 }).unwrap_err();
    assert!(err.to_string().contains(NO_STD_SAID), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args(["eval", "--episodes", "1", "--sampled", "--model"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains(NO_STD_SAID),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_sampled_node_of_a_model_without_an_action_std_is_refused_at_start() {
    let (_dir, path, loaded) = load_edited(&WITHOUT_STD);
    let spec = support::spec("position_history");
    let stale = Duration::from_millis(500);
    match HeadNode::new(loaded.unwrap(), &spec, stale, ActionMode::Sampled { seed: 0 }) {
        Ok(_) => panic!("a sampled node of a model without a std was made"),
        Err(err) => {
            assert!(
                matches!(err, DeployError::NoActionStd { ref algo } if algo == "sac"),
                "{err:?}"
            );
            assert!(err.to_string().contains(NO_STD_SAID), "{err}");
        }
    }
    let mean = HeadNode::new(
        Policy::load(&path, &spec).unwrap(),
        &spec,
        stale,
        ActionMode::Mean,
    );
    assert!(mean.is_ok(), "the mean node of the same model starts");

    // The binary refuses before it joins Zenoh: it would otherwise fail (or wait) on the
    // router nobody listens at.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let out = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args([
            "serve",
            "--sampled",
            "--mode",
            "client",
            "--no-multicast-scouting",
            "--connect",
        ])
        .arg(format!("tcp/127.0.0.1:{port}"))
        .arg("--model")
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains(NO_STD_SAID), "{stderr}");
    assert!(
        !stderr.contains("Zenoh") && !stderr.contains("head-behaviour node running"),
        "{stderr}"
    );
}
