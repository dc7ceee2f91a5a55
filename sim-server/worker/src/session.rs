//! One session: K env slots of one configuration, owned by one learner. It holds the
//! environment's [`ServedEnvs`] opened for an `OpenRequest` and the session's key (from the
//! key exchange of that `Open`), resets the envs, and turns each sealed `StepRequest` payload
//! into a sealed `StepReply` without allocating on the way (the reply and its buffer are
//! reused).

use std::collections::HashMap;
use std::time::Instant;

use lookout_env_api::{EnvServer, ResetStart, ServedEnvs, StepThreads};
use lookout_proto::{
    check_actions, decode, encode, encode_into, Capability, EnvSpec, EpisodeEnd, Handshake, KeyShare,
    ObservationBatch, OpenRequest, SessionKey, StepError, StepReply, StepRequest,
};

use crate::error::{RequestError, StepRejection};

/// Most bytes of user attribute names and values a session may hold (4 MiB).
pub(crate) const MAX_STORE_BYTES: usize = 4 << 20;

/// The per-slot user attributes of a session.
#[derive(Debug)]
pub(crate) struct UserAttributes {
    /// One map of name to JSON value per slot.
    pub(crate) slots: Vec<HashMap<String, String>>,
    bytes: usize,
}

impl UserAttributes {
    /// No attributes on any of `num_envs` slots.
    pub(crate) fn new(num_envs: usize) -> UserAttributes {
        UserAttributes {
            slots: vec![HashMap::new(); num_envs],
            bytes: 0,
        }
    }

    /// Stores `value_json` as attribute `name` of `slot`, refused over the store limit.
    pub(crate) fn set(&mut self, slot: usize, name: &str, value_json: &str) -> Result<(), RequestError> {
        let added = name.len() + value_json.len();
        let map = &mut self.slots[slot];
        let removed = map.get(name).map_or(0, |old| name.len() + old.len());
        let bytes = self.bytes - removed + added;
        if bytes > MAX_STORE_BYTES {
            return Err(RequestError::AttributeLimit(format!(
                "user attributes of this session would take {bytes} bytes, over the {MAX_STORE_BYTES} byte \
                 limit; store less, or fewer attributes"
            )));
        }
        map.insert(name.to_owned(), value_json.to_owned());
        self.bytes = bytes;
        Ok(())
    }
}

/// An open session.
pub(crate) struct Session {
    session_id: u64,
    /// What names the session (random, from the OS); every step must carry it.
    capability: Capability,
    /// The session's key (seals what the worker sends, opens what the learner sealed).
    key: SessionKey,
    /// The worker's share of the key exchange, for the `OpenReply`.
    share: KeyShare,
    envs: Box<dyn ServedEnvs>,
    /// The episodes the first reset starts at; `Some` until the first reset or step.
    first_episodes: Option<Vec<u64>>,
    /// The seq of the last stepped request (0 before the first; the learner starts at 1).
    last_seq: u64,
    pub(crate) attrs: UserAttributes,
    reply: StepReply,
    buf: Vec<u8>,
}

impl Session {
    /// Opens the envs of `request` on `server`; they step on `threads.pool` when there are at
    /// least `threads.parallel_min_envs` of them, else on the caller's thread.
    pub(crate) fn new(
        request: &OpenRequest,
        server: &dyn EnvServer,
        threads: &StepThreads,
    ) -> Result<Session, RequestError> {
        let n = request.env_indices.len();
        if n == 0 {
            return Err(RequestError::NoEnvs);
        }
        let first_episodes = match request.first_episodes.len() {
            0 => vec![0; n],
            got if got == n => request.first_episodes.clone(),
            got => return Err(RequestError::FirstEpisodes { got, envs: n }),
        };
        let handshake = Handshake::new()?;
        let share = handshake.share();
        let key = handshake.worker_key(&request.learner_share)?;
        let envs = server.open(request, threads)?;
        Ok(Session {
            session_id: request.session_id,
            capability: new_capability()?,
            key,
            share,
            reply: empty_reply(request.session_id, n),
            attrs: UserAttributes::new(n),
            first_episodes: Some(first_episodes),
            last_seq: 0,
            buf: Vec::new(),
            envs,
        })
    }

    /// What names the session.
    pub(crate) fn capability(&self) -> &Capability {
        &self.capability
    }

    /// The session's key.
    pub(crate) fn key(&self) -> &SessionKey {
        &self.key
    }

    /// The worker's share of the session's key exchange.
    pub(crate) fn share(&self) -> KeyShare {
        self.share
    }

