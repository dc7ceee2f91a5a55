//! Control-plane requests: queries to a worker's control queryable
//! ([`keyexpr::worker_control`](crate::keyexpr::worker_control)). Each is answered by one
//! [`ControlReply`](crate::ControlReply), an error included, never by silence.

use serde::{Deserialize, Serialize};

use crate::seal::KeyShare;
use crate::text;

/// A control-plane request. Wire: `u32` variant index (Open 0, Reset 1, Close 2, GetAttr 3,
/// SetAttr 4, Render 5, Evaluate 6), then the request struct.
///
/// A session on a worker is owned by (`learner_id`, `session_id`) and named by the
/// [`Capability`] its `Open` returned: every request on a session carries all three, and a
/// worker answers a request for a session that is not open, or with another capability,
/// with `ErrorCode::UnknownSession`. Every request but `Open` and `Evaluate` travels sealed
/// with the session's key and the next control sequence number (module `seal`), and so does
/// its reply; one whose seal fails is counted as forged and answered unsealed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum ControlRequest {
    /// Open a session; answered by `ControlReply::Opened`.
    Open(OpenRequest),
    /// Reset every env of a session; answered by `ControlReply::Reset`.
    Reset(ResetRequest),
    /// Close a session and free its slots; answered by `ControlReply::Closed`.
    Close(CloseRequest),
    /// Read an attribute of some envs; answered by `ControlReply::Attr`.
    GetAttr(GetAttrRequest),
    /// Write an attribute of some envs; answered by `ControlReply::AttrSet`.
    SetAttr(SetAttrRequest),
    /// Render some envs; answered by `ControlReply::Rendered`.
    Render(RenderRequest),
    /// Play seeded games with one of the env's scripted policies on the worker; answered by
    /// `ControlReply::Evaluated`.
    Evaluate(EvaluateRequest),
}

impl ControlRequest {
    /// The learner that owns (or, for `Open`, will own) the session.
    pub fn learner_id(&self) -> &str {
        match self {
            ControlRequest::Open(r) => &r.learner_id,
            ControlRequest::Reset(r) => &r.learner_id,
            ControlRequest::Close(r) => &r.learner_id,
            ControlRequest::GetAttr(r) => &r.learner_id,
            ControlRequest::SetAttr(r) => &r.learner_id,
            ControlRequest::Render(r) => &r.learner_id,
            ControlRequest::Evaluate(r) => &r.learner_id,
        }
    }

    /// The session the request is about.
    pub fn session_id(&self) -> u64 {
        match self {
            ControlRequest::Open(r) => r.session_id,
            ControlRequest::Reset(r) => r.session_id,
            ControlRequest::Close(r) => r.session_id,
            ControlRequest::GetAttr(r) => r.session_id,
            ControlRequest::SetAttr(r) => r.session_id,
            ControlRequest::Render(r) => r.session_id,
            ControlRequest::Evaluate(r) => r.session_id,
        }
    }

    /// The capability of the session the request acts on; `None` for `Open` and `Evaluate`,
    /// which act on no open session.
    pub fn capability(&self) -> Option<&Capability> {
        match self {
            ControlRequest::Open(_) | ControlRequest::Evaluate(_) => None,
            ControlRequest::Reset(r) => Some(&r.capability),
            ControlRequest::Close(r) => Some(&r.capability),
            ControlRequest::GetAttr(r) => Some(&r.capability),
            ControlRequest::SetAttr(r) => Some(&r.capability),
            ControlRequest::Render(r) => Some(&r.capability),
        }
    }
}

/// What names an open session: 128 random bits from the worker's OS random number generator,
/// returned by `Open` ([`OpenReply::capability`](crate::OpenReply)) and carried by every
/// request on the session and every [`StepRequest`](crate::StepRequest). An identifier, not
/// a secret: it travels in clear, and what proves a message is the session owner's is its
/// seal under the session's key (module `seal`), which never crosses the wire. Wire: 16
/// bytes. Its `Debug` shows only the first 2 bytes.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Capability(pub [u8; 16]);

impl Capability {
    /// Bytes on the wire.
    pub const LEN: usize = 16;

    /// Whether `other` is this capability, in time independent of where they differ.
    pub fn matches(&self, other: &Capability) -> bool {
        self.0
            .iter()
            .zip(other.0.iter())
            .fold(0u8, |acc, (a, b)| acc | (a ^ b))
            == 0
    }
}

impl std::fmt::Debug for Capability {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Capability({:02x}{:02x}..)", self.0[0], self.0[1])
    }
}

