//! The worker's request handling, independent of Zenoh: control requests in, replies out;
//! learner liveliness in, sessions freed; step payloads in, step replies (or errors) out
//! through a [`Transport`] (the data plane is in `steps`). `zenoh_io` implements the
//! transport and feeds this from its callbacks.

use std::sync::Arc;
use std::time::{Duration, Instant};

use lookout_env_api::{EnvServer, StepThreads};
use rayon::ThreadPool;
use lookout_proto::{
    decode, AttrReply, ControlReply, ControlRequest, EvaluateRequest, OpenReply, OpenRequest, WorkerInfo,
    MAX_EVALUATE_GAMES, PROTOCOL_VERSION,
};
use tracing::{info, warn};

use crate::error::RequestError;
use crate::evaluations::Evaluations;
use crate::session::Session;
use crate::settings::Settings;
use crate::stats::{RateLimit, Stats};
use crate::table::{lock, SessionTable};

/// At most one log line per this interval about refused requests of each plane.
const LOG_INTERVAL: Duration = Duration::from_secs(1);

/// How the service sends messages; implemented over Zenoh by `zenoh_io`.
pub(crate) trait Transport: Send + Sync + 'static {
    /// The handle the step replies of one session go out on.
    type Outbox: Send + Sync + 'static;

    /// Declares the outbox of session (`learner_id`, `session_id`).
    fn outbox(&self, learner_id: &str, session_id: u64) -> Result<Self::Outbox, String>;

    /// Publishes an encoded `StepReply`.
    fn publish_reply(&self, outbox: &Self::Outbox, bytes: &[u8]);

    /// Publishes an encoded `StepError` on the errors key of (`learner_id`, `session_id`).
    fn publish_error(&self, learner_id: &str, session_id: u64, bytes: &[u8]);
}

/// Everything a worker's callbacks and tasks share.
pub(crate) struct Service<T: Transport> {
    pub(crate) settings: Settings,
    pub(crate) transport: T,
    pub(crate) table: SessionTable<T::Outbox>,
    pub(crate) stats: Stats,
    server: Arc<dyn EnvServer>,
    threads: StepThreads,
    /// Where scripted-policy evaluations run: their own threads, at a lower priority than
    /// stepping, so an evaluation never slows a learner's steps much.
    eval_pool: Arc<ThreadPool>,
    evaluations: Evaluations,
    host: String,
    pub(super) drop_log: RateLimit,
    refusal_log: RateLimit,
}

impl<T: Transport> Service<T> {
    /// A service of `server`'s envs with no sessions, stepping on `threads` and evaluating on
    /// `eval_pool`.
    pub(crate) fn new(
        settings: Settings,
        transport: T,
        server: Arc<dyn EnvServer>,
        threads: StepThreads,
        eval_pool: Arc<ThreadPool>,
    ) -> Self {
        Service {
            table: SessionTable::new(&settings.worker_id, settings.capacity, settings.max_slots_per_learner),
            eval_pool,
            evaluations: Evaluations::default(),
            host: crate::settings::host_name(),
            stats: Stats::new(),
            drop_log: RateLimit::new(LOG_INTERVAL),
            refusal_log: RateLimit::new(LOG_INTERVAL),
            settings,
            transport,
            server,
            threads,
        }
    }

    /// What the served environment is called (for the logs).
    pub(crate) fn env_name(&self) -> String {
        self.server.name()
    }

    /// What the info queryable replies.
    pub(crate) fn info(&self) -> WorkerInfo {
        let (free_slots, sessions) = self.table.usage();
        WorkerInfo {
            worker_id: self.settings.worker_id.clone(),
            version: env!("CARGO_PKG_VERSION").to_owned(),
            protocol_version: PROTOCOL_VERSION,
            host: self.host.clone(),
            cores: u32::try_from(self.settings.threads).unwrap_or(u32::MAX),
            capacity: self.table.capacity(),
            free_slots,
            presets: self.server.presets(),
            profiles: self.server.profiles(),
            default_profile: self.server.default_profile(),
            scripted_policies: self.server.scripted_policies(),
            evaluation_overrides: self.server.evaluation_overrides(),
            sessions,
            env_steps_total: self.stats.env_steps(),
            env_steps_per_s: self.stats.env_steps_per_s(),
            dropped_messages: self.stats.dropped(),
            forged_messages: self.stats.forged(),
            refused_requests: self.stats.refused(),
            uptime_s: self.stats.uptime_s(),
        }
    }

