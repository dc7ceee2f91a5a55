//! `lookout-deploy eval` against an evaluation of the same games through the simulation's
//! `VecEnv` (the path the workers take for `lookout eval`), with the same ONNX policy: the
//! numbers are identical, bit for bit; and sampled evaluation (`--sampled`), reproducible per
//! action seed whatever the threads.

use std::process::Command;
use std::sync::Arc;

use lookout_deploy::{evaluate, ActionMode, SharedPolicy};
use lookout_sim::EpisodeSummary;
use lookout_sim::EvaluationSummary;
use lookout_sim::VecEnv;
use serde_json::{json, Value};

use crate::support;

const SEED: u64 = 5;
const GAMES: usize = 2;

/// Episode 0 of envs 0..GAMES in a run seeded SEED, stepped together with the policy at
/// batch 1 per env, as a worker session steps them.
fn through_vec_env(policy: &SharedPolicy) -> Vec<EpisodeSummary> {
    let spec = support::spec("position_history");
    let indices: Vec<u64> = (0..GAMES as u64).collect();
    let mut envs = VecEnv::new(Arc::clone(spec.config()), SEED, &indices).unwrap();
    let (d, a) = (envs.obs_dim(), envs.action_dim());
    let mut policy = policy.instance().unwrap();
    let mut actions = vec![0.0; GAMES * a];
    let mut summaries: Vec<Option<EpisodeSummary>> = vec![None; GAMES];
    while summaries.iter().any(Option::is_none) {
        for (i, action) in actions.chunks_mut(a).enumerate() {
            action.copy_from_slice(policy.act(&envs.obs()[i * d..(i + 1) * d]).unwrap());
        }
        envs.step(&actions).unwrap();
        for finished in envs.finished() {
            summaries[finished.slot].get_or_insert(finished.summary);
        }
    }
    summaries.into_iter().map(Option::unwrap).collect()
}

/// The JSON report of `lookout-deploy eval --json` of `model` on the GAMES games of SEED,
/// with `extra` flags; the run must succeed.
fn eval_json(model: &std::path::Path, extra: &[&str]) -> Value {
    let out = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args([
            "eval",
            "--episodes",
            &GAMES.to_string(),
            "--seed",
            &SEED.to_string(),
            "--json",
        ])
        .args(extra)
        .arg("--model")
        .arg(model)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn deploy_eval_equals_an_evaluation_through_vec_env() {
    let model = support::fixture();
    let report = eval_json(&model, &[]);
    assert_eq!(
        (report["preset"].as_str(), report["profile"].as_str()),
        (Some("position_history"), Some("thesis"))
    );
    assert_eq!(report["seed"], SEED);
    assert_eq!(
        (&report["actions"], &report["action_seed"]),
        (&json!("mean"), &Value::Null)
    );

    let spec = support::spec("position_history");
    let policy = SharedPolicy::load(&model, &spec).unwrap();
    let expected = through_vec_env(&policy);
    assert!(expected.iter().all(|e| e.length == spec.config().episode_steps));
    let mut summary = report["summary"].clone();
    let coverage = summary["field_coverage"]["mean"]
        .as_f64()
        .expect("field coverage counted");
    assert!(coverage > 0.0 && coverage < 1.0, "{coverage}");
    summary["field_coverage"] = Value::Null;
    assert_eq!(
        summary,
        serde_json::to_value(EvaluationSummary::of(&expected)).unwrap()
    );
    let games = evaluate(&policy, &spec, SEED, GAMES as u32, ActionMode::Mean).unwrap();
    assert_eq!(
        games.iter().map(|g| g.summary).collect::<Vec<_>>(),
        expected,
        "the library path too"
    );
}

#[test]
fn eval_prints_a_table_by_default_and_refuses_a_mismatched_preset() {
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
            .args(["eval", "--episodes", "1", "--model"])
            .arg(support::fixture())
            .args(extra)
            .output()
            .unwrap()
    };
    let out = run(&["--env", "position_base"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("model expects 22 observation values (position_history), preset position_base has 18"),
        "{err}"
    );
    let out = run(&["--profile", "reference"]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("model was trained with profile thesis, not reference")
    );
}

#[test]
fn sampled_eval_runs_records_its_mode_and_does_not_depend_on_the_threads() {
    let model = support::fixture();
    let report = eval_json(&model, &["--sampled", "--action-seed", "7"]);
    assert_eq!(
        (&report["actions"], &report["action_seed"]),
        (&json!("sampled"), &json!(7))
    );

    let spec = support::spec("position_history");
    let policy = SharedPolicy::load(&model, &spec).unwrap();
    let sampled = |seed: u64, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let games = pool
            .install(|| evaluate(&policy, &spec, SEED, GAMES as u32, ActionMode::Sampled { seed }))
            .unwrap();
        games.iter().map(|g| g.summary).collect::<Vec<_>>()
    };
    let one_thread = sampled(7, 1);
    assert_eq!(
        one_thread,
        sampled(7, GAMES),
        "each game draws from its own stream"
    );
    let mut summary = report["summary"].clone();
    summary["field_coverage"] = Value::Null;
    assert_eq!(
        summary,
        serde_json::to_value(EvaluationSummary::of(&one_thread)).unwrap(),
        "the binary plays the library's games"
    );
    assert_ne!(one_thread, sampled(8, 1), "another action seed, other games");
    let mean = evaluate(&policy, &spec, SEED, GAMES as u32, ActionMode::Mean).unwrap();
    assert_ne!(
        one_thread,
        mean.iter().map(|g| g.summary).collect::<Vec<_>>(),
        "samples are not the mean"
    );
    let table = Command::new(env!("CARGO_BIN_EXE_lookout-deploy"))
        .args([
            "eval",
            "--episodes",
            "1",
            "--sampled",
            "--action-seed",
            "3",
            "--model",
        ])
        .arg(&model)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&table.stdout).contains("(sampled, action seed 3)"));
}