/// Open a session of `env_indices.len()` env slots on the worker. The envs are not reset: the
/// learner sends a [`ResetRequest`] next.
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
pub struct OpenRequest {
    /// The learner's id (a valid key segment, the `<id>` of its liveliness token). The worker
    /// frees the session when that token disappears.
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// Session id chosen by the learner, unique among its own sessions; the session is known
    /// on the worker as (`learner_id`, `session_id`).
    pub session_id: u64,
    /// Preset name, one of [`WorkerInfo::presets`](crate::WorkerInfo::presets).
    #[serde(deserialize_with = "text::string")]
    pub preset: String,
    /// TOML text merged over the preset's configuration; empty for none.
    #[serde(deserialize_with = "text::string")]
    pub config_overrides: String,
    /// Simulation profile: `"thesis"` (alias `"default"`), `"game"` or `"reference"`.
    #[serde(deserialize_with = "text::string")]
    pub profile: String,
    /// The run seed: env `i` draws its randomness from (`run_seed`, `i`, episode number).
    pub run_seed: u64,
    /// The global env index of each slot (slot `k` of the session is env `env_indices[k]` of
    /// the run): the determinism key, so an env behaves the same on whichever worker hosts it.
    pub env_indices: Vec<u32>,
    /// The episode number each slot starts at on the first reset, one per slot; empty means
    /// 0 for every slot. A learner that reopens slots after losing a worker passes each env's
    /// next episode number, so the env continues its stream instead of replaying episode 0.
    pub first_episodes: Vec<u64>,
    /// The learner's fresh X25519 share of the session's key exchange (`seal::Handshake`).
    pub learner_share: KeyShare,
}

/// Reset every env of a session; the reply carries the first observations.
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
pub struct ResetRequest {
    /// The learner that owns the session (the `learner_id` it was opened with).
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// The session to reset.
    pub session_id: u64,
    /// The session's capability, as `Open` returned it.
    pub capability: Capability,
    /// A new run seed (SB3 `VecEnv.seed`): replaces `OpenRequest::run_seed` and restarts the
    /// episode counters. `None` continues the current streams with the next episode.
    pub reseed: Option<u64>,
    /// Reset options as a JSON object (SB3 `set_options`), `""` or `"{}"` for none.
    #[serde(deserialize_with = "text::string")]
    pub options_json: String,
}

/// Close a session and free its slots. Closing an unknown session is an
/// `ErrorCode::UnknownSession` error.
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
pub struct CloseRequest {
    /// The learner that owns the session (the `learner_id` it was opened with).
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// The session to close.
    pub session_id: u64,
    /// The session's capability, as `Open` returned it.
    pub capability: Capability,
}

/// Read an attribute of some envs of a session (SB3 `get_attr`).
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
pub struct GetAttrRequest {
    /// The learner that owns the session (the `learner_id` it was opened with).
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// The session.
    pub session_id: u64,
    /// The session's capability, as `Open` returned it.
    pub capability: Capability,
    /// Attribute name.
    #[serde(deserialize_with = "text::string")]
    pub name: String,
    /// Session-local slot indices (0 ..< K) to read; empty means every slot, in order.
    pub slots: Vec<u32>,
}

/// Write one value to an attribute of some envs of a session (SB3 `set_attr`).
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
pub struct SetAttrRequest {
    /// The learner that owns the session (the `learner_id` it was opened with).
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// The session.
    pub session_id: u64,
    /// The session's capability, as `Open` returned it.
    pub capability: Capability,
    /// Attribute name.
    #[serde(deserialize_with = "text::string")]
    pub name: String,
    /// The value, as JSON.
    #[serde(deserialize_with = "text::string")]
    pub value_json: String,
    /// Session-local slot indices (0 ..< K) to write; empty means every slot.
    pub slots: Vec<u32>,
}

/// Render some envs of a session to RGB images.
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
pub struct RenderRequest {
    /// The learner that owns the session (the `learner_id` it was opened with).
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// The session.
    pub session_id: u64,
    /// The session's capability, as `Open` returned it.
    pub capability: Capability,
    /// Session-local slot indices (0 ..< K) to render; empty means every slot, in order.
    pub slots: Vec<u32>,
    /// Image scale, pixels per meter of field.
    pub px_per_m: u32,
}

/// Most games one [`EvaluateRequest`] plays: 64 games of coverage counts at the finest grid
/// (20 cells per metre, 86 KiB each) stay well inside one message.
pub const MAX_EVALUATE_GAMES: usize = 64;

