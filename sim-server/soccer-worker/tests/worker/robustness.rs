//! Hostile input: thousands of random and mutated messages on every key the worker listens
//! to, and messages of another protocol version. The worker answers or counts each one and
//! keeps serving.

use std::path::Path;
use std::time::Duration;

use lookout_proto::{
    decode, encode, keyexpr, ControlReply, ErrorCode, StepError, StepRequest, WorkerInfo, PROTOCOL_VERSION,
};
use lookout_client::{Client, OpenParams};
use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use zenoh::qos::CongestionControl;
use zenoh::query::ConsolidationMode;
use zenoh::Wait;

use crate::helpers::{eventually, Worker};

/// Every golden message of the protocol.
fn goldens() -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../proto/golden");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("proto/golden")
        .map(|entry| entry.expect("dir entry").path())
        .filter(|path| path.extension().is_some_and(|e| e == "bin"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| std::fs::read(p).expect("golden file"))
        .collect()
}

/// A random mutation of `bytes`: a bit flip, a byte set, a truncation, an extension, or a
/// huge length written somewhere.
fn mutate(rng: &mut Xoshiro256PlusPlus, bytes: &[u8]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    let at = rng.random_range(0..out.len().max(1));
    match rng.random_range(0..5) {
        0 if !out.is_empty() => out[at] ^= 1 << rng.random_range(0..8),
        1 if !out.is_empty() => out[at] = rng.random(),
        2 => out.truncate(at),
        3 => out.extend((0..rng.random_range(1..64)).map(|_| rng.random::<u8>())),
        _ if out.len() >= at + 8 => {
            let huge = [u64::MAX, 1 << 40, u64::from(u32::MAX), 1 << 20][rng.random_range(0..4)];
            out[at..at + 8].copy_from_slice(&huge.to_le_bytes());
        }
        _ => out.push(rng.random()),
    }
    out
}

/// `count` payloads: mutated goldens, random bytes, and valid headers with random bodies.
fn payloads(rng: &mut Xoshiro256PlusPlus, count: usize) -> Vec<Vec<u8>> {
    let goldens = goldens();
    (0..count)
        .map(|i| match i % 3 {
            0 => {
                let golden = &goldens[rng.random_range(0..goldens.len())];
                mutate(rng, golden)
            }
            1 => (0..rng.random_range(0..200)).map(|_| rng.random()).collect(),
            _ => {
                let mut out = goldens[rng.random_range(0..goldens.len())][..7].to_vec();
                out.extend((0..rng.random_range(0..100)).map(|_| rng.random::<u8>()));
                out
            }
        })
        .collect()
}

/// Sends `payload` to `key` as a query; returns the one reply's payload.
fn query(client: &Client, key: &str, payload: Vec<u8>) -> Vec<u8> {
    let replies = client
        .session()
        .get(key)
        .payload(payload)
        .consolidation(ConsolidationMode::None)
        .timeout(Duration::from_secs(5))
        .wait()
        .expect("send the query");
    let reply = replies.recv().expect("every query is answered");
    let sample = reply.result().expect("an ordinary reply, not a Zenoh error");
    sample.payload().to_bytes().into_owned()
}

fn put(client: &Client, key: &str, payload: Vec<u8>) {
    client
        .session()
        .put(key, payload)
        .congestion_control(CongestionControl::Block)
        .wait()
        .expect("publish");
}

