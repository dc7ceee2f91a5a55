//! One deterministic instance of every message; `proto/golden/README.md` lists the same values
//! for the Python tests of the codec extension. Floats are exact binary fractions so every language rebuilds them
//! bit for bit.

use lookout_proto::*;
use serde::{Deserialize, Serialize};

/// Whether some bytes decode to exactly a sample's message.
type DecodesTo = Box<dyn Fn(&[u8]) -> bool>;

/// A sample: its golden file name, kind, bytes and a check that bytes decode back to it.
pub struct Sample {
    /// File stem under `proto/golden/`.
    pub name: &'static str,
    /// The kind in its header.
    pub kind: MessageKind,
    /// `encode(&message)`.
    pub bytes: Vec<u8>,
    /// Whether the given bytes decode to exactly this sample's message.
    pub decodes_to_itself: DecodesTo,
}

fn sample<M: Message + PartialEq + 'static>(name: &'static str, message: M) -> Sample {
    Sample {
        name,
        kind: M::KIND,
        bytes: encode(&message),
        decodes_to_itself: Box::new(move |bytes| decode::<M>(bytes).as_ref() == Ok(&message)),
    }
}

/// A message of another crate on the kind kept for a deployment node's input, as
/// `lookout-deploy`'s node input is: the `Message` trait lets it use this codec. Its golden
/// file, like `lookout-deploy`'s, is its own crate's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeInput {
    /// When it was measured, seconds.
    pub stamp_s: f64,
    /// What was measured.
    pub values: Vec<f64>,
}

impl Message for NodeInput {
    const KIND: MessageKind = MessageKind::NodeInput;
}

/// The same on the kind kept for a deployment node's output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NodeOutput {
    /// When it was computed, seconds.
    pub stamp_s: f64,
    /// The goal.
    pub goal: [f64; 2],
}

impl Message for NodeOutput {
    const KIND: MessageKind = MessageKind::NodeOutput;
}

/// Decodes `bytes` as the message of `kind` and encodes the result again.
pub fn reencode_as(kind: MessageKind, bytes: &[u8]) -> Result<Vec<u8>, DecodeError> {
    fn re<M: Message>(bytes: &[u8]) -> Result<Vec<u8>, DecodeError> {
        decode::<M>(bytes).map(|message| encode(&message))
    }
    match kind {
        MessageKind::WorkerInfo => re::<WorkerInfo>(bytes),
        MessageKind::ControlRequest => re::<ControlRequest>(bytes),
        MessageKind::ControlReply => re::<ControlReply>(bytes),
        MessageKind::StepRequest => re::<StepRequest>(bytes),
        MessageKind::StepReply => re::<StepReply>(bytes),
        MessageKind::StepError => re::<StepError>(bytes),
        MessageKind::Goodbye => re::<Goodbye>(bytes),
        MessageKind::NodeInput => re::<NodeInput>(bytes),
        MessageKind::NodeOutput => re::<NodeOutput>(bytes),
        MessageKind::LearnerInfo => re::<LearnerInfo>(bytes),
    }
}

const SESSION: u64 = 42;
/// The capability of every sample: the bytes 0xA0, 0xA1, ... 0xAF.
const CAPABILITY: Capability = Capability([
    0xA0, 0xA1, 0xA2, 0xA3, 0xA4, 0xA5, 0xA6, 0xA7, 0xA8, 0xA9, 0xAA, 0xAB, 0xAC, 0xAD, 0xAE, 0xAF,
]);
const LEARNER: &str = "learner-1";

/// The learner's side of the samples' key exchange: the secret of 32 bytes 0x11.
fn learner_handshake() -> Handshake {
    Handshake::from_secret([0x11; 32])
}

/// The worker's side: the secret of 32 bytes 0x22.
fn worker_handshake() -> Handshake {
    Handshake::from_secret([0x22; 32])
}

/// The samples' session key as (the learner's, the worker's).
fn session_keys() -> (SessionKey, SessionKey) {
    let (learner, worker) = (learner_handshake(), worker_handshake());
    let (learner_share, worker_share) = (learner.share(), worker.share());
    (
        learner.learner_key(&worker_share).expect("a valid share"),
        worker.worker_key(&learner_share).expect("a valid share"),
    )
}

/// A sample sealed with `seal`'s key and `seq`; it decodes to itself once `open` opened it.
fn sealed_sample<M: Message + PartialEq + 'static>(
    name: &'static str,
    message: M,
    (seal, open): (SessionKey, SessionKey),
    seq: u64,
) -> Sample {
    Sample {
        name,
        kind: M::KIND,
        bytes: seal.sealed(&encode(&message), seq),
        decodes_to_itself: Box::new(move |bytes| {
            open.open(bytes)
                .is_ok_and(|(inner, got)| got == seq && decode::<M>(inner).as_ref() == Ok(&message))
        }),
    }
}

