//! `lookout-client`: a Rust learner-side client of `lookout-worker`s (discover workers, open
//! sessions, step them) and the load generator built on it. It is for tests and tools that
//! drive workers from Rust: the wire tests and `lookout-worker loadgen`; the Python learner
//! speaks the same protocol (`lookout_proto`). The worker daemon itself is `lookout-worker`.
//!
//! A [`Client`] is one learner: it declares the learner's liveliness token (workers free its
//! sessions when the token goes), finds workers by their tokens and info queryables, and opens
//! [`RemoteSession`]s. Calls block (Zenoh's `Wait`), each bounded by the client's timeout, and
//! every failure is a [`ClientError`] naming the worker.
//!
//! # Layout
//! - [`Client`], [`OpenParams`] (this file); `link`: the Zenoh queries behind them.
//! - [`RemoteSession`] (`remote`): reset, step (pub/sub with `seq`), attributes, render, close.
//! - [`ClientError`] (`error`); [`loadgen`]: the load generator; [`cli`]: its command line
//!   ([`LoadgenArgs`](cli::LoadgenArgs)), which worker binaries add as their `loadgen` tool.
//!
//! # Example
//! ```no_run
//! use lookout_client::{Client, OpenParams};
//!
//! let client = Client::connect(zenoh::Config::default(), "default", "learner-1")?;
//! let workers = client.wait_for_workers(1, std::time::Duration::from_secs(5))?;
//! let mut session = client.open(&workers[0].worker_id, OpenParams::new("pattern_base", 0..8))?;
//! session.reset(None)?;
//! let reply = session.step(&[0.0; 8 * 4])?;
//! assert_eq!(reply.rewards.len(), 8);
//! session.close()?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod cli;
mod error;
mod link;
pub mod loadgen;
mod remote;

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use lookout_proto::{keyexpr, validate_segment, ControlReply, ControlRequest, Handshake, OpenRequest, WorkerInfo};
use zenoh::liveliness::LivelinessToken;
use zenoh::{Config, Session, Wait};

use self::link::{reply_name, Link};
use self::remote::Channels;
pub use self::{error::ClientError, remote::RemoteSession};

/// How long a request waits for its reply unless [`Client::with_timeout`] says otherwise.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(5);

/// How often [`Client::wait_for_workers`] looks again.
const DISCOVERY_RETRY: Duration = Duration::from_millis(100);

/// What a session runs: preset, overrides, profile, seed, and which envs of the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OpenParams {
    /// Preset name, e.g. `pattern_base`.
    pub preset: String,
    /// TOML merged over the preset, e.g. `"episode_steps = 20\n"`; empty for none.
    pub config_overrides: String,
    /// `"default"` or `"reference"`.
    pub profile: String,
    /// The run seed.
    pub run_seed: u64,
    /// The global index of each slot's env.
    pub env_indices: Vec<u32>,
    /// Episode each slot starts at on the first reset; empty for all 0.
    pub first_episodes: Vec<u64>,
}

impl OpenParams {
    /// Envs `env_indices` of `preset`, default profile, seed 0, no overrides.
    pub fn new(preset: &str, env_indices: impl IntoIterator<Item = u32>) -> OpenParams {
        OpenParams {
            preset: preset.to_owned(),
            config_overrides: String::new(),
            profile: "default".to_owned(),
            run_seed: 0,
            env_indices: env_indices.into_iter().collect(),
            first_episodes: Vec::new(),
        }
    }
}

/// One learner's connection to the workers of a namespace.
pub struct Client {
    link: Link,
    next_session: AtomicU64,
    _token: LivelinessToken,
}

