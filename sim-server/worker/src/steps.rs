//! The data plane of the [`Service`]: a `StepRequest` payload arrives on a session's actions
//! key, the session steps and its reply is published; a refused request is counted, logged
//! (rate-limited) and, when the key names a session, answered with a `StepError`.

use lookout_proto::keyexpr::parse_session_key;
use lookout_proto::{encode, peek_step_seq, StepError};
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
                    warn!(learner = learner_id, session = session_id, held_back, "step request without the session's capability dropped");
                }
            }
            Err(err) => {
                drop(session);
                self.reject(learner_id, session_id, peek_step_seq(payload), &err);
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
}

#[cfg(test)]
mod tests {
    use lookout_proto::{
        decode, keyexpr, Capability, ControlReply, ControlRequest, ErrorCode, ResetRequest, StepReply, StepRequest,
    };

    use super::*;
    use crate::service::tests::{capability, control, open, service};

    #[test]
    fn steps_are_published_and_refusals_counted() {
        let s = service(8);
        let capability = capability(&open(&s, "a", 3, 2));
        let reset = control(
            &s,
            ControlRequest::Reset(ResetRequest {
                learner_id: "a".into(),
                session_id: 3,
                capability,
                reseed: None,
                options_json: String::new(),
            }),
        );
        assert!(matches!(reset, ControlReply::Reset(batch) if batch.num_envs == 2));
        let step_as = |seq, capability| {
            encode(&StepRequest {
                session_id: 3,
                seq,
                capability,
                actions: vec![0.0; 8],
            })
        };
        let step = |seq| step_as(seq, capability);
        s.step(&keyexpr::step_actions("ns", "w", "a", 3), &step(1));
        s.step(&keyexpr::step_actions("ns", "w", "a", 3), &step(1));
        s.step(&keyexpr::step_actions("ns", "w", "b", 3), &step(2));
        s.step("lookout/ns/not/a/step/key", &step(2));
        s.step(&keyexpr::step_actions("ns", "w", "a", 3), &step_as(u64::MAX, Capability([7; 16])));
        let sent = lock(&s.transport.sent).clone();
        assert_eq!(
            sent.len(),
            3,
            "one reply, two errors; nothing for a key without a session, nothing for a forged step"
        );
        let reply: StepReply = decode(&sent[0].1).unwrap();
        assert_eq!((reply.seq, reply.rewards.len()), (1, 2));
        let stale: StepError = decode(&sent[1].1).unwrap();
        assert!(stale.message.contains("duplicate"), "{}", stale.message);
        let unknown: StepError = decode(&sent[2].1).unwrap();
        assert_eq!(
            (unknown.code, sent[2].0.as_str()),
            (
                ErrorCode::UnknownSession,
                "lookout/ns/worker/w/session/b/3/errors"
            )
        );
        let info = s.info();
        assert_eq!((info.env_steps_total, info.dropped_messages, info.forged_messages), (2, 4, 1));
        s.step(&keyexpr::step_actions("ns", "w", "a", 3), &step(2));
        assert_eq!(s.info().env_steps_total, 4, "the forged seq trapped nothing: the owner's seq 2 steps");
    }
}
