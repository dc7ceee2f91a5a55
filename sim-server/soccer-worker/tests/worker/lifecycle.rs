//! A worker's life: learners that die, a graceful shutdown, discovery with no flags at all.

use std::process::{Command, Stdio};
use std::time::Duration;

use lookout_proto::{decode, keyexpr, Goodbye};
use lookout_node::ZenohArgs;
use lookout_client::Client;
use zenoh::sample::SampleKind;
use zenoh::Wait;

use crate::helpers::{eventually, unique, wait_exit, Guard, Worker, WORKER_BIN};

#[test]
fn a_dead_learner_frees_its_slots() {
    let worker = Worker::start("death", &["--capacity", "16"]);
    let watcher = worker.client("watcher");
    let free = || watcher.info(&worker.id).map(|i| i.free_slots).unwrap_or(u32::MAX);
    let mut learner = Guard(
        Command::new(WORKER_BIN)
            .args([
                "loadgen",
                "--namespace",
                &worker.namespace,
                "--connect",
                &worker.endpoint,
            ])
            .args([
                "--no-multicast-scouting",
                "--envs",
                "4",
                "--seconds",
                "120",
                "--log-level",
                "warn",
            ])
            .stdout(Stdio::null())
            .spawn()
            .expect("spawn the loadgen learner"),
    );
    assert!(
        eventually(Duration::from_secs(20), || free() == 12),
        "the learner opened 4 slots"
    );
    learner.0.kill().expect("SIGKILL the learner");
    let _ = learner.0.wait();
    assert!(
        eventually(Duration::from_secs(5), || free() == 16),
        "slots freed within 5 s of the learner's death, free = {}",
        free()
    );
}

#[test]
fn sigterm_says_goodbye_withdraws_the_token_and_exits_cleanly() {
    let mut worker = Worker::start("sigterm", &[]);
    let client = worker.client("learner");
    let goodbyes = client
        .session()
        .declare_subscriber(keyexpr::worker_goodbyes(&worker.namespace))
        .wait()
        .expect("subscribe to goodbyes");
    let tokens = client
        .session()
        .liveliness()
        .declare_subscriber(keyexpr::worker_tokens(&worker.namespace))
        .history(true)
        .wait()
        .expect("subscribe to worker tokens");
    let present = tokens
        .recv_timeout(Duration::from_secs(5))
        .expect("channel")
        .expect("token");
    assert_eq!(present.kind(), SampleKind::Put);
    worker.signal("-TERM");
    let Some(sample) = goodbyes.recv_timeout(Duration::from_secs(5)).expect("channel") else {
        let status = wait_exit(&mut worker.child, Duration::from_secs(1));
        panic!("no goodbye within 5 s of SIGTERM; the worker's exit status: {status:?}");
    };
    let goodbye: Goodbye = decode(&sample.payload().to_bytes()).expect("a Goodbye");
    assert_eq!(
        (goodbye.worker_id.as_str(), goodbye.reason.as_str()),
        (worker.id.as_str(), "SIGTERM")
    );
    let gone = tokens
        .recv_timeout(Duration::from_secs(5))
        .expect("channel")
        .expect("token event");
    assert_eq!(gone.kind(), SampleKind::Delete);
    let status = wait_exit(&mut worker.child, Duration::from_secs(10)).expect("the worker exits");
    assert!(status.success(), "exit status {status}");
}

/// Whether the loopback interface has the MULTICAST flag (IFF_MULTICAST = 0x1000).
fn loopback_multicast() -> bool {
    std::fs::read_to_string("/sys/class/net/lo/flags")
        .ok()
        .and_then(|flags| u32::from_str_radix(flags.trim().trim_start_matches("0x"), 16).ok())
        .is_some_and(|flags| flags & 0x1000 != 0)
}

#[test]
fn with_no_flags_learners_find_workers_over_loopback_multicast() {
    let namespace = unique("multicast");
    let _worker = Guard(
        Command::new(WORKER_BIN)
            .args(["--namespace", &namespace, "--threads", "1", "--log-level", "warn"])
            .spawn()
            .expect("spawn lookout-worker"),
    );
    let config = zenoh::Config::try_from(&ZenohArgs::default()).expect("the default configuration");
    let client = Client::connect(config, &namespace, "learner").expect("connect");
    match client.wait_for_workers(1, Duration::from_secs(15)) {
        Ok(workers) => assert_eq!(workers.len(), 1),
        Err(err) if !loopback_multicast() => {
            eprintln!("skipped: the loopback interface has no MULTICAST flag here ({err})");
        }
        Err(err) => panic!("no worker found over loopback multicast: {err}"),
    }
}
