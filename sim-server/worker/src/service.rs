//! The worker's request handling, independent of Zenoh: control requests in, replies out
//! (sealed with the session's key when the request was sealed with it);
//! learner liveliness in, sessions freed; step payloads in, step replies (or errors) out
//! through a [`Transport`] (the data plane is in `steps`). `zenoh_io` implements the
//! transport and feeds this from its callbacks.

use std::sync::Arc;
use std::time::{Duration, Instant};

use lookout_env_api::{EnvServer, StepThreads};
use rayon::ThreadPool;
use lookout_proto::{
    decode_prefix, encode, AttrReply, ControlReply, ControlRequest, DecodeError, EvaluateRequest, OpenReply,
    OpenRequest, WorkerInfo, MAX_EVALUATE_GAMES, PROTOCOL_VERSION,
};
use tracing::{info, warn};

use crate::error::RequestError;
use crate::evaluations::Evaluations;
use crate::session::Session;
use crate::settings::Settings;
use crate::stats::{RateLimit, Stats};
use crate::table::{lock, Entry, SessionTable};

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

    /// Answers one control request payload with the encoded reply, sealed when the request
    /// was sealed with its session's key; a failure is an error reply, never silence.
    pub(crate) fn control(&self, payload: &[u8]) -> Vec<u8> {
        self.try_control(payload)
            .unwrap_or_else(|err| encode(&self.refuse(&err)))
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

    /// The encoded reply to the control request `payload` that arrived while `in_flight`
    /// others were being answered: `Busy` (the learner retries), sealed with the request's
    /// seq when the request was sealed with its session's key.
    pub(crate) fn busy(&self, in_flight: usize, payload: &[u8]) -> Vec<u8> {
        let mut reply = encode(&self.refuse(&RequestError::Busy {
            worker_id: self.settings.worker_id.clone(),
            in_flight,
        }));
        let sealed = decode_prefix::<ControlRequest>(payload).ok().and_then(|(request, used)| {
            let entry = self.table.get(request.learner_id(), request.session_id())?;
            let (message, seq) = entry.key.open(payload).ok()?;
            (message.len() == used).then(|| (entry, seq))
        });
        if let Some((entry, seq)) = sealed {
            entry.key.seal(&mut reply, seq);
        }
        reply
    }

    fn try_control(&self, payload: &[u8]) -> Result<Vec<u8>, RequestError> {
        let (request, used) = decode_prefix::<ControlRequest>(payload)?;
        lookout_proto::validate_segment(request.learner_id()).map_err(RequestError::LearnerId)?;
        let unsealed = |used: usize| match payload.len() - used {
            0 => Ok(()),
            extra => Err(DecodeError::TrailingBytes { extra }),
        };
        match &request {
            ControlRequest::Open(r) => {
                unsealed(used)?;
                crate::limits::check_request(&request)?;
                self.open(r)
            }
            ControlRequest::Evaluate(r) => {
                unsealed(used)?;
                crate::limits::check_request(&request)?;
                Ok(encode(&self.evaluate(r)?))
            }
            _ => self.on_session(&request, payload, used),
        }
    }

    /// Answers a request on a session, sealed with the session's key (`used` bytes of
    /// `payload` are the request, the rest its seal). A request sealed with the last control
    /// seq gets that reply again, nothing done twice; one below it is refused.
    fn on_session(&self, request: &ControlRequest, payload: &[u8], used: usize) -> Result<Vec<u8>, RequestError> {
        let (learner_id, session_id) = (request.learner_id(), request.session_id());
        let capability = request.capability().expect("a request on a session carries its capability");
        let entry = self.table.find(learner_id, session_id, capability)?;
        let seq = match entry.key.open(payload) {
            Ok((message, seq)) if message.len() == used => seq,
            _ => {
                self.stats.add_forged();
                return Err(RequestError::Unsealed {
                    worker_id: self.settings.worker_id.clone(),
                    learner_id: learner_id.to_owned(),
                    session_id,
                });
            }
        };
        let mut control = lock(&entry.control);
        if seq == control.last_seq {
            return Ok(control.last_reply.clone());
        }
        if seq < control.last_seq {
            return Err(RequestError::StaleControl {
                seq,
                last: control.last_seq,
            });
        }
        let reply = self
            .session_request(request, &entry)
            .unwrap_or_else(|err| self.refuse(&err));
        let mut bytes = encode(&reply);
        entry.key.seal(&mut bytes, seq);
        control.last_seq = seq;
        control.last_reply.clone_from(&bytes);
        Ok(bytes)
    }

    /// Carries out a request on the open session `entry`, its seal checked (so its refusal,
    /// one over the limits included, goes sealed to its owner).
    fn session_request(&self, request: &ControlRequest, entry: &Entry<T::Outbox>) -> Result<ControlReply, RequestError> {
        crate::limits::check_request(request)?;
        let (learner_id, session_id) = (request.learner_id(), request.session_id());
        let on_session = |f: &dyn Fn(&mut Session) -> Result<ControlReply, RequestError>| {
            let mut session = lock(&entry.session);
            f(&mut session)
        };
        match request {
            ControlRequest::Open(_) | ControlRequest::Evaluate(_) => {
                unreachable!("answered by try_control: they act on no open session")
            }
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

    /// Opens a session; its `Opened` reply is sealed with the new key and control seq 0.
    fn open(&self, request: &OpenRequest) -> Result<Vec<u8>, RequestError> {
        let envs = request.env_indices.len();
        let reservation = self
            .table
            .reserve(&request.learner_id, request.session_id, envs)?;
        let session = Session::new(request, self.server.as_ref(), &self.threads)?;
        let outbox = self
            .transport
            .outbox(&request.learner_id, request.session_id)
            .map_err(RequestError::Transport)?;
        let mut opened = encode(&ControlReply::Opened(OpenReply {
            session_id: request.session_id,
            capability: *session.capability(),
            worker_share: session.share(),
            spec: session.spec().clone(),
        }));
        session.key().seal(&mut opened, 0);
        reservation.commit(session, outbox, opened.clone());
        info!(
            learner = %request.learner_id,
            session = request.session_id,
            envs,
            preset = %request.preset,
            "session opened"
        );
        Ok(opened)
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

    use std::cell::Cell;

    use lookout_proto::{
        decode, encode, keyexpr, Capability, CloseRequest, ErrorCode, SessionKey, PROTOCOL_VERSION, SEAL_LEN,
    };

    use super::*;
    use crate::session::tests::{open_request, threads, LEARNER_SECRET};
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

    /// The reply to an unsealed request (`Open`, `Evaluate`, or one forged without the key),
    /// its seal, if any, not checked.
    pub(crate) fn control(s: &Service<Recorder>, request: ControlRequest) -> ControlReply {
        reply_of(&s.control(&encode(&request)))
    }

    /// Decodes a reply, dropping a seal unchecked.
    pub(crate) fn reply_of(bytes: &[u8]) -> ControlReply {
        decode(bytes).unwrap_or_else(|_| decode(&bytes[..bytes.len() - SEAL_LEN]).unwrap())
    }

    /// A session as the test learner holds it: its capability, key and last control seq.
    pub(crate) struct Held {
        pub(crate) capability: Capability,
        pub(crate) key: SessionKey,
        seq: Cell<u64>,
    }

    impl Held {
        /// The sealed payload of `request` with the next control seq, and that seq.
        pub(crate) fn seal(&self, request: &ControlRequest) -> (Vec<u8>, u64) {
            self.seq.set(self.seq.get() + 1);
            (self.key.sealed(&encode(request), self.seq.get()), self.seq.get())
        }

        /// Sends `request` sealed and opens the reply, which must be sealed with its seq.
        pub(crate) fn control(&self, s: &Service<Recorder>, request: ControlRequest) -> ControlReply {
            let (payload, seq) = self.seal(&request);
            let reply = s.control(&payload);
            let (message, sealed_seq) = self.key.open(&reply).expect("a sealed reply");
            assert_eq!(sealed_seq, seq);
            decode(message).unwrap()
        }
    }

    /// Opens session `session_id` of `envs` envs for `learner` and checks the `Opened` seal.
    pub(crate) fn held(s: &Service<Recorder>, learner: &str, session_id: u64, envs: u32) -> Held {
        let mut request = open_request(session_id, envs, "");
        request.learner_id = learner.into();
        let bytes = s.control(&encode(&ControlRequest::Open(request)));
        let ControlReply::Opened(opened) = reply_of(&bytes) else {
            panic!("the open failed: {:?}", reply_of(&bytes))
        };
        let key = LEARNER_SECRET.key(&opened.worker_share);
        assert_eq!(key.open(&bytes).map(|(_, seq)| seq), Ok(0), "Opened is sealed with seq 0");
        Held {
            capability: opened.capability,
            key,
            seq: Cell::new(0),
        }
    }

    fn error_code(reply: ControlReply) -> ErrorCode {
        match reply {
            ControlReply::Error(err) => err.code,
            other => panic!("expected an error, got {other:?}"),
        }
    }


    #[test]
    fn slots_are_counted_and_refused_clearly() {
        let s = service(8);
        let a = held(&s, "a", 1, 6);
        let capability = a.capability;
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
            ControlRequest::Close(CloseRequest {
                learner_id: learner.into(),
                session_id: 1,
                capability,
            })
        };
        assert_eq!(
            error_code(reply_of(&s.control(&a.seal(&close("b", capability)).0))),
            ErrorCode::UnknownSession,
            "not b's session"
        );
        let ControlReply::Error(forged) = reply_of(&s.control(&a.seal(&close("a", Capability([0; 16]))).0)) else {
            panic!("a close without the capability was accepted")
        };
        assert!(forged.message.contains("not named by this capability"), "{}", forged.message);
        let ControlReply::Error(unsealed) = control(&s, close("a", capability)) else {
            panic!("a close with the capability but without the key was accepted")
        };
        assert!(unsealed.message.contains("not sealed with the session's key"), "{}", unsealed.message);
        assert_eq!(s.info().forged_messages, 1);
        assert_eq!(a.control(&s, close("a", capability)), ControlReply::Closed);
        assert_eq!(s.info().free_slots, 8);
    }

    #[test]
    fn a_replayed_control_request_does_nothing_twice() {
        let s = service(8);
        let a = held(&s, "a", 1, 2);
        let reset = ControlRequest::Reset(lookout_proto::ResetRequest {
            learner_id: "a".into(),
            session_id: 1,
            capability: a.capability,
            reseed: None,
            options_json: String::new(),
        });
        let (first, _) = a.seal(&reset);
        let reply = s.control(&first);
        let episode = |s: &Service<Recorder>| {
            let entry = s.table.get("a", 1).unwrap();
            let session = lock(&entry.session);
            session.envs().attribute("episode_index", 0).unwrap()
        };
        let after_one = episode(&s);
        assert_eq!(s.control(&first), reply, "the same seq gets the same reply");
        assert_eq!(episode(&s), after_one, "and resets nothing");
        a.control(&s, reset.clone());
        let ControlReply::Error(stale) = reply_of(&s.control(&first)) else {
            panic!("an old request was answered")
        };
        assert!(stale.message.contains("replayed"), "{}", stale.message);
        assert!(a.key.open(&s.control(&first)).is_err(), "and its refusal is not sealed");
        let mut flipped = first.clone();
        flipped[12] ^= 4;
        assert!(a.key.open(&s.control(&flipped)).is_err());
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
        let ControlReply::Error(err) = reply_of(&s.control(&bytes)) else {
            panic!()
        };
        assert_eq!(err.code, ErrorCode::VersionMismatch);
        assert!(
            err.message.contains(&format!("v{PROTOCOL_VERSION}"))
                && err.message.contains(&format!("v{}", PROTOCOL_VERSION + 1)),
            "{}",
            err.message
        );
        assert_eq!(error_code(reply_of(&s.control(b"garbage"))), ErrorCode::BadRequest);
        let mut request = open_request(1, 1, "");
        request.learner_id = "a/b".into();
        assert_eq!(
            error_code(control(&s, ControlRequest::Open(request))),
            ErrorCode::BadRequest
        );
    }

    /// Opens a session and returns the reply (its seal dropped unchecked).
    pub(crate) fn open(s: &Service<Recorder>, learner: &str, session_id: u64, envs: u32) -> ControlReply {
        let mut request = open_request(session_id, envs, "");
        request.learner_id = learner.into();
        control(s, ControlRequest::Open(request))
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