impl Client {
    /// Opens a Zenoh session with `config` and joins `namespace` as `learner_id`.
    pub fn connect(config: Config, namespace: &str, learner_id: &str) -> Result<Client, ClientError> {
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| ClientError::zenoh("open a session", e))?;
        Client::new(session, namespace, learner_id)
    }

    /// Joins `namespace` as `learner_id` on an open Zenoh session: declares the learner's
    /// liveliness token.
    pub fn new(session: Session, namespace: &str, learner_id: &str) -> Result<Client, ClientError> {
        validate_segment(namespace)?;
        validate_segment(learner_id)?;
        let key = keyexpr::learner_token(namespace, learner_id);
        let token = session
            .liveliness()
            .declare_token(&key)
            .wait()
            .map_err(|e| ClientError::zenoh(format!("declare the liveliness token {key}"), e))?;
        Ok(Client {
            link: Link {
                session,
                namespace: namespace.to_owned(),
                learner_id: learner_id.to_owned(),
                timeout: DEFAULT_TIMEOUT,
            },
            next_session: AtomicU64::new(1),
            _token: token,
        })
    }

    /// The same client with requests bounded by `timeout` (sessions opened later inherit it).
    pub fn with_timeout(mut self, timeout: Duration) -> Client {
        self.link.timeout = timeout;
        self
    }

    /// The Zenoh session.
    pub fn session(&self) -> &Session {
        &self.link.session
    }

    /// The namespace.
    pub fn namespace(&self) -> &str {
        &self.link.namespace
    }

    /// The learner id.
    pub fn learner_id(&self) -> &str {
        &self.link.learner_id
    }

    /// The ids of the workers present now (by liveliness token), sorted.
    pub fn worker_ids(&self) -> Result<Vec<String>, ClientError> {
        self.link.worker_ids()
    }

    /// Worker `worker`'s info.
    pub fn info(&self, worker: &str) -> Result<WorkerInfo, ClientError> {
        self.link.info(worker)
    }

    /// The info of every worker present now; workers that do not answer are left out.
    pub fn discover(&self) -> Result<Vec<WorkerInfo>, ClientError> {
        Ok(self
            .worker_ids()?
            .iter()
            .filter_map(|id| self.info(id).ok())
            .collect())
    }

    /// Looks for workers until at least `wanted` answer or `within` has passed.
    pub fn wait_for_workers(&self, wanted: usize, within: Duration) -> Result<Vec<WorkerInfo>, ClientError> {
        let started = Instant::now();
        loop {
            let found = self.discover()?;
            if found.len() >= wanted {
                return Ok(found);
            }
            if started.elapsed() >= within {
                return Err(ClientError::NotEnoughWorkers {
                    wanted,
                    found: found.len(),
                    namespace: self.link.namespace.clone(),
                    after: started.elapsed(),
                });
            }
            std::thread::sleep(DISCOVERY_RETRY);
        }
    }

    /// Sends any control request to `worker` and returns the reply as sent, an error reply
    /// included (for tests and tools; sessions have typed methods).
    pub fn control(&self, worker: &str, request: &ControlRequest) -> Result<ControlReply, ClientError> {
        self.link.control(worker, request)
    }

    /// Opens a session of `params.env_indices.len()` envs on `worker`, under the next session
    /// id of this client.
    pub fn open(&self, worker: &str, params: OpenParams) -> Result<RemoteSession, ClientError> {
        let session_id = self.next_session.fetch_add(1, Ordering::Relaxed);
        let handshake = Handshake::new().map_err(|err| ClientError::Handshake(err.to_string()))?;
        let num_envs = params.env_indices.len();
        let request = ControlRequest::Open(OpenRequest {
            learner_id: self.link.learner_id.clone(),
            session_id,
            preset: params.preset,
            config_overrides: params.config_overrides,
            profile: params.profile,
            run_seed: params.run_seed,
            env_indices: params.env_indices,
            first_episodes: params.first_episodes,
            learner_share: handshake.share(),
        });
        let channels = Channels::declare(&self.link, worker, session_id)?;
        match self.link.open(worker, &request, handshake)? {
            (ControlReply::Opened(opened), Some(key)) => Ok(RemoteSession::new(
                self.link.clone(),
                worker,
                (session_id, opened.capability, key),
                num_envs,
                opened.spec,
                channels,
            )),
            (ControlReply::Error(err), _) => Err(ClientError::Refused {
                worker: worker.to_owned(),
                what: "open",
                code: err.code,
                message: err.message,
            }),
            (other, _) => Err(ClientError::Unexpected {
                worker: worker.to_owned(),
                what: "open",
                expected: "Opened",
                got: reply_name(&other),
            }),
        }
    }
}
