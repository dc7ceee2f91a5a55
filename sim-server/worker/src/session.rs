//! One session: K env slots of one configuration, owned by one learner. It builds its
//! [`VecEnv`] from an `OpenRequest`, resets it, and turns each `StepRequest` payload into an
//! encoded `StepReply` without allocating on the way (the reply and its buffer are reused).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use lookout_proto::{
    decode, encode_into, EnvSpec, EpisodeEnd, EvaluateRequest, ObservationBatch, OpenRequest, StepReply,
    StepRequest,
};
use rayon::ThreadPool;

use super::attrs::UserAttributes;
use super::error::{RequestError, StepRejection};
use super::spec::{env_spec, episode_end};
use crate::config::{ConfigError, ConfigFile, ConfigFormat, EnvConfig, Profile};
use crate::motion::GameLog;
use crate::render::Renderer;
use crate::vec_env::VecEnv;

/// What a configuration is made of in an `OpenRequest` or an `EvaluateRequest`.
pub(crate) struct ConfigRequest<'a> {
    pub(crate) preset: &'a str,
    pub(crate) overrides: &'a str,
    pub(crate) profile: &'a str,
}

impl<'a> From<&'a OpenRequest> for ConfigRequest<'a> {
    fn from(r: &'a OpenRequest) -> Self {
        ConfigRequest {
            preset: &r.preset,
            overrides: &r.config_overrides,
            profile: &r.profile,
        }
    }
}

impl<'a> From<&'a EvaluateRequest> for ConfigRequest<'a> {
    fn from(r: &'a EvaluateRequest) -> Self {
        ConfigRequest {
            preset: &r.preset,
            overrides: &r.config_overrides,
            profile: &r.profile,
        }
    }
}

/// The resolved configuration and profile a request asks for. Game logs are paths on the
/// worker's machine, so a learner may only name files inside the `game_log_dirs` the worker
/// was started with (`--game-log-dir`); otherwise it could make the worker open any file.
pub(crate) fn resolve_config<'a>(
    request: impl Into<ConfigRequest<'a>>,
    game_log_dirs: &[PathBuf],
) -> Result<(EnvConfig, Profile), RequestError> {
    let request = request.into();
    let profile: Profile = match request.profile {
        "" => Profile::default(),
        name => name.parse()?,
    };
    let file = ConfigFile::parse(request.overrides, ConfigFormat::Toml, "config_overrides")?;
    let cfg = file.resolve(Some(request.preset), Some(profile))?;
    for log in &cfg.motion.game_logs {
        check_game_log(log, game_log_dirs)?;
    }
    Ok((cfg, profile))
}