    /// Answers one control request payload; a failure is an error reply, never silence.
    pub(crate) fn control(&self, payload: &[u8]) -> ControlReply {
        self.try_control(payload).unwrap_or_else(|err| self.refuse(&err))
    }

    /// The error reply of a refused request, counted and logged (rate-limited, clipped).
    pub(crate) fn refuse(&self, err: &RequestError) -> ControlReply {
        self.stats.add_refused();
        let reply = err.to_reply();
        if let Some(held_back) = self.refusal_log.permit() {
            warn!(code = %err.code(), cause = %reply.message, held_back, "control request refused");
        }
        ControlReply::Error(reply)
    }

    /// The reply to a control request that arrived while `in_flight` others were being
    /// answered: `Busy` (the learner retries).
    pub(crate) fn busy(&self, in_flight: usize) -> ControlReply {
        self.refuse(&RequestError::Busy {
            worker_id: self.settings.worker_id.clone(),
            in_flight,
        })
    }

    fn try_control(&self, payload: &[u8]) -> Result<ControlReply, RequestError> {
        let request: ControlRequest = decode(payload)?;
        lookout_proto::validate_segment(request.learner_id()).map_err(RequestError::LearnerId)?;
        crate::limits::check_request(&request)?;
        let (learner_id, session_id) = (request.learner_id(), request.session_id());
        let on_session = |f: &dyn Fn(&mut Session) -> Result<ControlReply, RequestError>| {
            let capability = request.capability().expect("a request on a session carries its capability");
            let entry = self.table.find(learner_id, session_id, capability)?;
            let mut session = lock(&entry.session);
            f(&mut session)
        };
        match &request {
            ControlRequest::Open(r) => self.open(r),
            ControlRequest::Close(r) => {
                self.table.close(learner_id, session_id, &r.capability)?;
                info!(learner = %learner_id, session = session_id, "session closed");
                Ok(ControlReply::Closed)
            }
            ControlRequest::Reset(r) => {
                on_session(&|s| Ok(ControlReply::Reset(s.reset(r.reseed, &r.options_json)?)))
            }
            ControlRequest::GetAttr(r) => on_session(&|s| {
                let values_json = s.get_attr(&r.name, &r.slots)?;
                Ok(ControlReply::Attr(AttrReply { values_json }))
            }),
            ControlRequest::SetAttr(r) => on_session(&|s| {
                s.set_attr(&r.name, &r.value_json, &r.slots)?;
                Ok(ControlReply::AttrSet)
            }),
            ControlRequest::Render(r) => {
                on_session(&|s| Ok(ControlReply::Rendered(s.render(&r.slots, r.px_per_m)?)))
            }
            ControlRequest::Evaluate(r) => self.evaluate(r),
        }
    }

    /// Plays the requested games with a scripted policy on the stepping pool.
    fn evaluate(&self, request: &EvaluateRequest) -> Result<ControlReply, RequestError> {
        let games = request.games.len();
        if !(1..=MAX_EVALUATE_GAMES).contains(&games) {
            return Err(RequestError::GameCount {
                games,
                max: MAX_EVALUATE_GAMES,
            });
        }
        let started = Instant::now();
        let cancel = self.evaluations.start(&request.learner_id);
        let reply = self.server.evaluate(request, &self.eval_pool, &cancel.flag);
        drop(cancel);
        let reply = reply?;
        info!(
            learner = %request.learner_id,
            request = request.session_id,
            policy = %request.policy,
            games,
            preset = %request.preset,
            wall_s = started.elapsed().as_secs_f64(),
            "scripted games played"
        );
        Ok(ControlReply::Evaluated(reply))
    }

    fn open(&self, request: &OpenRequest) -> Result<ControlReply, RequestError> {
        let envs = request.env_indices.len();
        let reservation = self
            .table
            .reserve(&request.learner_id, request.session_id, envs)?;
        let session = Session::new(request, self.server.as_ref(), &self.threads)?;
        let outbox = self
            .transport
            .outbox(&request.learner_id, request.session_id)
            .map_err(RequestError::Transport)?;
        let (spec, capability) = (session.spec().clone(), *session.capability());
        reservation.commit(session, outbox);
        info!(
            learner = %request.learner_id,
            session = request.session_id,
            envs,
            preset = %request.preset,
            "session opened"
        );
        Ok(ControlReply::Opened(OpenReply {
            session_id: request.session_id,
            capability,
            spec,
        }))
    }

