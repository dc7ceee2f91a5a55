//! Presence: what a worker and a learner say about themselves (their info queryables' replies)
//! and a worker's shutdown notice.

use serde::{Deserialize, Serialize};

use crate::text;

/// What a worker says about itself: the reply of its info queryable
/// ([`keyexpr::worker_info`](crate::keyexpr::worker_info)). The learner places env slots by
/// `free_slots` and checks `protocol_version` before opening sessions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct WorkerInfo {
    /// The worker's id, the `<id>` of its keys (a valid key segment).
    #[serde(deserialize_with = "text::string")]
    pub worker_id: String,
    /// The worker's crate version, e.g. `"0.1.0"`.
    #[serde(deserialize_with = "text::string")]
    pub version: String,
    /// The [`PROTOCOL_VERSION`](crate::PROTOCOL_VERSION) the worker speaks.
    pub protocol_version: u16,
    /// Host name of the machine the worker runs on.
    #[serde(deserialize_with = "text::string")]
    pub host: String,
    /// CPU cores the worker steps envs on.
    pub cores: u32,
    /// Env slots the worker hosts in total.
    pub capacity: u32,
    /// Env slots not held by any session right now.
    pub free_slots: u32,
    /// Names of the presets an [`OpenRequest`](crate::OpenRequest) may ask for.
    #[serde(deserialize_with = "text::strings")]
    pub presets: Vec<String>,
    /// Names of the profiles an `OpenRequest` or `EvaluateRequest` may ask for (empty: the
    /// environment has no profiles).
    #[serde(deserialize_with = "text::strings")]
    pub profiles: Vec<String>,
    /// The profile a request with an empty `profile` gets: the one rule of which profile a
    /// learner trains and evaluates on unless told.
    #[serde(deserialize_with = "text::string")]
    pub default_profile: String,
    /// Names of the scripted policies an [`EvaluateRequest`](crate::EvaluateRequest) may play
    /// (empty: the environment has none).
    #[serde(deserialize_with = "text::strings")]
    pub scripted_policies: Vec<String>,
    /// Configuration overrides (TOML) a learner adds to the sessions and evaluate requests of
    /// an evaluation, so the environment measures what only evaluations need (empty: none).
    #[serde(deserialize_with = "text::string")]
    pub evaluation_overrides: String,
    /// Open sessions.
    pub sessions: u32,
    /// Env steps taken since the worker started (one vector step of K envs counts K).
    pub env_steps_total: u64,
    /// Recent throughput, env steps per second.
    pub env_steps_per_s: f64,
    /// Data-plane messages counted and dropped (malformed, wrong version, unknown session,
    /// out-of-order sequence number, wrong capability) since the worker started.
    pub dropped_messages: u64,
    /// Of those, step requests that carried the wrong capability for their session (sent by
    /// someone other than the session's owner).
    pub forged_messages: u64,
    /// Control requests refused (every error reply, `Busy` included) since the worker started.
    pub refused_requests: u64,
    /// Seconds since the worker started.
    pub uptime_s: f64,
}

/// What a learner says about itself: the reply of its info queryable
/// ([`keyexpr::learner_info`](crate::keyexpr::learner_info)), which `lookout status` shows.
/// Nothing depends on it for correctness; a learner of an older release has no such queryable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct LearnerInfo {
    /// The learner's id, the `<lid>` of its keys (a valid key segment).
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// The learner's package version, e.g. `"0.1.0"`.
    #[serde(deserialize_with = "text::string")]
    pub version: String,
    /// The [`PROTOCOL_VERSION`](crate::PROTOCOL_VERSION) the learner speaks.
    pub protocol_version: u16,
    /// Host name of the machine the learner runs on.
    #[serde(deserialize_with = "text::string")]
    pub host: String,
    /// Operating-system process id of the learner.
    pub pid: u32,
    /// The preset its envs run, as in [`OpenRequest::preset`](crate::OpenRequest::preset).
    #[serde(deserialize_with = "text::string")]
    pub preset: String,
    /// Envs in the learner's vector.
    pub num_envs: u32,
    /// Its open sessions, one entry per session (a worker may host several).
    pub sessions: Vec<LearnerSession>,
    /// Env steps taken since the learner started (one vector step of N envs counts N).
    pub env_steps_total: u64,
    /// Recent throughput, env steps per second (over the last few seconds).
    pub env_steps_per_s: f64,
    /// Step replies counted and dropped (malformed, late, duplicate) since the learner started.
    pub dropped_messages: u64,
    /// Times a worker hosting sessions of the learner was lost (a worker lost twice counts
    /// twice).
    pub lost_workers: u64,
    /// Envs moved to another worker by rebalancing since the learner started.
    pub moved_envs: u64,
    /// Seconds since the learner started.
    pub uptime_s: f64,
}

/// One open session of a learner, as its [`LearnerInfo`] lists it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct LearnerSession {
    /// The worker hosting the session.
    #[serde(deserialize_with = "text::string")]
    pub worker_id: String,
    /// The session's id, as in the session's keys.
    pub session_id: u64,
    /// Env slots the session holds on that worker.
    pub envs: u32,
}

/// A worker shutting down (SIGTERM/SIGINT), published on
/// [`keyexpr::worker_goodbye`](crate::keyexpr::worker_goodbye) before its liveliness token is
/// withdrawn, so learners reopen its sessions elsewhere without waiting for a timeout.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(
    feature = "python",
    pyo3::pyclass(
        module = "lookout._wire",
        frozen,
        eq,
        get_all,
        new = "from_fields",
        from_py_object
    )
)]
pub struct Goodbye {
    /// The departing worker's id.
    #[serde(deserialize_with = "text::string")]
    pub worker_id: String,
    /// Why it leaves, for logs (e.g. `"SIGTERM"`).
    #[serde(deserialize_with = "text::string")]
    pub reason: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode};

    #[test]
    fn worker_info_round_trips() {
        let info = WorkerInfo {
            worker_id: "w".into(),
            version: "0.1.0".into(),
            protocol_version: 1,
            host: "h".into(),
            cores: 2,
            capacity: 8,
            free_slots: 3,
            presets: vec!["a".into(), "b".into()],
            profiles: vec!["p".into()],
            default_profile: "p".into(),
            scripted_policies: vec![],
            evaluation_overrides: String::new(),
            sessions: 1,
            env_steps_total: 10,
            env_steps_per_s: 2.5,
            dropped_messages: 0,
            forged_messages: 0,
            refused_requests: 0,
            uptime_s: 1.0,
        };
        assert_eq!(decode::<WorkerInfo>(&encode(&info)), Ok(info));
    }

    #[test]
    fn learner_info_round_trips() {
        let info = LearnerInfo {
            learner_id: "l".into(),
            version: "0.1.0".into(),
            protocol_version: 1,
            host: "h".into(),
            pid: 7,
            preset: "fast".into(),
            num_envs: 3,
            sessions: vec![LearnerSession {
                worker_id: "w".into(),
                session_id: 1,
                envs: 3,
            }],
            env_steps_total: 30,
            env_steps_per_s: 1.5,
            dropped_messages: 0,
            lost_workers: 1,
            moved_envs: 2,
            uptime_s: 4.0,
        };
        assert_eq!(decode::<LearnerInfo>(&encode(&info)), Ok(info));
    }

    #[test]
    fn goodbye_round_trips() {
        let bye = Goodbye {
            worker_id: "w".into(),
            reason: "SIGTERM".into(),
        };
        assert_eq!(decode::<Goodbye>(&encode(&bye)), Ok(bye));
    }
}