/// Accepts a game log (a base path: `<base>.x3d` + `<base>.json`) only inside an allowed
/// directory, after resolving `..` and symbolic links.
fn check_game_log(base: &Path, game_log_dirs: &[PathBuf]) -> Result<(), RequestError> {
    let refuse = |problem: String| {
        RequestError::InvalidConfig(ConfigError::InvalidValue {
            key: "motion.game_logs".into(),
            problem,
        })
    };
    if game_log_dirs.is_empty() {
        return Err(refuse(
            "this worker loads no game logs named by a learner (they are paths on the worker's \
             machine); start it with `--game-log-dir DIR` to allow the logs in DIR"
                .into(),
        ));
    }
    for file in GameLog::files(base) {
        let resolved = file
            .canonicalize()
            .map_err(|err| refuse(format!("game log {}: {err}", file.display())))?;
        if !game_log_dirs.iter().any(|dir| resolved.starts_with(dir)) {
            return Err(refuse(format!(
                "game log {} is outside the directories this worker allows (--game-log-dir {})",
                file.display(),
                game_log_dirs
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    Ok(())
}

/// An open session.
pub(crate) struct Session {
    session_id: u64,
    envs: VecEnv,
    spec: EnvSpec,
    /// The episodes the first reset starts at; `Some` until the first reset or step.
    first_episodes: Option<Vec<u64>>,
    /// The seq of the last stepped request (0 before the first; the learner starts at 1).
    last_seq: u64,
    pub(super) attrs: UserAttributes,
    /// The renderer of the last render request, with its scale.
    pub(super) renderer: Option<(u32, Renderer)>,
    reply: StepReply,
    buf: Vec<u8>,
}

impl Session {
    /// Builds the envs of `request` (configuration from [`resolve_config`]); they step on
    /// `pool` when there are at least `parallel_min_envs` of them, else on the caller's thread.
    pub(crate) fn new(
        request: &OpenRequest,
        cfg: EnvConfig,
        profile: Profile,
        pool: &Arc<ThreadPool>,
        parallel_min_envs: usize,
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
        let indices: Vec<u64> = request.env_indices.iter().map(|&i| u64::from(i)).collect();
        let envs = VecEnv::new(Arc::new(cfg), request.run_seed, &indices)?
            .with_thread_pool(Arc::clone(pool))
            .with_parallel_min_envs(parallel_min_envs);
        let spec = env_spec(&envs, &request.preset, profile);
        Ok(Session {
            session_id: request.session_id,
            reply: empty_reply(request.session_id, n),
            attrs: UserAttributes::new(n),
            renderer: None,
            first_episodes: Some(first_episodes),
            last_seq: 0,
            buf: Vec::new(),
            envs,
            spec,
        })
    }

    /// The envs.
    pub(crate) fn envs(&self) -> &VecEnv {
        &self.envs
    }

    /// The spaces and configuration sent to the learner.
    pub(crate) fn spec(&self) -> &EnvSpec {
        &self.spec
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
            (Some(seed), _) => self.envs.reset_all(Some(seed)),
            (None, Some(first)) => self.envs.reset_at_episodes(&first),
            (None, None) => self.envs.reset_all(None),
        }?;
        Ok(ObservationBatch {
            session_id: self.session_id,
            num_envs: self.reply.num_envs,
            obs: self.envs.obs().to_vec(),
            maps: self.envs.maps().to_vec(),
        })
    }

    /// Steps every env with the actions of the encoded `StepRequest` in `payload`, which
    /// arrived on the key of session `key_session`; returns the encoded `StepReply`.
    pub(crate) fn step(&mut self, key_session: u64, payload: &[u8]) -> Result<&[u8], StepRejection> {
        let request: StepRequest = decode(payload)?;
        self.check(key_session, &request)?;
        self.last_seq = request.seq;
        self.first_episodes = None;
        let started = Instant::now();
        self.envs.step(&request.actions).map_err(StepRejection::Sim)?;
        let step_time_us = u32::try_from(started.elapsed().as_micros()).unwrap_or(u32::MAX);
        self.fill_reply(request.seq, step_time_us);
        encode_into(&self.reply, &mut self.buf);
        Ok(&self.buf)
    }

    fn check(&self, key_session: u64, request: &StepRequest) -> Result<(), StepRejection> {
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
        let (envs, dims) = (self.envs.num_envs(), self.envs.action_dim());
        if request.actions.len() != envs * dims {
            return Err(StepRejection::ActionCount {
                expected: envs * dims,
                envs,
                dims,
                got: request.actions.len(),
            });
        }
        match request.actions.iter().position(|a| !a.is_finite()) {
            Some(i) => Err(StepRejection::NonFinite {
                slot: i / dims,
                index: i % dims,
            }),
            None => Ok(()),
        }
    }

    /// Copies the outputs of the last step into the reused reply.
    fn fill_reply(&mut self, seq: u64, step_time_us: u32) {
        let (reply, envs) = (&mut self.reply, &self.envs);
        reply.seq = seq;
        reply.step_time_us = step_time_us;
        refill(&mut reply.rewards, envs.rewards());
        reply.terminated.clear();
        reply
            .terminated
            .extend(envs.terminated().iter().map(|&t| u8::from(t)));
        reply.truncated.clear();
        reply
            .truncated
            .extend(envs.truncated().iter().map(|&t| u8::from(t)));
        reply.episodes.clear();
        reply.episodes.extend(envs.finished().iter().map(episode_end));
        refill(&mut reply.terminal_obs, envs.terminal_obs());
        refill(&mut reply.terminal_maps, envs.terminal_maps());
        refill(&mut reply.obs, envs.obs());
        refill(&mut reply.maps, envs.maps());
    }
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
    use super::*;
    use lookout_proto::{encode, ErrorCode};

    pub(crate) fn open_request(session_id: u64, envs: u32, overrides: &str) -> OpenRequest {
        OpenRequest {
            learner_id: "l".into(),
            session_id,
            preset: "pattern_base".into(),
            config_overrides: overrides.into(),
            profile: "default".into(),
            run_seed: 5,
            env_indices: (0..envs).collect(),
            first_episodes: vec![],
        }
    }

    pub(crate) fn pool() -> Arc<ThreadPool> {
        Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap())
    }

    pub(crate) fn session(envs: u32, overrides: &str) -> Session {
        let request = open_request(1, envs, overrides);
        let (cfg, profile) = resolve_config(&request, &[]).unwrap();
        Session::new(&request, cfg, profile, &pool(), 0).unwrap()
    }

    fn step_bytes(seq: u64, actions: Vec<f32>) -> Vec<u8> {
        encode(&StepRequest {
            session_id: 1,
            seq,
            actions,
        })
    }

    #[test]
    fn a_step_reply_matches_an_in_process_vec_env() {
        let mut s = session(2, "episode_steps = 3\n");
        let first = s.reset(None, "{}").unwrap();
        let cfg = Arc::new(
            resolve_config(&open_request(1, 2, "episode_steps = 3\n"), &[])
                .unwrap()
                .0,
        );
        let mut local = VecEnv::new(cfg, 5, &[0, 1]).unwrap();
        assert_eq!(first.obs, local.obs());
        for seq in 1..=3 {
            let bytes = s.step(1, &step_bytes(seq, vec![0.25; 8])).unwrap().to_vec();
            local.step(&[0.25; 8]).unwrap();
            let reply: StepReply = decode(&bytes).unwrap();
            assert_eq!((reply.seq, reply.obs.as_slice()), (seq, local.obs()));
            assert_eq!(reply.rewards, local.rewards());
            assert_eq!(reply.episodes.len(), local.finished().len());
            assert_eq!(reply.terminal_obs, local.terminal_obs());
        }
    }

    #[test]
    fn bad_steps_are_rejected_with_a_reason() {
        let mut s = session(2, "");
        let codes = |s: &mut Session, key, bytes: Vec<u8>| s.step(key, &bytes).unwrap_err().code();
        assert_eq!(codes(&mut s, 1, vec![1, 2, 3]), ErrorCode::BadRequest);
        let wrong_count = s.step(1, &step_bytes(1, vec![0.0; 3])).unwrap_err();
        assert_eq!(wrong_count.to_string(), "expected 8 actions (2 envs x 4), got 3");
        let mut nan = vec![0.0; 8];
        nan[5] = f32::NAN;
        let err = s.step(1, &step_bytes(1, nan)).unwrap_err();
        assert!(
            matches!(err, StepRejection::NonFinite { slot: 1, index: 1 }),
            "{err}"
        );
        assert!(matches!(
            s.step(2, &step_bytes(1, vec![0.0; 8])).unwrap_err(),
            StepRejection::SessionMismatch { key: 2, body: 1 }
        ));
        s.step(1, &step_bytes(5, vec![0.0; 8])).unwrap();
        let stale = s.step(1, &step_bytes(5, vec![0.0; 8])).unwrap_err();
        assert!(
            matches!(stale, StepRejection::Stale { seq: 5, last: 5 }),
            "{stale}"
        );
    }

    #[test]
    fn first_reset_starts_the_requested_episodes() {
        let mut request = open_request(1, 2, "");
        request.first_episodes = vec![3, 0];
        let (cfg, profile) = resolve_config(&request, &[]).unwrap();
        let mut s = Session::new(&request, cfg, profile, &pool(), 0).unwrap();
        s.reset(None, "").unwrap();
        assert_eq!(s.envs().env(0).episode_index(), 3);
        s.reset(None, "").unwrap();
        assert_eq!(s.envs().env(0).episode_index(), 4);
        s.reset(Some(9), "").unwrap();
        assert_eq!(s.envs().env(0).episode_index(), 0);
        request.first_episodes = vec![1];
        let (cfg, profile) = resolve_config(&request, &[]).unwrap();
        assert!(matches!(
            Session::new(&request, cfg, profile, &pool(), 0),
            Err(RequestError::FirstEpisodes { got: 1, envs: 2 })
        ));
    }

    #[test]
    fn configuration_errors_name_the_problem() {
        let mut request = open_request(1, 1, "[reward]\nball_visble = 1.0\n");
        let err = resolve_config(&request, &[]).unwrap_err();
        assert_eq!(err.code(), ErrorCode::InvalidConfig);
        assert!(err.to_string().contains("reward.ball_visble"), "{err}");
        request.config_overrides.clear();
        request.preset = "nope".into();
        assert_eq!(
            resolve_config(&request, &[]).unwrap_err().code(),
            ErrorCode::UnknownPreset
        );
        request.preset = "pattern_base".into();
        request.profile = "weird".into();
        assert_eq!(
            resolve_config(&request, &[]).unwrap_err().code(),
            ErrorCode::InvalidConfig
        );
    }

    #[test]
    fn game_logs_load_only_from_allowed_directories() {
        let dir = std::env::temp_dir().join(format!("lookout-logs-{}", std::process::id()));
        let allowed = dir.join("allowed");
        std::fs::create_dir_all(&allowed).unwrap();
        for file in [
            allowed.join("game.json"),
            allowed.join("game.x3d"),
            dir.join("secret.json"),
            dir.join("secret.x3d"),
        ] {
            std::fs::write(file, "{}").unwrap();
        }
        let allowed_dirs = [allowed.canonicalize().unwrap()];
        let names = |base: &Path| format!("[motion]\ngame_logs = [{:?}]\n", base.display().to_string());
        let inside = open_request(1, 1, &names(&allowed.join("game")));
        let escaping = open_request(1, 1, &names(&allowed.join("../secret")));
        let refused = resolve_config(&inside, &[]).unwrap_err().to_string();
        assert!(refused.contains("--game-log-dir"), "{refused}");
        let (cfg, _) = resolve_config(&inside, &allowed_dirs).unwrap();
        assert_eq!(cfg.motion.game_logs, [allowed.join("game")]);
        let outside = resolve_config(&escaping, &allowed_dirs).unwrap_err().to_string();
        assert!(outside.contains("outside the directories"), "{outside}");
        let missing = resolve_config(&open_request(1, 1, &names(&allowed.join("nope"))), &allowed_dirs);
        assert!(missing.unwrap_err().to_string().contains("nope.x3d"));
        std::fs::remove_dir_all(dir).unwrap();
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
