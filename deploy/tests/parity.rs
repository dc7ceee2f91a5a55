//! tract against onnxruntime and torch: the same outputs (action, value, unclipped action
//! mean) within 1e-5 on the random observations `make_models.py` recorded, for a vector and a
//! map (CNN) policy.

use std::path::Path;

use lookout_deploy::Policy;
use serde_json::{json, Value};

use crate::support;

const ATOL: f64 = 1e-5;

fn rows(v: &Value) -> Vec<Vec<f64>> {
    serde_json::from_value(v.clone()).unwrap()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
}

/// Runs every recorded input through tract and compares with the recorded outputs.
fn check(models: &Path, name: &str) {
    let mut policy = Policy::load(models.join(format!("{name}.onnx")), &support::spec(name)).unwrap();
    let parity: Value =
        serde_json::from_str(&std::fs::read_to_string(models.join(format!("{name}.parity.json"))).unwrap())
            .unwrap();
    let inputs = &parity["inputs"];
    let vec_rows = rows(inputs.get("obs").unwrap_or(&inputs["vec"]));
    let map_rows = inputs.get("map").map(rows);
    let (mut worst_torch, mut worst_ort, mut ort_vs_torch) = (0.0f64, 0.0f64, 0.0f64);
    for (i, obs) in vec_rows.iter().enumerate() {
        let obs: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
        let map: Vec<u8> = map_rows
            .as_ref()
            .map_or_else(Vec::new, |m| m[i].iter().map(|&x| x as u8).collect());
        let action: Vec<f64> = policy
            .act_with_maps(&obs, &map)
            .unwrap()
            .iter()
            .map(|&x| f64::from(x))
            .collect();
        let value = [f64::from(policy.value())];
        let mean: Vec<f64> = policy.action_mean().iter().map(|&x| f64::from(x)).collect();
        for (source, worst) in [("torch", &mut worst_torch), ("onnxruntime", &mut worst_ort)] {
            let want = |output: &str| rows(&parity[source][output])[i].clone();
            *worst = worst
                .max(max_diff(&action, &want("action")))
                .max(max_diff(&value, &want("value")))
                .max(max_diff(&mean, &want("action_mean")));
        }
        let (ort, torch) = (&parity["onnxruntime"], &parity["torch"]);
        for output in ["action", "value", "action_mean"] {
            ort_vs_torch = ort_vs_torch.max(max_diff(&rows(&ort[output])[i], &rows(&torch[output])[i]));
        }
    }
    eprintln!("{name}: max |tract - torch| {worst_torch:.2e}, |tract - ort| {worst_ort:.2e}, |ort - torch| {ort_vs_torch:.2e}");
    assert!(
        worst_torch <= ATOL && worst_ort <= ATOL && ort_vs_torch <= ATOL,
        "{name} beyond {ATOL}"
    );
    let clipped = rows(&parity["torch"]["action"])
        .iter()
        .flatten()
        .any(|a| a.abs() == 1.0);
    assert!(
        clipped,
        "{name}: the test policy's means reach the bounds, so the clip is exercised"
    );
    let outside = rows(&parity["torch"]["action_mean"])
        .iter()
        .flatten()
        .any(|m| m.abs() > 1.0);
    assert!(
        outside,
        "{name}: some unclipped means lie outside the bounds, so action_mean is not the action"
    );
}

#[test]
fn tract_matches_torch_and_onnxruntime_on_a_vector_policy() {
    let Some(models) = support::python_models() else {
        return;
    };
    check(models, "position_base");
    check(models, "position_history");
}

#[test]
fn tract_matches_torch_and_onnxruntime_on_a_map_policy() {
    let Some(models) = support::python_models() else {
        return;
    };
    check(models, "pattern_base_maps");
}

/// Rewrites `tests/fixtures/position_history.onnx` with a fresh export (run by hand after a
/// change of the observation layout or the metadata format).
#[test]
#[ignore = "rewrites the committed fixture"]
fn regenerate_fixture() {
    let python = support::python().expect("a Python with the learner's dependencies");
    let dir = tempfile::tempdir().unwrap();
    let specs = json!({
        "position_base": support::spec_record("position_base", false),
        "position_history": support::spec_record("position_history", false),
    });
    support::make_models(&python, &specs, dir.path());
    std::fs::create_dir_all(support::fixture().parent().unwrap()).unwrap();
    std::fs::copy(dir.path().join("position_history.onnx"), support::fixture()).unwrap();
}