/// Every golden file's sample: [`all`] and [`sealed`].
pub fn golden() -> Vec<Sample> {
    all().into_iter().chain(sealed()).collect()
}

/// The sealed samples: the step request of [`all`] as the learner seals it (seq 7), the step
/// reply as the worker does, and a close request with its reply (control seq 3).
pub fn sealed() -> Vec<Sample> {
    let by_learner = || session_keys();
    let by_worker = || {
        let (learner, worker) = session_keys();
        (worker, learner)
    };
    let pick = |name: &str| {
        all()
            .into_iter()
            .find(|s| s.name == name)
            .expect("a sample of that name")
            .bytes
    };
    vec![
        sealed_sample(
            "sealed_step_request",
            decode::<StepRequest>(&pick("step_request")).expect("the sample decodes"),
            by_learner(),
            7,
        ),
        sealed_sample(
            "sealed_step_reply",
            decode::<StepReply>(&pick("step_reply")).expect("the sample decodes"),
            by_worker(),
            7,
        ),
        sealed_sample(
            "sealed_control_request_close",
            decode::<ControlRequest>(&pick("control_request_close")).expect("the sample decodes"),
            by_learner(),
            3,
        ),
        sealed_sample("sealed_control_reply_closed", ControlReply::Closed, by_worker(), 3),
    ]
}

/// `count` floats `start, start + step, ...`.
fn ramp(count: usize, start: f32, step: f32) -> Vec<f32> {
    (0..count).map(|i| start + step * i as f32).collect()
}

/// `count` bytes `start, start + 1, ...` (wrapping).
fn bytes_from(count: usize, start: u8) -> Vec<u8> {
    (0..count).map(|i| start.wrapping_add(i as u8)).collect()
}

/// Two metrics, one of each direction.
fn metrics() -> Vec<MetricSpec> {
    vec![
        MetricSpec {
            name: "upright_fraction".into(),
            label: "upright".into(),
            unit: "1".into(),
            better: Better::Higher,
            headline: true,
        },
        MetricSpec {
            name: "mean_offset_m".into(),
            label: "offset".into(),
            unit: "m".into(),
            better: Better::Lower,
            headline: false,
        },
    ]
}

fn spec() -> EnvSpec {
    EnvSpec {
        preset: "balance".into(),
        profile: "default".into(),
        spaces: Spaces {
            obs_dim: 4,
            obs_parts: vec![
                ObsPart {
                    name: "cart".into(),
                    dims: 2,
                },
                ObsPart {
                    name: "pole".into(),
                    dims: 2,
                },
            ],
            map_shape: Some([2, 3, 4]),
            action_dim: 2,
            action_low: -1.0,
            action_high: 1.0,
        },
        episode_steps: 500,
        dt_s: 0.0625,
        metrics: metrics(),
        config_toml: "preset = \"balance\"\n".into(),
    }
}

