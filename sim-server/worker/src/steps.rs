//! The data plane of the [`Service`]: a sealed `StepRequest` payload arrives on a session's
//! actions key, the session steps and its sealed reply is published; a refused request is
//! counted, logged (rate-limited) and answered with a `StepError` (sealed when the request
//! was), except a forged one (not sealed with the session's key) and a replayed one (a seq
//! already stepped), which only the owner's own traffic could make useful to anyone else.

use lookout_proto::keyexpr::parse_session_key;
use lookout_proto::{encode, peek_header, peek_step_seq, DecodeError, StepError};
use tracing::warn;

use crate::error::StepRejection;
use crate::service::{Service, Transport};
use crate::table::lock;

impl<T: Transport> Service<T> {
    /// Steps the session a step payload arrived for (by its key) and publishes the reply, or
    /// counts, logs and (when the key names a session) publishes the refusal.
    pub(crate) fn step(&self, key: &str, payload: &[u8]) {
        let Some(parts) = parse_session_key(key) else {
            self.drop_message(
                None,
                &format!("step request on a key that names no session: {key}"),
            );
            return;
        };
        let (learner_id, session_id) = (parts.learner_id, parts.session_id);
        if let Err(err @ DecodeError::VersionMismatch { .. }) = peek_header(payload) {
            // No key of ours can open another version's message: say why, unsealed.
            return self.reject(learner_id, session_id, peek_step_seq(payload), &StepRejection::Decode(err));
        }
        let Some(entry) = self.table.get(learner_id, session_id) else {
            let err = StepRejection::UnknownSession {
                learner_id: learner_id.to_owned(),
                session_id,
            };
            return self.reject(learner_id, session_id, peek_step_seq(payload), &err);
        };
        let mut session = lock(&entry.session);
        match session.step(session_id, payload) {
            Ok(reply) => {
                self.transport.publish_reply(&entry.outbox, reply);
                self.stats.add_env_steps(session.envs().num_envs() as u64);
            }
            Err(StepRejection::Forged) => {
                drop(session);
                self.stats.add_forged();
                if let Some(held_back) = self.drop_log.permit() {
                    warn!(learner = learner_id, session = session_id, held_back, "step request not sealed with the session's key dropped");
                }
            }
            Err(err @ StepRejection::Stale { .. }) => {
                drop(session);
                self.drop_message(Some((learner_id, session_id)), &err.to_string());
            }
            Err(err) => {
                let error = step_error(session_id, peek_step_seq(payload), &err);
                let bytes = session.sealed_error(&error);
                drop(session);
                self.transport.publish_error(learner_id, session_id, &bytes);
                self.drop_message(Some((learner_id, session_id)), &error.message);
            }
        }
    }

    /// Publishes the unsealed refusal of a request for a session this worker does not have,
    /// or of another protocol version (no key to seal it with: a learner takes it as a hint).
    fn reject(&self, learner_id: &str, session_id: u64, seq: u64, err: &StepRejection) {
        let error = step_error(session_id, seq, err);
        self.transport
            .publish_error(learner_id, session_id, &encode(&error));
        self.drop_message(Some((learner_id, session_id)), &error.message);
    }

    fn drop_message(&self, session: Option<(&str, u64)>, cause: &str) {
        self.stats.add_dropped();
        if let Some(held_back) = self.drop_log.permit() {
            let (learner, session) = session.unwrap_or(("-", 0));
            warn!(learner, session, held_back, cause, "step request dropped");
        }
    }
}

/// The `StepError` of a refused request of `seq` on session `session_id`.
fn step_error(session_id: u64, seq: u64, err: &StepRejection) -> StepError {
    StepError {
        session_id,
        seq,
        code: err.code(),
        message: err.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use lookout_proto::{
        decode, keyexpr, Capability, ControlReply, ControlRequest, ErrorCode, ResetRequest, StepReply, StepRequest,
    };

    use super::*;
    use crate::service::tests::{held, service};

    #[test]
    fn steps_are_published_and_refusals_counted() {
        let s = service(8);
        let a = held(&s, "a", 3, 2);
        let reset = a.control(
            &s,
            ControlRequest::Reset(ResetRequest {
                learner_id: "a".into(),
                session_id: 3,
                capability: a.capability,
                reseed: None,
                options_json: String::new(),
            }),
        );
        assert!(matches!(reset, ControlReply::Reset(batch) if batch.num_envs == 2));
        let request = |seq, capability| {
            encode(&StepRequest {
                session_id: 3,
                seq,
                capability,
                actions: vec![0.0; 8],
            })
        };
        let step = |seq| a.key.sealed(&request(seq, a.capability), seq);
        let key = keyexpr::step_actions("ns", "w", "a", 3);
        s.step(&key, &step(1));
        s.step(&key, &step(1));
        s.step(&keyexpr::step_actions("ns", "w", "b", 3), &step(2));
        s.step("lookout/ns/not/a/step/key", &step(2));
        s.step(&key, &a.key.sealed(&request(u64::MAX, Capability([7; 16])), u64::MAX));
        s.step(&key, &request(u64::MAX, a.capability));
        s.step(&key, &a.key.sealed(&[1, 2, 3], 2));
        let sent = lock(&s.transport.sent).clone();
        assert_eq!(
            sent.len(),
            3,
            "one reply and two errors: nothing for a replay, a key without a session or a forged step"
        );
        let (message, seq) = a.key.open(&sent[0].1).expect("the reply is sealed");
        let reply: StepReply = decode(message).unwrap();
        assert_eq!((seq, reply.seq, reply.rewards.len()), (1, 1, 2));
        let unknown: StepError = decode(&sent[1].1).unwrap();
        assert_eq!(
            (unknown.code, sent[1].0.as_str()),
            (
                ErrorCode::UnknownSession,
                "lookout/ns/worker/w/session/b/3/errors"
            )
        );
        let (message, _) = a.key.open(&sent[2].1).expect("the refusal of a sealed request is sealed");
        let garbage: StepError = decode(message).unwrap();
        assert_eq!(garbage.code, ErrorCode::BadRequest);
        let info = s.info();
        assert_eq!((info.env_steps_total, info.dropped_messages, info.forged_messages), (2, 6, 2));
        s.step(&key, &step(2));
        assert_eq!(s.info().env_steps_total, 4, "the forged seq trapped nothing: the owner's seq 2 steps");
    }
}