#[test]
fn garbage_on_every_key_is_answered_or_counted_and_the_worker_keeps_serving() {
    let worker = Worker::start("fuzz", &["--capacity", "4096"]);
    let client = worker.client("learner");
    let (ns, id) = (worker.namespace.as_str(), worker.id.as_str());
    let mut target = client
        .open(id, OpenParams::new("pattern_base", 0..2))
        .expect("open");
    target.reset(None).expect("reset");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(0x10c0);
    let mut errors = 0;
    for payload in payloads(&mut rng, 1500) {
        let reply: ControlReply = decode(&query(&client, &keyexpr::worker_control(ns, id), payload))
            .expect("control replies always decode");
        errors += usize::from(matches!(reply, ControlReply::Error(_)));
    }
    assert!(errors > 1400, "nearly every garbage request is refused: {errors}");
    for payload in payloads(&mut rng, 150) {
        let info: WorkerInfo = decode(&query(&client, &keyexpr::worker_info(ns, id), payload)).expect("info");
        assert_eq!(info.worker_id, id);
    }
    let sid = target.session_id();
    let mut keys = vec![keyexpr::step_actions(ns, id, "learner", sid)];
    keys.extend((0..20).map(|i| keyexpr::step_actions(ns, id, &format!("l{i}"), rng.random())));
    keys.push(format!("lookout/{ns}/worker/{id}/session/learner/007/actions"));
    keys.push(format!("lookout/{ns}/worker/{id}/session/learner/x/actions"));
    let mut sent = 0u64;
    for (i, payload) in payloads(&mut rng, 3000).into_iter().enumerate() {
        put(&client, &keys[i % keys.len()], payload);
        sent += 1;
    }
    let bad_steps = [
        StepRequest {
            session_id: sid,
            seq: 0,
            capability: target.capability(),
            actions: vec![0.0; 8],
        },
        StepRequest {
            session_id: sid,
            seq: 9,
            capability: target.capability(),
            actions: vec![f32::NAN; 8],
        },
        StepRequest {
            session_id: sid + 1,
            seq: 9,
            capability: target.capability(),
            actions: vec![0.0; 8],
        },
        StepRequest {
            session_id: sid,
            seq: 9,
            capability: target.capability(),
            actions: vec![0.0; 7],
        },
    ];
    for request in &bad_steps {
        put(&client, &keys[0], encode(request));
        sent += 1;
    }
    let dropped = || client.info(id).map(|i| i.dropped_messages).unwrap_or(0);
    assert!(
        eventually(Duration::from_secs(15), || dropped() >= sent),
        "every bad step request is counted: {} of {sent}",
        dropped()
    );
    assert_eq!(dropped(), sent);
    let reply = target.step(&[0.5; 8]).expect("the target session still steps");
    assert_eq!(reply.seq, 1, "no garbage was stepped");
    target.close().expect("close");
    let mut fresh = client
        .open(id, OpenParams::new("pattern_base_maps", 0..2))
        .expect("a new session");
    fresh.reset(None).expect("reset");
    fresh.step(&[0.0; 8]).expect("step");
    fresh.close().expect("close");
}

fn with_version(mut bytes: Vec<u8>, version: u16) -> Vec<u8> {
    bytes[4..6].copy_from_slice(&version.to_le_bytes());
    bytes
}

#[test]
fn another_protocol_version_is_refused_naming_both_versions() {
    let worker = Worker::start("version", &[]);
    let client = worker.client("learner");
    let (ns, id) = (worker.namespace.as_str(), worker.id.as_str());
    let close = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../proto/golden/control_request_close.bin"),
    )
    .expect("golden close request");
    let theirs = PROTOCOL_VERSION + 1;
    let reply: ControlReply = decode(&query(
        &client,
        &keyexpr::worker_control(ns, id),
        with_version(close, theirs),
    ))
    .expect("reply");
    let ControlReply::Error(err) = reply else {
        panic!("expected an error reply, got {reply:?}")
    };
    assert_eq!(err.code, ErrorCode::VersionMismatch);
    let (v_ours, v_theirs) = (format!("v{PROTOCOL_VERSION}"), format!("v{theirs}"));
    assert!(
        err.message.contains(&v_ours) && err.message.contains(&v_theirs),
        "{}",
        err.message
    );
    let session = client
        .open(id, OpenParams::new("pattern_base", 0..1))
        .expect("open");
    let errors = client
        .session()
        .declare_subscriber(keyexpr::step_errors(ns, id, "learner", session.session_id()))
        .wait()
        .expect("subscribe to step errors");
    let step = encode(&StepRequest {
        session_id: session.session_id(),
        seq: 1,
        capability: session.capability(),
        actions: vec![0.0; 4],
    });
    put(
        &client,
        &keyexpr::step_actions(ns, id, "learner", session.session_id()),
        with_version(step, theirs),
    );
    let sample = errors
        .recv_timeout(Duration::from_secs(5))
        .expect("channel")
        .expect("a step error");
    let error: StepError = decode(&sample.payload().to_bytes()).expect("a StepError");
    assert_eq!(error.code, ErrorCode::VersionMismatch);
    assert!(
        error.message.contains(&v_ours) && error.message.contains(&v_theirs),
        "{}",
        error.message
    );
    session.close().expect("close");
}
