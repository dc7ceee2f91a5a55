//! [`RemoteSession`]: K env slots on one worker, driven from this process.
//!
//! Steps are pub/sub: [`send_step`](RemoteSession::send_step) publishes a `StepRequest` with
//! the next `seq`, [`recv_step`](RemoteSession::recv_step) waits for the `StepReply` (or
//! `StepError`) of that `seq`, skipping anything older. Splitting the two lets a caller step
//! sessions on several workers at once. Everything is sealed with the session's key; a
//! message that does not open with it (another peer's, or a replay) is skipped.

use std::cell::Cell;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError};
use std::time::Instant;

use lookout_proto::{
    decode, encode_into, keyexpr, Capability, CloseRequest, ControlReply, ControlRequest, EnvSpec, GetAttrRequest,
    ObservationBatch, RenderReply, RenderRequest, ResetRequest, SessionKey, SetAttrRequest, StepError,
    StepReply, StepRequest,
};
use zenoh::bytes::ZBytes;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::sample::Sample;
use zenoh::Wait;

use crate::error::ClientError;
use crate::link::{reply_name, Link};

/// A message on one of the session's reply keys.
enum Incoming {
    Reply(ZBytes),
    Error(ZBytes),
}

/// The keys a session's steps travel on, declared before the session is opened so the worker
/// knows the subscribers before the first reply.
pub(crate) struct Channels {
    publisher: Publisher<'static>,
    incoming: Receiver<Incoming>,
    _results: Subscriber<()>,
    _errors: Subscriber<()>,
}

impl Channels {
    /// Subscribes to the results and errors of (`worker`, this learner, `session_id`) and
    /// declares the publisher of its actions.
    pub(crate) fn declare(link: &Link, worker: &str, session_id: u64) -> Result<Channels, ClientError> {
        let (ns, lid) = (&link.namespace, &link.learner_id);
        let (tx, incoming) = mpsc::channel();
        let subscribe = |key: String, wrap: fn(ZBytes) -> Incoming| {
            let tx = tx.clone();
            link.session
                .declare_subscriber(&key)
                .callback(move |sample: Sample| {
                    // The receiver is gone only once the session is dropped.
                    let _ = tx.send(wrap(sample.payload().clone()));
                })
                .wait()
                .map_err(|e| ClientError::zenoh(format!("subscribe to {key}"), e))
        };
        let results = subscribe(
            keyexpr::step_results(ns, worker, lid, session_id),
            Incoming::Reply,
        )?;
        let errors = subscribe(keyexpr::step_errors(ns, worker, lid, session_id), Incoming::Error)?;
        let actions_key = keyexpr::step_actions(ns, worker, lid, session_id);
        let publisher = link
            .session
            .declare_publisher(actions_key.clone())
            .wait()
            .map_err(|e| ClientError::zenoh(format!("declare the publisher on {actions_key}"), e))?;
        Ok(Channels {
            publisher,
            incoming,
            _results: results,
            _errors: errors,
        })
    }
}

/// An open session on a worker. Close it with [`close`](Self::close); a session that is only
/// dropped stays open until the worker sees this learner's liveliness token go.
pub struct RemoteSession {
    link: Link,
    worker: String,
    session_id: u64,
    capability: Capability,
    key: SessionKey,
    /// The control seq of the last control request on the session (0: the `Open`).
    control_seq: Cell<u64>,
    num_envs: usize,
    spec: EnvSpec,
    request: StepRequest,
    buf: Vec<u8>,
    channels: Channels,
}

impl RemoteSession {
    /// The session `session_id` of `num_envs` envs the worker opened with `spec`, named by
    /// `capability`, keyed by `key`.
    pub(crate) fn new(
        link: Link,
        worker: &str,
        (session_id, capability, key): (u64, Capability, SessionKey),
        num_envs: usize,
        spec: EnvSpec,
        channels: Channels,
    ) -> RemoteSession {
        RemoteSession {
            worker: worker.to_owned(),
            session_id,
            capability,
            key,
            control_seq: Cell::new(0),
            num_envs,
            spec,
            request: StepRequest {
                session_id,
                seq: 0,
                capability,
                actions: Vec::new(),
            },
            buf: Vec::new(),
            channels,
            link,
        }
    }

    /// The worker hosting the session.
    pub fn worker(&self) -> &str {
        &self.worker
    }

    /// The session id.
    pub fn session_id(&self) -> u64 {
        self.session_id
    }

    /// The capability the worker returned for the session (every request on it carries it).
    pub fn capability(&self) -> Capability {
        self.capability
    }

