//! The client's Zenoh requests: worker discovery, info and control queries with a timeout,
//! both reply arms handled and every failure turned into a [`ClientError`] naming the worker.
//! A request on a session goes sealed with the session's key, and only a reply sealed with
//! it and the request's seq counts: others (a forger answering on the worker's key) are
//! skipped.

use std::time::{Duration, Instant};

use lookout_proto::{
    decode, encode, keyexpr, ControlReply, ControlRequest, DecodeError, Handshake, SessionKey,
    WorkerInfo,
};
use zenoh::handlers::FifoChannelHandler;
use zenoh::query::{ConsolidationMode, Reply};
use zenoh::{Session, Wait};

use crate::error::ClientError;

/// What every request of one learner needs: the Zenoh session, namespace, learner id, timeout.
#[derive(Clone)]
pub(crate) struct Link {
    pub(crate) session: Session,
    pub(crate) namespace: String,
    pub(crate) learner_id: String,
    pub(crate) timeout: Duration,
}

/// The name of a reply variant, for error messages.
pub(crate) fn reply_name(reply: &ControlReply) -> &'static str {
    match reply {
        ControlReply::Opened(_) => "Opened",
        ControlReply::Reset(_) => "Reset",
        ControlReply::Closed => "Closed",
        ControlReply::Attr(_) => "Attr",
        ControlReply::AttrSet => "AttrSet",
        ControlReply::Rendered(_) => "Rendered",
        ControlReply::Error(_) => "Error",
        ControlReply::Evaluated(_) => "Evaluated",
    }
}

/// The `Opened` reply in `bytes` with its session's key, when sealed with the key that
/// `handshake` and the reply's worker share make, at control seq 0; else `None` (skipped).
fn opened(bytes: &[u8], handshake: &Handshake) -> Option<Result<(ControlReply, Option<SessionKey>), DecodeError>> {
    let (reply, _) = lookout_proto::decode_prefix::<ControlReply>(bytes).ok()?;
    let ControlReply::Opened(opened) = &reply else {
        return None;
    };
    let key = handshake.learner_key(&opened.worker_share).ok()?;
    match key.open(bytes) {
        Ok((_, 0)) => Some(Ok((reply, Some(key)))),
        _ => None,
    }
}

impl Link {
    /// The ids of the workers whose liveliness tokens are present now.
    pub(crate) fn worker_ids(&self) -> Result<Vec<String>, ClientError> {
        let key = keyexpr::worker_tokens(&self.namespace);
        let replies = self
            .session
            .liveliness()
            .get(&key)
            .timeout(self.timeout)
            .wait()
            .map_err(|e| ClientError::zenoh(format!("query the liveliness tokens {key}"), e))?;
        let mut ids = Vec::new();
        while let Ok(reply) = replies.recv() {
            if let Ok(sample) = reply.result() {
                if let Some(id) = keyexpr::parse_worker_token(&self.namespace, sample.key_expr().as_str()) {
                    ids.push(id.to_owned());
                }
            }
        }
        ids.sort();
        ids.dedup();
        Ok(ids)
    }

    /// Worker `worker`'s info.
    pub(crate) fn info(&self, worker: &str) -> Result<WorkerInfo, ClientError> {
        let key = keyexpr::worker_info(&self.namespace, worker);
        self.query(worker, "info query", &key, None, &|bytes| Some(decode(bytes)))
    }

    /// Sends `request` unsealed to `worker`'s control queryable and returns its reply as sent
    /// (an error reply included): for requests on no session, and tools that forge.
    pub(crate) fn control(
        &self,
        worker: &str,
        request: &ControlRequest,
    ) -> Result<ControlReply, ClientError> {
        let key = keyexpr::worker_control(&self.namespace, worker);
        self.query(worker, "control request", &key, Some(encode(request)), &|bytes| {
            Some(decode(bytes))
        })
    }

    /// Sends the `Open` request (which carries `handshake`'s share) and returns the reply
    /// with the session's key: an `Opened` reply counts only sealed with the key its share
    /// makes, and control seq 0; a refusal comes unsealed (there is no key yet).
    pub(crate) fn open(
        &self,
        worker: &str,
        request: &ControlRequest,
        handshake: Handshake,
    ) -> Result<(ControlReply, Option<SessionKey>), ClientError> {
        let key = keyexpr::worker_control(&self.namespace, worker);
        let accept = |bytes: &[u8]| match decode::<ControlReply>(bytes) {
            Ok(reply @ ControlReply::Error(_)) => Some(Ok((reply, None))),
            Ok(_) | Err(_) => opened(bytes, &handshake),
        };
        self.query(worker, "open request", &key, Some(encode(request)), &accept)
    }

    /// Sends `request` sealed with `session`'s key and control seq `seq`; returns the first
    /// reply sealed with the same (an error reply included).
    pub(crate) fn sealed_control(
        &self,
        worker: &str,
        request: &ControlRequest,
        session: &SessionKey,
        seq: u64,
    ) -> Result<ControlReply, ClientError> {
        let key = keyexpr::worker_control(&self.namespace, worker);
        let payload = session.sealed(&encode(request), seq);
        self.query(worker, "control request", &key, Some(payload), &|bytes| match session.open(bytes) {
            Ok((message, sealed_seq)) if sealed_seq == seq => Some(decode(message)),
            _ => None,
        })
    }

    /// Asks `key` and returns the first reply `accept` takes (`None`: not from the worker,
    /// skipped), or why none came.
    fn query<M>(
        &self,
        worker: &str,
        what: &'static str,
        key: &str,
        payload: Option<Vec<u8>>,
        accept: &dyn Fn(&[u8]) -> Option<Result<M, DecodeError>>,
    ) -> Result<M, ClientError> {
        let started = Instant::now();
        let mut get = self
            .session
            .get(key)
            .consolidation(ConsolidationMode::None)
            .timeout(self.timeout);
        if let Some(payload) = payload {
            get = get.payload(payload);
        }
        let replies: FifoChannelHandler<Reply> = get
            .wait()
            .map_err(|e| ClientError::zenoh(format!("send the {what} to {key}"), e))?;
        while let Ok(reply) = replies.recv() {
            let sample = match reply.result() {
                Ok(sample) => sample,
                Err(err) => {
                    return Err(ClientError::ReplyError {
                        worker: worker.to_owned(),
                        what,
                        message: String::from_utf8_lossy(&err.payload().to_bytes()).into_owned(),
                    })
                }
            };
            if let Some(decoded) = accept(&sample.payload().to_bytes()) {
                return decoded.map_err(|source| ClientError::Decode {
                    worker: worker.to_owned(),
                    what,
                    source,
                });
            }
        }
        Err(self.silence(worker, what, started))
    }

    /// The error for a query that ended without a reply: a timeout if it took that long.
    fn silence(&self, worker: &str, what: &'static str, started: Instant) -> ClientError {
        if started.elapsed() + Duration::from_millis(10) >= self.timeout {
            ClientError::Timeout {
                worker: worker.to_owned(),
                what,
                after: self.timeout,
            }
        } else {
            ClientError::NoReply {
                worker: worker.to_owned(),
                what,
                namespace: self.namespace.clone(),
            }
        }
    }
}