/// Play games with one of the worker's scripted policies (`WorkerInfo::scripted_policies`) and
/// return their metrics. Game `j` is episode 0 of env index `j` of a run seeded `run_seed`: the
/// same game a learner's env `j` plays first, so baselines and learned policies meet the same
/// games. Opens no session and holds no slots once answered.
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
pub struct EvaluateRequest {
    /// The asking learner's id.
    #[serde(deserialize_with = "text::string")]
    pub learner_id: String,
    /// A request id chosen by the learner (it names the request in the worker's log).
    pub session_id: u64,
    /// Preset name, one the scripted policies can act through; empty: the env's default for
    /// its scripted policies (the reply names the one played).
    #[serde(deserialize_with = "text::string")]
    pub preset: String,
    /// TOML text merged over the preset's configuration; empty for none. Per-game field
    /// coverage is counted when it sets `metrics.coverage_cells_per_m`.
    #[serde(deserialize_with = "text::string")]
    pub config_overrides: String,
    /// Simulation profile: `"thesis"` (alias `"default"`), `"game"` or `"reference"`.
    #[serde(deserialize_with = "text::string")]
    pub profile: String,
    /// The run seed of the games.
    pub run_seed: u64,
    /// The games to play, by env index.
    pub games: Vec<u64>,
    /// The scripted policy: `entropy`, `static-pattern`, `random` or `track-search`.
    #[serde(deserialize_with = "text::string")]
    pub policy: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode, HEADER_LEN};

    #[test]
    fn variant_index_is_a_u32_after_the_header() {
        let close = ControlRequest::Close(CloseRequest {
            learner_id: "l".into(),
            session_id: 9,
            capability: Capability([0xAB; 16]),
        });
        let bytes = encode(&close);
        // variant 2, learner_id (u64 length 1, "l"), session_id, the capability's 16 bytes
        let body = [2, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0, b'l', 9, 0, 0, 0, 0, 0, 0, 0];
        assert_eq!(&bytes[HEADER_LEN..HEADER_LEN + body.len()], &body);
        assert_eq!(&bytes[HEADER_LEN + body.len()..], &[0xAB; 16]);
        assert_eq!(close.capability(), Some(&Capability([0xAB; 16])));
        assert_eq!((close.learner_id(), close.session_id()), ("l", 9));
    }

    #[test]
    fn capabilities_match_only_themselves_and_never_show_in_logs() {
        let a = Capability([5; 16]);
        let mut b = a;
        assert!(a.matches(&b));
        b.0[15] = 6;
        assert!(!a.matches(&b));
        assert_eq!(format!("{a:?}"), "Capability(0505..)");
    }

    #[test]
    fn every_request_round_trips() {
        let requests = [
            ControlRequest::Open(OpenRequest {
                learner_id: "l".into(),
                session_id: 1,
                preset: "p".into(),
                config_overrides: String::new(),
                profile: "default".into(),
                run_seed: 3,
                env_indices: vec![4, 5],
                first_episodes: vec![0, 3],
                learner_share: KeyShare([9; 32]),
            }),
            ControlRequest::Reset(ResetRequest {
                learner_id: "l".into(),
                session_id: 1,
                capability: Capability([1; 16]),
                reseed: None,
                options_json: "{}".into(),
            }),
            ControlRequest::Close(CloseRequest {
                learner_id: "l".into(),
                session_id: 1,
                capability: Capability([1; 16]),
            }),
            ControlRequest::GetAttr(GetAttrRequest {
                learner_id: "l".into(),
                session_id: 1,
                capability: Capability([1; 16]),
                name: "n".into(),
                slots: vec![],
            }),
            ControlRequest::SetAttr(SetAttrRequest {
                learner_id: "l".into(),
                session_id: 1,
                capability: Capability([1; 16]),
                name: "n".into(),
                value_json: "1".into(),
                slots: vec![0],
            }),
            ControlRequest::Render(RenderRequest {
                learner_id: "l".into(),
                session_id: 1,
                capability: Capability([1; 16]),
                slots: vec![1],
                px_per_m: 10,
            }),
            ControlRequest::Evaluate(EvaluateRequest {
                learner_id: "l".into(),
                session_id: 2,
                preset: "position_base".into(),
                config_overrides: String::new(),
                profile: "default".into(),
                run_seed: 0,
                games: vec![0, 1],
                policy: "entropy".into(),
            }),
        ];
        for request in requests {
            assert_eq!(decode::<ControlRequest>(&encode(&request)), Ok(request));
        }
    }
}
