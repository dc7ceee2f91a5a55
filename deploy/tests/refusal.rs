//! Models that do not fit the preset are refused with the difference named.

use lookout_deploy::error::DeployError;
use lookout_deploy::policy::Policy;

use crate::support;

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
    let spec = lookout_deploy::spec::EnvSpecLike::with_overrides(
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
