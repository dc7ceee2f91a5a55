//! The client's Zenoh requests: worker discovery, info and control queries with a timeout,
//! both reply arms handled and every failure turned into a [`ClientError`] naming the worker.

use std::time::{Duration, Instant};

use lookout_proto::{decode, encode, keyexpr, ControlReply, ControlRequest, Message, WorkerInfo};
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
        self.query(worker, "info query", &key, None)
    }

    /// Sends `request` to `worker`'s control queryable and returns its reply as sent (an
    /// error reply included).
    pub(crate) fn control(
        &self,
        worker: &str,
        request: &ControlRequest,
    ) -> Result<ControlReply, ClientError> {
        let key = keyexpr::worker_control(&self.namespace, worker);
        self.query(worker, "control request", &key, Some(encode(request)))
    }

    fn query<M: Message>(
        &self,
        worker: &str,
        what: &'static str,
        key: &str,
        payload: Option<Vec<u8>>,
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
        let Ok(reply) = replies.recv() else {
            return Err(self.silence(worker, what, started));
        };
        match reply.result() {
            Ok(sample) => decode(&sample.payload().to_bytes()).map_err(|source| ClientError::Decode {
                worker: worker.to_owned(),
                what,
                source,
            }),
            Err(err) => Err(ClientError::ReplyError {
                worker: worker.to_owned(),
                what,
                message: String::from_utf8_lossy(&err.payload().to_bytes()).into_owned(),
            }),
        }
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
