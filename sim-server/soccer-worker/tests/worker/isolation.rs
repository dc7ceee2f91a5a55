//! What one learner or namespace does never reaches another.

use std::time::Duration;

use lookout_proto::{Capability, ControlReply, ControlRequest, ErrorCode, ResetRequest};
use lookout_client::{ClientError, OpenParams};

use crate::helpers::{actions, bits, Worker};

#[test]
fn two_learners_on_one_worker_are_isolated() {
    let worker = Worker::start("learners", &[]);
    let (a, b) = (worker.client("learner-a"), worker.client("learner-b"));
    // Both clients number their sessions from 1: the worker tells them apart by learner id.
    let mut sa = a
        .open(&worker.id, OpenParams::new("pattern_base", 0..2))
        .expect("open a");
    let mut sb = b
        .open(&worker.id, OpenParams::new("pattern_base", 0..2))
        .expect("open b");
    assert_eq!(sa.session_id(), sb.session_id());
    let alone = worker.client("learner-c");
    let mut sc = alone
        .open(&worker.id, OpenParams::new("pattern_base", 0..2))
        .expect("open c");
    for s in [&mut sa, &mut sb, &mut sc] {
        s.reset(None).expect("reset");
    }
    for t in 0..10 {
        sa.step(&actions(t + 100, 8)).expect("a steps with other actions");
        let rb = sb.step(&actions(t, 8)).expect("b steps");
        let rc = sc.step(&actions(t, 8)).expect("c steps");
        assert_eq!(bits(&rb.obs), bits(&rc.obs), "b is unaffected by a, step {t}");
    }
    sa.close().expect("a closes its own session 1");
    sb.step(&actions(10, 8)).expect("b's session 1 is still open");
    let steal = ControlRequest::Reset(ResetRequest {
        learner_id: "learner-a".into(),
        session_id: 2,
        capability: Capability([0; 16]),
        reseed: None,
        options_json: String::new(),
    });
    let second = b
        .open(&worker.id, OpenParams::new("pattern_base", 0..1))
        .expect("b opens 2");
    assert_eq!(second.session_id(), 2);
    match a.control(&worker.id, &steal).expect("a reply") {
        ControlReply::Error(err) => assert_eq!(err.code, ErrorCode::UnknownSession, "{}", err.message),
        other => panic!("a reset b's session: {other:?}"),
    }
}

#[test]
fn namespaces_isolate() {
    let worker = Worker::start("ns", &[]);
    let stranger = worker.client_in("another-namespace", "learner");
    assert!(stranger.worker_ids().expect("liveliness query").is_empty());
    let found = stranger.wait_for_workers(1, Duration::from_millis(500));
    assert!(
        matches!(found, Err(ClientError::NotEnoughWorkers { found: 0, .. })),
        "{found:?}"
    );
    let direct = stranger.info(&worker.id).unwrap_err();
    assert!(
        matches!(direct, ClientError::NoReply { .. } | ClientError::Timeout { .. }),
        "{direct}"
    );
    let member = worker.client("learner");
    assert_eq!(
        member.worker_ids().expect("liveliness query"),
        [worker.id.as_str()]
    );
}
