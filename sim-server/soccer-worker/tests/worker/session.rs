//! Sessions over the wire: open, reset, step, attributes, render, close, and the refusals.

use std::sync::Arc;

use lookout_client::{ClientError, OpenParams};
use lookout_proto::ErrorCode;
use lookout_sim::VecEnv;
use lookout_sim::{ConfigFile, ConfigFormat, Profile};

use crate::helpers::{actions, bits, Worker};

const OVERRIDES: &str = "episode_steps = 20\n";

fn local_envs(preset: &str, seed: u64, indices: &[u64]) -> VecEnv {
    let cfg = ConfigFile::parse(OVERRIDES, ConfigFormat::Toml, "test")
        .and_then(|file| file.resolve(Some(preset), Some(Profile::Thesis)))
        .expect("a valid configuration");
    VecEnv::new(Arc::new(cfg), seed, indices).expect("local envs")
}

#[test]
fn open_step_close_over_the_wire() {
    let worker = Worker::start("basic", &["--capacity", "16"]);
    let client = worker.client("learner");
    let mut session = client
        .open(&worker.id, OpenParams::new("pattern_base", 0..4))
        .expect("open");
    assert_eq!(client.info(&worker.id).expect("info").free_slots, 12);
    let spec = session.spec().clone();
    let spaces = &spec.spaces;
    assert_eq!(
        (spaces.obs_dim, spaces.action_dim, spaces.map_shape),
        (18, 4, None)
    );
    assert_eq!(spaces.obs_parts.iter().map(|p| p.dims).sum::<u32>(), 18);
    let first = session.reset(None).expect("reset");
    assert_eq!(first.obs.len(), 4 * 18);
    for t in 1..=5 {
        let reply = session.step(&actions(t, 16)).expect("step");
        assert_eq!((reply.seq, reply.num_envs, reply.obs.len()), (t as u64, 4, 72));
    }
    session.close().expect("close");
    let info = client.info(&worker.id).expect("info");
    assert_eq!(
        (info.free_slots, info.sessions, info.env_steps_total),
        (16, 0, 20)
    );
    assert!(info.presets.iter().any(|p| p == "pattern_base_maps"));
}

#[test]
fn auto_reset_and_terminal_observations_cross_the_wire_intact() {
    let worker = Worker::start("autoreset", &[]);
    let client = worker.client("learner");
    let mut params = OpenParams::new("pattern_base_maps", [3, 7]);
    params.config_overrides = OVERRIDES.into();
    params.run_seed = 11;
    let mut remote = client.open(&worker.id, params).expect("open");
    let mut local = local_envs("pattern_base_maps", 11, &[3, 7]);
    let first = remote.reset(None).expect("reset");
    assert_eq!(bits(&first.obs), bits(local.obs()));
    assert_eq!(first.maps, local.maps());
    let mut ended = 0;
    for t in 0..45 {
        let acts = actions(t, 8);
        let reply = remote.step(&acts).expect("step");
        local.step(&acts).expect("local step");
        assert_eq!(bits(&reply.rewards), bits(local.rewards()), "step {t}");
        assert_eq!(bits(&reply.obs), bits(local.obs()), "step {t}");
        assert_eq!(reply.maps, local.maps(), "step {t}");
        let flags = |v: &[bool]| v.iter().map(|&b| u8::from(b)).collect::<Vec<_>>();
        assert_eq!(reply.truncated, flags(local.truncated()));
        assert_eq!(reply.terminated, flags(local.terminated()));
        assert_eq!(bits(&reply.terminal_obs), bits(local.terminal_obs()));
        assert_eq!(reply.terminal_maps, local.terminal_maps());
        assert_eq!(reply.episodes.len(), local.finished().len());
        for (end, finished) in reply.episodes.iter().zip(local.finished()) {
            assert_eq!(end.slot as usize, finished.slot);
            assert_eq!(end.length, finished.summary.length);
            assert_eq!(
                end.episode_return.to_bits(),
                finished.summary.episode_return.to_bits()
            );
            assert!(!end.worker_lost);
        }
        ended += reply.episodes.len();
    }
    assert_eq!(ended, 4, "two envs, episodes end at steps 20 and 40");
    assert_eq!(remote.get_attr("episode_index", &[]).expect("attr"), ["2", "2"]);
    remote.close().expect("close");
}

#[test]
fn attributes_and_frames_over_the_wire() {
    let worker = Worker::start("attrs", &[]);
    let client = worker.client("learner");
    let session = client
        .open(&worker.id, OpenParams::new("position_base", 0..3))
        .expect("open");
    assert_eq!(
        session.get_attr("preset", &[0]).expect("get"),
        ["\"position_base\""]
    );
    session.set_attr("difficulty", "0.5", &[2]).expect("set");
    assert_eq!(session.get_attr("difficulty", &[2]).expect("get"), ["0.5"]);
    let refused = session.set_attr("config", "1", &[]).unwrap_err();
    assert!(
        matches!(&refused, ClientError::Refused { code: ErrorCode::UnknownAttribute, message, .. }
            if message.contains("read-only")),
        "{refused}"
    );
    let missing = session.get_attr("difficulty", &[0]).unwrap_err();
    assert!(
        missing
            .to_string()
            .contains("slot 0 has no attribute `difficulty`"),
        "{missing}"
    );
    let frames = session.render(&[1, 0], 10).expect("render");
    assert_eq!(
        frames.frames.len(),
        2 * frames.width_px as usize * frames.height_px as usize * 3
    );
    session.close().expect("close");
}

#[test]
fn refusals_name_the_problem() {
    let worker = Worker::start("refusals", &["--capacity", "8"]);
    let client = worker.client("learner");
    let mut held = client
        .open(&worker.id, OpenParams::new("pattern_base", 0..6))
        .expect("open 6 of 8");
    let refusal = |params: OpenParams| match client.open(&worker.id, params) {
        Err(ClientError::Refused { code, message, .. }) => (code, message),
        Err(other) => panic!("expected a refusal, got {other}"),
        Ok(_) => panic!("expected a refusal, the open succeeded"),
    };
    let (code, message) = refusal(OpenParams::new("pattern_base", 0..4));
    assert_eq!(code, ErrorCode::CapacityExhausted);
    assert!(message.contains("2 free slots, 4 requested"), "{message}");
    let (code, message) = refusal(OpenParams::new("pattern_nope", 0..1));
    assert_eq!(code, ErrorCode::UnknownPreset);
    assert!(
        message.contains("pattern_nope") && message.contains("pattern_base"),
        "{message}"
    );
    let mut typo = OpenParams::new("pattern_base", 0..1);
    typo.config_overrides = "[reward]\nball_visble = 2.0\n".into();
    let (code, message) = refusal(typo);
    assert_eq!(code, ErrorCode::InvalidConfig);
    assert!(message.contains("reward.ball_visble"), "{message}");
    let short = held.step(&[0.0; 5]).unwrap_err();
    assert!(
        matches!(&short, ClientError::Refused { code: ErrorCode::BadRequest, message, .. }
            if message == "expected 24 actions (6 envs x 4), got 5"),
        "{short}"
    );
    held.step(&[0.0; 24]).expect("a good step after a bad one");
    held.close().expect("close");
}
