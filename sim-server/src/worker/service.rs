//! The worker's request handling, independent of Zenoh: control requests in, replies out;
//! step payloads in, step replies (or errors) out through a [`Transport`]; learner liveliness
//! in, sessions freed. `zenoh_io` implements the transport and feeds this from its callbacks.

use std::sync::Arc;

use lookout_proto::keyexpr::parse_session_key;
use lookout_proto::{
    decode, encode, AttrReply, ControlReply, ControlRequest, OpenReply, OpenRequest, StepError, WorkerInfo,
    PROTOCOL_VERSION,
};
use rayon::ThreadPool;
use tracing::{info, warn};

use super::error::{RequestError, StepRejection};
use super::session::{resolve_config, Session};
use super::settings::Settings;
use super::stats::{RateLimit, Stats};
use super::table::{lock, SessionTable};
use crate::config::preset_names;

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
    pool: Arc<ThreadPool>,
    host: String,
    drop_log: RateLimit,
}

impl<T: Transport> Service<T> {
    /// A service with no sessions, stepping on `pool`.
    pub(crate) fn new(settings: Settings, transport: T, pool: Arc<ThreadPool>) -> Self {
        Service {
            table: SessionTable::new(&settings.worker_id, settings.capacity),
            host: super::settings::host_name(),
            stats: Stats::new(),
            drop_log: RateLimit::new(std::time::Duration::from_secs(1)),
            settings,
            transport,
            pool,
        }
    }

    /// The rayon pool sessions step on.
    pub(crate) fn pool(&self) -> &Arc<ThreadPool> {
        &self.pool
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
            presets: preset_names(),
            sessions,
            env_steps_total: self.stats.env_steps(),
            env_steps_per_s: self.stats.env_steps_per_s(),
            dropped_messages: self.stats.dropped(),
            uptime_s: self.stats.uptime_s(),
        }
    }

    /// Answers one control request payload; a failure is an error reply, never silence.
    pub(crate) fn control(&self, payload: &[u8]) -> ControlReply {
        self.try_control(payload).unwrap_or_else(|err| {
            warn!(code = %err.code(), cause = %err, "control request refused");
            ControlReply::Error(err.to_reply())
        })
    }

    fn try_control(&self, payload: &[u8]) -> Result<ControlReply, RequestError> {
        let request: ControlRequest = decode(payload)?;
        lookout_proto::validate_segment(request.learner_id()).map_err(RequestError::LearnerId)?;
        let (learner_id, session_id) = (request.learner_id(), request.session_id());
        let on_session = |f: &dyn Fn(&mut Session) -> Result<ControlReply, RequestError>| {
            let entry = self.table.find(learner_id, session_id)?;
            let mut session = lock(&entry.session);
            f(&mut session)
        };
        match &request {
            ControlRequest::Open(r) => self.open(r),
            ControlRequest::Close(_) => {
                self.table.close(learner_id, session_id)?;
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

    fn open(&self, request: &OpenRequest) -> Result<ControlReply, RequestError> {
        let (cfg, profile) = resolve_config(request)?;
        let envs = request.env_indices.len();
        let reservation = self.table.reserve(&request.learner_id, request.session_id, envs)?;
        let session = Session::new(request, cfg, profile, &self.pool)?;
        let outbox = self
            .transport
            .outbox(&request.learner_id, request.session_id)
            .map_err(RequestError::Transport)?;
        let spec = session.spec().clone();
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
            spec,
        }))
    }

    /// Steps the session a step payload arrived for (by its key) and publishes the reply, or
    /// counts, logs and (when the key names a session) publishes the refusal.
    pub(crate) fn step(&self, key: &str, payload: &[u8]) {
        let Some(parts) = parse_session_key(key) else {
            self.drop_message(None, &format!("step request on a key that names no session: {key}"));
            return;
        };
        let (learner_id, session_id) = (parts.learner_id, parts.session_id);
        let Some(entry) = self.table.get(learner_id, session_id) else {
            let err = StepRejection::UnknownSession {
                learner_id: learner_id.to_owned(),
                session_id,
            };
            return self.reject(learner_id, session_id, 0, &err);
        };
        let mut session = lock(&entry.session);
        match session.step(session_id, payload) {
            Ok(reply) => {
                self.transport.publish_reply(&entry.outbox, reply);
                self.stats.add_env_steps(session.envs().num_envs() as u64);
            }
            Err(err) => {
                let seq = decode::<lookout_proto::StepRequest>(payload).map_or(0, |r| r.seq);
                drop(session);
                self.reject(learner_id, session_id, seq, &err);
            }
        }
    }

    fn reject(&self, learner_id: &str, session_id: u64, seq: u64, err: &StepRejection) {
        let message = StepError {
            session_id,
            seq,
            code: err.code(),
            message: err.to_string(),
        };
        self.transport
            .publish_error(learner_id, session_id, &encode(&message));
        self.drop_message(Some((learner_id, session_id)), &message.message);
    }

    fn drop_message(&self, session: Option<(&str, u64)>, cause: &str) {
        self.stats.add_dropped();
        if let Some(held_back) = self.drop_log.permit() {
            let (learner, session) = session.unwrap_or(("-", 0));
            warn!(learner, session, held_back, cause, "step request dropped");
        }
    }

    /// A learner's liveliness token appeared.
    pub(crate) fn learner_alive(&self, learner_id: &str) {
        self.table.learner_alive(learner_id);
    }

    /// A learner's liveliness token disappeared: frees its sessions.
    pub(crate) fn learner_gone(&self, learner_id: &str) {
        let freed = self.table.learner_gone(learner_id);
        if freed > 0 {
            info!(learner = %learner_id, sessions = freed, "learner gone, its sessions freed");
        }
    }

    /// Frees the sessions of learners that never showed a token within the grace period.
    pub(crate) fn reap_tokenless(&self) {
        for (learner, sessions) in self.table.reap_tokenless(self.settings.learner_grace) {
            warn!(%learner, sessions, "learner never declared a liveliness token, its sessions freed");
        }
    }
}