/// Every sample, in golden-file order.
pub fn all() -> Vec<Sample> {
    vec![
        sample(
            "worker_info",
            WorkerInfo {
                worker_id: "w-0".into(),
                version: "0.1.0".into(),
                protocol_version: 1,
                host: "host-a".into(),
                cores: 2,
                capacity: 64,
                free_slots: 61,
                presets: vec!["pattern_base".into(), "fast".into()],
                profiles: vec!["thesis".into(), "game".into()],
                default_profile: "game".into(),
                scripted_policies: vec!["entropy".into()],
                evaluation_overrides: "[metrics]\ncoverage_cells_per_m = 4\n".into(),
                sessions: 1,
                env_steps_total: 123_456_789,
                env_steps_per_s: 500_000.5,
                dropped_messages: 3,
                forged_messages: 2,
                refused_requests: 5,
                uptime_s: 12.25,
            },
        ),
        sample(
            "control_request_open",
            ControlRequest::Open(OpenRequest {
                learner_id: LEARNER.into(),
                session_id: SESSION,
                preset: "pattern_base".into(),
                config_overrides: "[reward]\nscale = 2.0\n".into(),
                profile: "default".into(),
                run_seed: 1234,
                env_indices: vec![0, 1, 2],
                first_episodes: vec![0, 5, 7],
                learner_share: learner_handshake().share(),
            }),
        ),
        sample(
            "control_request_reset",
            ControlRequest::Reset(ResetRequest {
                learner_id: LEARNER.into(),
                session_id: SESSION,
                capability: CAPABILITY,
                reseed: Some(99),
                options_json: "{}".into(),
            }),
        ),
        sample(
            "control_request_close",
            ControlRequest::Close(CloseRequest {
                learner_id: LEARNER.into(),
                session_id: SESSION,
                capability: CAPABILITY,
            }),
        ),
        sample(
            "control_request_get_attr",
            ControlRequest::GetAttr(GetAttrRequest {
                learner_id: LEARNER.into(),
                session_id: SESSION,
                capability: CAPABILITY,
                name: "render_mode".into(),
                slots: vec![0, 2],
            }),
        ),
        sample(
            "control_request_set_attr",
            ControlRequest::SetAttr(SetAttrRequest {
                learner_id: LEARNER.into(),
                session_id: SESSION,
                capability: CAPABILITY,
                name: "difficulty".into(),
                value_json: "0.5".into(),
                slots: vec![],
            }),
        ),
        sample(
            "control_request_render",
            ControlRequest::Render(RenderRequest {
                learner_id: LEARNER.into(),
                session_id: SESSION,
                capability: CAPABILITY,
                slots: vec![1],
                px_per_m: 20,
            }),
        ),
        sample(
            "control_request_evaluate",
            ControlRequest::Evaluate(EvaluateRequest {
                learner_id: LEARNER.into(),
                session_id: SESSION,
                preset: "position_base".into(),
                config_overrides: "metrics.coverage_cells_per_m = 1\n".into(),
                profile: "default".into(),
                run_seed: 3,
                games: vec![0, 5],
                policy: "entropy".into(),
            }),
        ),
        sample(
            "control_reply_opened",
            ControlReply::Opened(OpenReply {
                session_id: SESSION,
                capability: CAPABILITY,
                worker_share: worker_handshake().share(),
                spec: spec(),
            }),
        ),
        sample(
            "control_reply_reset",
            ControlReply::Reset(ObservationBatch {
                session_id: SESSION,
                num_envs: 3,
                obs: ramp(12, 0.0, 0.25),
                maps: bytes_from(72, 0),
            }),
        ),
        sample("control_reply_closed", ControlReply::Closed),
        sample(
            "control_reply_attr",
            ControlReply::Attr(AttrReply {
                values_json: vec!["null".into(), "\"rgb_array\"".into()],
            }),
        ),
        sample("control_reply_attr_set", ControlReply::AttrSet),
        sample(
            "control_reply_rendered",
            ControlReply::Rendered(RenderReply {
                width_px: 4,
                height_px: 2,
                frames: (0..24u8).map(|i| i * 10).collect(),
            }),
        ),
        sample(
            "control_reply_error",
            ControlReply::Error(ErrorReply {
                code: ErrorCode::CapacityExhausted,
                message: "worker w-0 has 0 free slots, 3 requested".into(),
            }),
        ),
        sample(
            "control_reply_evaluated",
            ControlReply::Evaluated(EvaluateReply {
                preset: "balance".into(),
                profile: "default".into(),
                coverage_cells_per_m: 4,
                coverage_rows: 1,
                coverage_cols: 2,
                metrics: metrics(),
                games: vec![GameResult {
                    game: 5,
                    episode_return: 12.5,
                    length: 400,
                    metrics: vec![0.75, 0.125],
                    field_coverage: 0.0625,
                    coverage_counts: vec![7, 0],
                }],
            }),
        ),
        sample(
            "step_request",
            StepRequest {
                session_id: SESSION,
                capability: CAPABILITY,
                seq: 7,
                actions: ramp(6, -0.5, 0.25),
            },
        ),
        sample(
            "step_reply",
            StepReply {
                session_id: SESSION,
                seq: 7,
                num_envs: 3,
                step_time_us: 250,
                rewards: vec![1.0, -0.5, 0.25],
                terminated: vec![0, 1, 0],
                truncated: vec![0, 0, 0],
                episodes: vec![EpisodeEnd {
                    slot: 1,
                    length: 17,
                    episode_return: 3.5,
                    worker_lost: false,
                }],
                episode_metrics: vec![0.875, 0.4375],
                terminal_obs: ramp(4, 10.0, 0.5),
                terminal_maps: bytes_from(24, 200),
                obs: ramp(12, -1.0, 0.25),
                maps: bytes_from(72, 0),
            },
        ),
        sample(
            "step_error",
            StepError {
                session_id: SESSION,
                seq: 8,
                code: ErrorCode::BadRequest,
                message: "expected 6 actions (3 envs x 2), got 5".into(),
            },
        ),
        sample(
            "goodbye",
            Goodbye {
                worker_id: "w-0".into(),
                reason: "SIGTERM".into(),
            },
        ),
        sample(
            "learner_info",
            LearnerInfo {
                learner_id: LEARNER.into(),
                version: "0.1.0".into(),
                protocol_version: 1,
                host: "gpu-box".into(),
                pid: 4242,
                preset: "pattern_base".into(),
                num_envs: 12,
                sessions: vec![
                    LearnerSession {
                        worker_id: "w-0".into(),
                        session_id: SESSION,
                        envs: 8,
                    },
                    LearnerSession {
                        worker_id: "w-1".into(),
                        session_id: 43,
                        envs: 4,
                    },
                ],
                env_steps_total: 987_654,
                env_steps_per_s: 2048.75,
                dropped_messages: 2,
                lost_workers: 1,
                moved_envs: 3,
                uptime_s: 60.5,
            },
        ),
    ]
}