    /// The session's spaces, as the worker sent them.
    pub fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    /// Envs in the session.
    pub fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Starts a new episode in every env (`reseed` restarts every stream of a new run seed at
    /// episode 0) and returns the first observations.
    pub fn reset(&mut self, reseed: Option<u64>) -> Result<ObservationBatch, ClientError> {
        let request = ControlRequest::Reset(ResetRequest {
            learner_id: self.link.learner_id.clone(),
            session_id: self.session_id,
            capability: self.capability,
            reseed,
            options_json: String::new(),
        });
        match self.control("reset", &request)? {
            ControlReply::Reset(batch) => Ok(batch),
            other => Err(self.unexpected("reset", "Reset", &other)),
        }
    }

    /// One vector step: [`send_step`](Self::send_step) then [`recv_step`](Self::recv_step).
    pub fn step(&mut self, actions: &[f32]) -> Result<StepReply, ClientError> {
        self.send_step(actions)?;
        self.recv_step()
    }

    /// Publishes `actions` (`num_envs x action_dim`) with the next seq; returns the seq.
    /// Anything still queued from earlier steps is discarded first.
    pub fn send_step(&mut self, actions: &[f32]) -> Result<u64, ClientError> {
        while self.channels.incoming.try_recv().is_ok() {}
        self.request.seq += 1;
        self.request.actions.clear();
        self.request.actions.extend_from_slice(actions);
        encode_into(&self.request, &mut self.buf);
        self.key.seal(&mut self.buf, self.request.seq);
        self.channels
            .publisher
            .put(self.buf.as_slice())
            .wait()
            .map_err(|e| {
                ClientError::zenoh(format!("publish on {}", self.channels.publisher.key_expr()), e)
            })?;
        Ok(self.request.seq)
    }

    /// Waits (up to the client's timeout) for the reply to the last [`send_step`](Self::send_step);
    /// replies and errors of other seqs are skipped, a `StepError` for this one is
    /// [`ClientError::Refused`].
    pub fn recv_step(&mut self) -> Result<StepReply, ClientError> {
        let deadline = Instant::now() + self.link.timeout;
        loop {
            let wait = deadline.saturating_duration_since(Instant::now());
            let incoming = match self.channels.incoming.recv_timeout(wait) {
                Ok(incoming) => incoming,
                Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => {
                    return Err(ClientError::Timeout {
                        worker: self.worker.clone(),
                        what: "step request",
                        after: self.link.timeout,
                    })
                }
            };
            let (Incoming::Reply(bytes) | Incoming::Error(bytes)) = &incoming;
            let bytes = bytes.to_bytes();
            let Some(message) = self.opened(&bytes) else {
                continue;
            };
            match incoming {
                Incoming::Reply(_) => {
                    let reply: StepReply = self.decode("step reply", message)?;
                    if reply.seq == self.request.seq {
                        return Ok(reply);
                    }
                }
                Incoming::Error(_) => {
                    let error: StepError = self.decode("step error", message)?;
                    if error.seq == self.request.seq {
                        return Err(ClientError::Refused {
                            worker: self.worker.clone(),
                            what: "step request",
                            code: error.code,
                            message: error.message,
                        });
                    }
                }
            }
        }
    }

    /// Attribute `name` of the given slots (empty = all), one JSON value each.
    pub fn get_attr(&self, name: &str, slots: &[u32]) -> Result<Vec<String>, ClientError> {
        let request = ControlRequest::GetAttr(GetAttrRequest {
            learner_id: self.link.learner_id.clone(),
            session_id: self.session_id,
            capability: self.capability,
            name: name.to_owned(),
            slots: slots.to_vec(),
        });
        match self.control("get_attr", &request)? {
            ControlReply::Attr(attr) => Ok(attr.values_json),
            other => Err(self.unexpected("get_attr", "Attr", &other)),
        }
    }

    /// Sets user attribute `name` of the given slots (empty = all) to the JSON `value_json`.
    pub fn set_attr(&self, name: &str, value_json: &str, slots: &[u32]) -> Result<(), ClientError> {
        let request = ControlRequest::SetAttr(SetAttrRequest {
            learner_id: self.link.learner_id.clone(),
            session_id: self.session_id,
            capability: self.capability,
            name: name.to_owned(),
            value_json: value_json.to_owned(),
            slots: slots.to_vec(),
        });
        match self.control("set_attr", &request)? {
            ControlReply::AttrSet => Ok(()),
            other => Err(self.unexpected("set_attr", "AttrSet", &other)),
        }
    }

    /// RGB frames of the given slots (empty = all) at `px_per_m`.
    pub fn render(&self, slots: &[u32], px_per_m: u32) -> Result<RenderReply, ClientError> {
        let request = ControlRequest::Render(RenderRequest {
            learner_id: self.link.learner_id.clone(),
            session_id: self.session_id,
            capability: self.capability,
            slots: slots.to_vec(),
            px_per_m,
        });
        match self.control("render", &request)? {
            ControlReply::Rendered(frames) => Ok(frames),
            other => Err(self.unexpected("render", "Rendered", &other)),
        }
    }

    /// Closes the session; the worker frees its slots.
    pub fn close(self) -> Result<(), ClientError> {
        let request = ControlRequest::Close(CloseRequest {
            learner_id: self.link.learner_id.clone(),
            session_id: self.session_id,
            capability: self.capability,
        });
        match self.control("close", &request)? {
            ControlReply::Closed => Ok(()),
            other => Err(self.unexpected("close", "Closed", &other)),
        }
    }

    /// The message inside `bytes` when it is sealed with the session's key and the seq of the
    /// last step request; else `None` (another peer's, or a replay).
    fn opened<'a>(&self, bytes: &'a [u8]) -> Option<&'a [u8]> {
        match self.key.open(bytes) {
            Ok((message, seq)) if seq == self.request.seq => Some(message),
            _ => None,
        }
    }

    /// Sends a control request sealed with the next control seq; an error reply becomes
    /// [`ClientError::Refused`].
    fn control(&self, what: &'static str, request: &ControlRequest) -> Result<ControlReply, ClientError> {
        self.control_seq.set(self.control_seq.get() + 1);
        let seq = self.control_seq.get();
        match self.link.sealed_control(&self.worker, request, &self.key, seq)? {
            ControlReply::Error(err) => Err(ClientError::Refused {
                worker: self.worker.clone(),
                what,
                code: err.code,
                message: err.message,
            }),
            reply => Ok(reply),
        }
    }

    fn unexpected(&self, what: &'static str, expected: &'static str, got: &ControlReply) -> ClientError {
        ClientError::Unexpected {
            worker: self.worker.clone(),
            what,
            expected,
            got: reply_name(got),
        }
    }

    fn decode<M: lookout_proto::Message>(&self, what: &'static str, bytes: &[u8]) -> Result<M, ClientError> {
        decode(bytes).map_err(|source| ClientError::Decode {
            worker: self.worker.clone(),
            what,
            source,
        })
    }
}