    /// The encoded `StepError` of a refused request of `seq` that was sealed with the
    /// session's key, itself sealed: the owner trusts it.
    pub(crate) fn sealed_error(&self, error: &StepError) -> Vec<u8> {
        let mut bytes = encode(error);
        self.key.seal(&mut bytes, error.seq);
        bytes
    }

    /// The envs.
    pub(crate) fn envs(&self) -> &dyn ServedEnvs {
        self.envs.as_ref()
    }

    /// The envs, to render.
    pub(crate) fn envs_mut(&mut self) -> &mut dyn ServedEnvs {
        self.envs.as_mut()
    }

    /// The spaces and configuration sent to the learner.
    pub(crate) fn spec(&self) -> &EnvSpec {
        self.envs.spec()
    }

    /// Starts a new episode in every env: a new seed restarts every stream at episode 0; else
    /// the first reset after opening starts the requested episodes, and later ones the next.
    pub(crate) fn reset(
        &mut self,
        reseed: Option<u64>,
        options_json: &str,
    ) -> Result<ObservationBatch, RequestError> {
        check_options(options_json)?;
        match (reseed, self.first_episodes.take()) {
            (Some(seed), _) => self.envs.reset(ResetStart::Reseed(seed)),
            (None, Some(first)) => self.envs.reset(ResetStart::Episodes(&first)),
            (None, None) => self.envs.reset(ResetStart::Next),
        }?;
        let outputs = self.envs.outputs();
        Ok(ObservationBatch {
            session_id: self.session_id,
            num_envs: self.reply.num_envs,
            obs: outputs.obs.to_vec(),
            maps: outputs.maps.to_vec(),
        })
    }

    /// Steps every env with the actions of the sealed `StepRequest` in `payload`, which
    /// arrived on the key of session `key_session`; returns the sealed `StepReply`. A payload
    /// that does not open with the session's key is [`StepRejection::Forged`], whatever it
    /// holds: it moves nothing.
    pub(crate) fn step(&mut self, key_session: u64, payload: &[u8]) -> Result<&[u8], StepRejection> {
        let (message, sealed_seq) = self.key.open(payload).map_err(|_| StepRejection::Forged)?;
        let request: StepRequest = decode(message)?;
        if request.seq != sealed_seq {
            return Err(StepRejection::Forged);
        }
        self.check(key_session, &request)?;
        self.last_seq = request.seq;
        self.first_episodes = None;
        let started = Instant::now();
        self.envs.step(&request.actions).map_err(StepRejection::Env)?;
        let step_time_us = u32::try_from(started.elapsed().as_micros()).unwrap_or(u32::MAX);
        self.fill_reply(request.seq, step_time_us);
        encode_into(&self.reply, &mut self.buf);
        self.key.seal(&mut self.buf, request.seq);
        Ok(&self.buf)
    }

    fn check(&self, key_session: u64, request: &StepRequest) -> Result<(), StepRejection> {
        if !self.capability.matches(&request.capability) {
            return Err(StepRejection::Forged);
        }
        if request.session_id != key_session {
            return Err(StepRejection::SessionMismatch {
                key: key_session,
                body: request.session_id,
            });
        }
        if request.seq <= self.last_seq {
            return Err(StepRejection::Stale {
                seq: request.seq,
                last: self.last_seq,
            });
        }
        check_actions(&request.actions, self.envs.num_envs(), self.envs.action_dim())?;
        Ok(())
    }

    /// Copies the outputs of the last step into the reused reply.
    fn fill_reply(&mut self, seq: u64, step_time_us: u32) {
        let (reply, out) = (&mut self.reply, self.envs.outputs());
        reply.seq = seq;
        reply.step_time_us = step_time_us;
        refill(&mut reply.rewards, out.rewards);
        reply.terminated.clear();
        reply.terminated.extend(out.terminated.iter().map(|&t| u8::from(t)));
        reply.truncated.clear();
        reply.truncated.extend(out.truncated.iter().map(|&t| u8::from(t)));
        reply.episodes.clear();
        reply.episode_metrics.clear();
        self.envs.finished_episodes(&mut reply.episodes, &mut reply.episode_metrics);
        debug_assert_eq!(
            reply.episode_metrics.len(),
            reply.episodes.len() * self.envs.spec().metrics.len(),
            "an env reports one value per metric of its spec"
        );
        refill(&mut reply.terminal_obs, out.terminal_obs);
        refill(&mut reply.terminal_maps, out.terminal_maps);
        refill(&mut reply.obs, out.obs);
        refill(&mut reply.maps, out.maps);
    }
}

/// 128 random bits from the operating system's generator.
fn new_capability() -> Result<Capability, RequestError> {
    let mut bytes = [0u8; Capability::LEN];
    getrandom::fill(&mut bytes).map_err(|err| RequestError::Transport(format!("no OS randomness: {err}")))?;
    Ok(Capability(bytes))
}

