//! `lookout-worker loadgen` against two workers of one namespace.

use std::process::Command;

use crate::helpers::{unique, Worker, WORKER_BIN};

#[test]
fn loadgen_splits_the_envs_over_the_workers_and_reports_json() {
    let namespace = unique("loadgen");
    let workers = [
        Worker::start_in(&namespace, &[]),
        Worker::start_in(&namespace, &[]),
    ];
    let output = Command::new(WORKER_BIN)
        .args(["loadgen", "--namespace", &namespace, "--no-multicast-scouting"])
        .args([
            "--connect",
            &workers[0].endpoint,
            "--connect",
            &workers[1].endpoint,
        ])
        .args([
            "--envs",
            "5",
            "--workers",
            "2",
            "--seconds",
            "0.3",
            "--json",
            "--log-level",
            "warn",
        ])
        .output()
        .expect("run loadgen");
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&output.stdout).expect("a JSON report");
    let mut used: Vec<&str> = report["workers"]
        .as_array()
        .expect("workers")
        .iter()
        .filter_map(|w| w.as_str())
        .collect();
    used.sort_unstable();
    let mut ids = [workers[0].id.as_str(), workers[1].id.as_str()];
    ids.sort_unstable();
    assert_eq!(used, ids);
    assert!(report["vector_steps"].as_u64().expect("vector_steps") > 0);
    let per_vector_step = report["env_steps_per_s"].as_f64().expect("env steps/s")
        / report["vector_steps_per_s"].as_f64().expect("vector steps/s");
    assert!((per_vector_step - 5.0).abs() < 1e-6, "{per_vector_step}");
    assert!(report["rtt_p50_us"].as_f64().expect("p50") <= report["rtt_p99_us"].as_f64().expect("p99"));
}