    /// A learner's liveliness token appeared.
    pub(crate) fn learner_alive(&self, learner_id: &str) {
        self.table.learner_alive(learner_id);
    }

    /// A learner's liveliness token disappeared: its sessions go unless it returns within
    /// [`Settings::learner_return_grace`].
    pub(crate) fn learner_gone(&self, learner_id: &str) {
        let cancelled = self.evaluations.cancel(learner_id);
        if cancelled > 0 {
            info!(learner = %learner_id, evaluations = cancelled, "learner token gone, its evaluations cancelled");
        }
        let held = self.table.learner_gone(learner_id);
        if held > 0 {
            let grace_s = self.settings.learner_return_grace.as_secs_f64();
            info!(learner = %learner_id, sessions = held, grace_s, "learner token gone, its sessions are freed unless it returns");
        }
    }

    /// Frees the sessions of learners whose token stayed away for the return grace, and of
    /// learners that never showed a token within the no-token grace.
    pub(crate) fn reap_learners(&self) {
        for (learner, sessions) in self.table.reap_gone(self.settings.learner_return_grace) {
            info!(%learner, sessions, "learner gone, its sessions freed");
        }
        for (learner, sessions) in self.table.reap_tokenless(self.settings.learner_grace) {
            warn!(%learner, sessions, "learner never declared a liveliness token, its sessions freed");
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use std::sync::Mutex;

    use lookout_proto::{encode, keyexpr, Capability, CloseRequest, ErrorCode, PROTOCOL_VERSION};

    use super::*;
    use crate::session::tests::{open_request, threads};
    use crate::test_env::{TestServer, PRESET};

    /// Records what the service publishes: (key or outbox id, bytes).
    #[derive(Default)]
    pub(crate) struct Recorder {
        pub(crate) sent: Mutex<Vec<(String, Vec<u8>)>>,
    }

    impl Transport for Recorder {
        type Outbox = String;

        fn outbox(&self, learner_id: &str, session_id: u64) -> Result<String, String> {
            Ok(keyexpr::step_results("ns", "w", learner_id, session_id))
        }

        fn publish_reply(&self, outbox: &String, bytes: &[u8]) {
            lock(&self.sent).push((outbox.clone(), bytes.to_vec()));
        }

        fn publish_error(&self, learner_id: &str, session_id: u64, bytes: &[u8]) {
            let key = keyexpr::step_errors("ns", "w", learner_id, session_id);
            lock(&self.sent).push((key, bytes.to_vec()));
        }
    }

    pub(crate) fn service(capacity: u32) -> Service<Recorder> {
        let mut settings = Settings::new("ns", "w").unwrap();
        settings.capacity = capacity;
        settings.learner_grace = Duration::ZERO;
        settings.learner_return_grace = Duration::ZERO;
        let server = Arc::new(TestServer);
        let t = threads();
        let eval_pool = Arc::clone(&t.pool);
        Service::new(settings, Recorder::default(), server, t, eval_pool)
    }

    pub(crate) fn control(s: &Service<Recorder>, request: ControlRequest) -> ControlReply {
        s.control(&encode(&request))
    }

    fn error_code(reply: ControlReply) -> ErrorCode {
        match reply {
            ControlReply::Error(err) => err.code,
            other => panic!("expected an error, got {other:?}"),
        }
    }

    /// The capability an `Opened` reply returned.
    pub(crate) fn capability(reply: &ControlReply) -> Capability {
        match reply {
            ControlReply::Opened(opened) => opened.capability,
            other => panic!("expected Opened, got {other:?}"),
        }
    }

    pub(crate) fn open(s: &Service<Recorder>, learner: &str, session_id: u64, envs: u32) -> ControlReply {
        let mut request = open_request(session_id, envs, "");
        request.learner_id = learner.into();
        control(s, ControlRequest::Open(request))
    }

    #[test]
    fn slots_are_counted_and_refused_clearly() {
        let s = service(8);
        let capability = capability(&open(&s, "a", 1, 6));
        assert_eq!(
            error_code(open(&s, "a", 1, 1)),
            ErrorCode::BadRequest,
            "duplicate"
        );
        let ControlReply::Error(full) = open(&s, "b", 1, 4) else {
            panic!()
        };
        assert_eq!(full.code, ErrorCode::CapacityExhausted);
        assert!(
            full.message.contains("2 free slots, 4 requested"),
            "{}",
            full.message
        );
        assert_eq!((s.info().free_slots, s.info().sessions), (2, 1));
        let close = |learner: &str, capability: Capability| {
            control(
                &s,
                ControlRequest::Close(CloseRequest {
                    learner_id: learner.into(),
                    session_id: 1,
                    capability,
                }),
            )
        };
        assert_eq!(
            error_code(close("b", capability)),
            ErrorCode::UnknownSession,
            "not b's session"
        );
        let ControlReply::Error(forged) = close("a", Capability([0; 16])) else {
            panic!("a close without the capability was accepted")
        };
        assert!(forged.message.contains("not named by this capability"), "{}", forged.message);
        assert_eq!(close("a", capability), ControlReply::Closed);
        assert_eq!(s.info().free_slots, 8);
    }

    #[test]
    fn undecodable_requests_get_an_error_naming_the_problem() {
        let s = service(8);
        let mut bytes = encode(&ControlRequest::Close(CloseRequest {
            learner_id: "a".into(),
            session_id: 1,
            capability: Capability([0; 16]),
        }));
        bytes[4..6].copy_from_slice(&(PROTOCOL_VERSION + 1).to_le_bytes());
        let ControlReply::Error(err) = s.control(&bytes) else {
            panic!()
        };
        assert_eq!(err.code, ErrorCode::VersionMismatch);
        assert!(
            err.message.contains(&format!("v{PROTOCOL_VERSION}"))
                && err.message.contains(&format!("v{}", PROTOCOL_VERSION + 1)),
            "{}",
            err.message
        );
        assert_eq!(error_code(s.control(b"garbage")), ErrorCode::BadRequest);
        let mut request = open_request(1, 1, "");
        request.learner_id = "a/b".into();
        assert_eq!(
            error_code(control(&s, ControlRequest::Open(request))),
            ErrorCode::BadRequest
        );
    }

    #[test]
    fn learners_whose_token_stays_away_lose_their_sessions() {
        let s = service(8);
        open(&s, "gone", 1, 2);
        open(&s, "alive", 1, 2);
        open(&s, "back", 1, 2);
        for learner in ["alive", "gone", "back"] {
            s.learner_alive(learner);
        }
        s.learner_gone("gone");
        s.learner_gone("back");
        s.learner_alive("back");
        assert_eq!(
            s.info().free_slots,
            2,
            "freed only once the return grace has passed"
        );
        open(&s, "silent", 1, 2);
        std::thread::sleep(Duration::from_millis(1));
        s.reap_learners();
        assert_eq!(
            (s.info().free_slots, s.info().sessions),
            (4, 2),
            "grace 0: `gone` and `silent` freed at the next reap, `back` returned in time"
        );
    }

    fn evaluate_request(overrides: &str, policy: &str, games: Vec<u64>) -> ControlRequest {
        ControlRequest::Evaluate(EvaluateRequest {
            learner_id: "a".into(),
            session_id: 3,
            preset: PRESET.into(),
            config_overrides: overrides.into(),
            profile: "default".into(),
            run_seed: 4,
            games,
            policy: policy.into(),
        })
    }

    #[test]
    fn scripted_games_are_played_on_request_and_refused_clearly() {
        let s = service(8);
        let ControlReply::Evaluated(reply) = control(&s, evaluate_request("episode_steps = 50\n", "push", vec![1, 0]))
        else {
            panic!("expected Evaluated")
        };
        assert_eq!(reply.games.iter().map(|g| g.game).collect::<Vec<_>>(), [1, 0]);
        assert!(reply.games.iter().all(|g| g.length == 50 && g.episode_return == 200.0));
        assert_eq!(s.info().free_slots, 8, "an evaluation holds no slots");
        let ControlReply::Error(unknown) = control(&s, evaluate_request("", "greedy", vec![0])) else {
            panic!()
        };
        assert!(unknown.message.contains("still, push"), "{}", unknown.message);
        assert_eq!(
            error_code(control(&s, evaluate_request("episode_stepz = 5\n", "push", vec![0]))),
            ErrorCode::InvalidConfig
        );
        assert_eq!(
            error_code(control(&s, evaluate_request("", "push", vec![]))),
            ErrorCode::BadRequest
        );
    }
}