fn refill<T: Copy>(dst: &mut Vec<T>, src: &[T]) {
    dst.clear();
    dst.extend_from_slice(src);
}

fn empty_reply(session_id: u64, num_envs: usize) -> StepReply {
    StepReply {
        session_id,
        seq: 0,
        num_envs: u32::try_from(num_envs).unwrap_or(u32::MAX),
        step_time_us: 0,
        rewards: Vec::new(),
        terminated: Vec::new(),
        truncated: Vec::new(),
        episodes: Vec::<EpisodeEnd>::new(),
        episode_metrics: Vec::new(),
        terminal_obs: Vec::new(),
        terminal_maps: Vec::new(),
        obs: Vec::new(),
        maps: Vec::new(),
    }
}

/// Reset options: empty or a JSON object without keys (the envs take none).
fn check_options(options_json: &str) -> Result<(), RequestError> {
    if options_json.trim().is_empty() {
        return Ok(());
    }
    let value: serde_json::Value = serde_json::from_str(options_json).map_err(|e| RequestError::BadJson {
        what: "options_json",
        problem: e.to_string(),
    })?;
    match value.as_object() {
        Some(map) if map.is_empty() => Ok(()),
        _ => Err(RequestError::UnsupportedOptions(value.to_string())),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::test_env::{TestServer, PRESET};
    use lookout_proto::{encode, ActionError, ErrorCode};

    pub(crate) fn open_request(session_id: u64, envs: u32, overrides: &str) -> OpenRequest {
        OpenRequest {
            learner_id: "l".into(),
            session_id,
            preset: PRESET.into(),
            config_overrides: overrides.into(),
            profile: "default".into(),
            run_seed: 5,
            env_indices: (0..envs).collect(),
            first_episodes: vec![],
            learner_share: LEARNER_SECRET.share(),
        }
    }

    /// The learner secret of every test's key exchange.
    pub(crate) const LEARNER_SECRET: TestSecret = TestSecret([7; 32]);

    /// A fixed learner secret: its handshake can be made again for each key.
    pub(crate) struct TestSecret([u8; 32]);

    impl TestSecret {
        pub(crate) fn share(&self) -> KeyShare {
            Handshake::from_secret(self.0).share()
        }

        /// The learner's key of a session whose worker sent `worker_share`.
        pub(crate) fn key(&self, worker_share: &KeyShare) -> SessionKey {
            Handshake::from_secret(self.0).learner_key(worker_share).unwrap()
        }
    }

    pub(crate) fn threads() -> StepThreads {
        StepThreads {
            pool: Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap()),
            parallel_min_envs: 0,
        }
    }

    pub(crate) fn session(envs: u32, overrides: &str) -> Session {
        Session::new(&open_request(1, envs, overrides), &TestServer, &threads()).unwrap()
    }

    /// The envs a session of `open_request(1, envs, overrides)` holds, opened in-process and
    /// reset as a session's first reset does.
    fn local_envs(envs: u32, overrides: &str) -> Box<dyn ServedEnvs> {
        let mut local = TestServer.open(&open_request(1, envs, overrides), &threads()).unwrap();
        local.reset(ResetStart::Episodes(&vec![0; envs as usize])).unwrap();
        local
    }

    fn step_bytes_for(s: &Session, seq: u64, actions: Vec<f32>) -> Vec<u8> {
        let request = encode(&StepRequest {
            session_id: 1,
            seq,
            capability: *s.capability(),
            actions,
        });
        LEARNER_SECRET.key(&s.share()).sealed(&request, seq)
    }

    fn open_reply(s: &Session, bytes: &[u8], seq: u64) -> StepReply {
        let (message, sealed_seq) = LEARNER_SECRET.key(&s.share()).open(bytes).unwrap();
        assert_eq!(sealed_seq, seq);
        decode(message).unwrap()
    }

    #[test]
    fn a_step_reply_matches_the_envs_stepped_in_process() {
        let mut s = session(2, "episode_steps = 3\n");
        let first = s.reset(None, "{}").unwrap();
        let mut local = local_envs(2, "episode_steps = 3\n");
        assert_eq!(first.obs, local.outputs().obs);
        for seq in 1..=3 {
            let bytes = s.step(1, &step_bytes_for(&s, seq, vec![0.25; 8])).unwrap().to_vec();
            local.step(&[0.25; 8]).unwrap();
            let reply = open_reply(&s, &bytes, seq);
            let out = local.outputs();
            assert_eq!((reply.seq, reply.obs.as_slice()), (seq, out.obs));
            assert_eq!(reply.rewards, out.rewards);
            assert_eq!(reply.episodes.len(), out.truncated.iter().filter(|&&t| t).count());
            assert_eq!(reply.episodes.len(), if seq == 3 { 2 } else { 0 }, "episodes of 3 steps");
            assert_eq!(reply.terminal_obs, out.terminal_obs);
        }
    }

    #[test]
    fn bad_steps_are_rejected_with_a_reason() {
        let mut s = session(2, "");
        let sealed_garbage = LEARNER_SECRET.key(&s.share()).sealed(&[1, 2, 3], 1);
        assert_eq!(s.step(1, &sealed_garbage).unwrap_err().code(), ErrorCode::BadRequest);
        let wrong_count = s.step(1, &step_bytes_for(&s, 1, vec![0.0; 3])).unwrap_err();
        assert_eq!(wrong_count.to_string(), "expected 8 actions (2 envs x 4), got 3");
        let mut nan = vec![0.0; 8];
        nan[5] = f32::NAN;
        let err = s.step(1, &step_bytes_for(&s, 1, nan)).unwrap_err();
        assert!(
            matches!(err, StepRejection::Actions(ActionError::NonFinite { slot: 1, index: 1 })),
            "{err}"
        );
        assert!(matches!(
            s.step(2, &step_bytes_for(&s, 1, vec![0.0; 8])).unwrap_err(),
            StepRejection::SessionMismatch { key: 2, body: 1 }
        ));
        s.step(1, &step_bytes_for(&s, 5, vec![0.0; 8])).unwrap();
        let stale = s.step(1, &step_bytes_for(&s, 5, vec![0.0; 8])).unwrap_err();
        assert!(
            matches!(stale, StepRejection::Stale { seq: 5, last: 5 }),
            "{stale}"
        );
    }

    #[test]
    fn a_forged_step_moves_nothing_not_even_the_seq() {
        let mut s = session(2, "");
        let mut forged = *s.capability();
        forged.0[3] ^= 0x80;
        let wrong_capability = LEARNER_SECRET.key(&s.share()).sealed(
            &encode(&StepRequest {
                session_id: 1,
                seq: u64::MAX,
                capability: forged,
                actions: vec![0.0; 8],
            }),
            u64::MAX,
        );
        assert!(matches!(s.step(1, &wrong_capability).unwrap_err(), StepRejection::Forged));
        let right_capability_no_key = encode(&StepRequest {
            session_id: 1,
            seq: u64::MAX,
            capability: *s.capability(),
            actions: vec![0.0; 8],
        });
        assert!(matches!(s.step(1, &right_capability_no_key).unwrap_err(), StepRejection::Forged));
        let mut flipped = step_bytes_for(&s, u64::MAX, vec![0.0; 8]);
        flipped[50] ^= 1;
        assert!(matches!(s.step(1, &flipped).unwrap_err(), StepRejection::Forged));
        assert!(s.step(1, &step_bytes_for(&s, 1, vec![0.0; 8])).is_ok(), "the owner's seq 1 still steps");
    }

    #[test]
    fn a_replayed_or_reflected_step_fails() {
        let mut s = session(2, "");
        let first = step_bytes_for(&s, 1, vec![0.0; 8]);
        let reply = s.step(1, &first).unwrap().to_vec();
        assert!(matches!(s.step(1, &first).unwrap_err(), StepRejection::Stale { seq: 1, last: 1 }));
        assert!(matches!(s.step(1, &reply).unwrap_err(), StepRejection::Forged), "a reply sent back");
    }

    #[test]
    fn first_reset_starts_the_requested_episodes() {
        let mut request = open_request(1, 2, "");
        request.first_episodes = vec![3, 0];
        let mut s = Session::new(&request, &TestServer, &threads()).unwrap();
        let episode = |s: &Session| s.envs().attribute("episode_index", 0).unwrap();
        s.reset(None, "").unwrap();
        assert_eq!(episode(&s), 3);
        s.reset(None, "").unwrap();
        assert_eq!(episode(&s), 4);
        s.reset(Some(9), "").unwrap();
        assert_eq!(episode(&s), 0);
        request.first_episodes = vec![1];
        assert!(matches!(
            Session::new(&request, &TestServer, &threads()),
            Err(RequestError::FirstEpisodes { got: 1, envs: 2 })
        ));
    }

    #[test]
    fn reset_options_must_be_an_empty_object() {
        let mut s = session(1, "");
        assert!(s.reset(None, " ").is_ok());
        assert!(matches!(s.reset(None, "[1"), Err(RequestError::BadJson { .. })));
        let err = s.reset(None, r#"{"difficulty": 2}"#).unwrap_err();
        assert!(err.to_string().contains("difficulty"), "{err}");
    }
}
