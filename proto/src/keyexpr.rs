//! Every Zenoh key expression of the protocol, as a function; no other code in the project
//! spells one of these keys (a deployment node's keys are its crate's, `lookout-deploy`'s
//! `node::keyexpr`, under the same [`ROOT`]). All keys live under `lookout/<ns>/`, so runs in
//! different namespaces never see each other:
//!
//! | function                 | key expression                                          |
//! |--------------------------|---------------------------------------------------------|
//! | [`namespace_all`]        | `lookout/<ns>/**`                                       |
//! | [`worker_token`]         | `lookout/<ns>/worker/<wid>` (liveliness)                |
//! | [`worker_tokens`]        | `lookout/<ns>/worker/*`                                 |
//! | [`worker_info`]          | `lookout/<ns>/worker/<wid>/info` (queryable)            |
//! | [`worker_infos`]         | `lookout/<ns>/worker/*/info`                            |
//! | [`worker_control`]       | `lookout/<ns>/worker/<wid>/control` (queryable)         |
//! | [`worker_goodbye`]       | `lookout/<ns>/worker/<wid>/goodbye` (pub/sub)           |
//! | [`worker_goodbyes`]      | `lookout/<ns>/worker/*/goodbye`                         |
//! | [`step_actions`]         | `lookout/<ns>/worker/<wid>/session/<lid>/<sid>/actions` |
//! | [`step_actions_all`]     | `lookout/<ns>/worker/<wid>/session/*/*/actions`         |
//! | [`step_results`]         | `lookout/<ns>/worker/<wid>/session/<lid>/<sid>/results` |
//! | [`step_errors`]          | `lookout/<ns>/worker/<wid>/session/<lid>/<sid>/errors`  |
//! | [`learner_step_results`] | `lookout/<ns>/worker/*/session/<lid>/*/results`         |
//! | [`learner_step_errors`]  | `lookout/<ns>/worker/*/session/<lid>/*/errors`          |
//! | [`learner_token`]        | `lookout/<ns>/learner/<lid>` (liveliness)               |
//! | [`learner_tokens`]       | `lookout/<ns>/learner/*`                                |
//! | [`learner_info`]         | `lookout/<ns>/learner/<lid>/info` (queryable)           |
//! | [`learner_infos`]        | `lookout/<ns>/learner/*/info`                           |
//!
//! [`parse_worker_token`] and [`parse_learner_token`] read the id back out of a token key (a
//! liveliness sample's key), [`parse_session_key`] the parts of a step key.
//!
//! `<ns>`, `<wid>` (worker id) and `<lid>` (learner id) must pass [`validate_segment`]; check
//! them once where they enter the program (CLI, config). `<sid>` is the session id in decimal.
//! A session on a worker is (`<lid>`, `<sid>`), and [`parse_session_key`] recovers it from the
//! key a step message arrived on. The functions return `String`s; conversion to
//! `zenoh::key_expr::KeyExpr` happens at the Zenoh boundary.

/// First chunk of every lookout key.
pub const ROOT: &str = "lookout";

/// The namespace used when none is given.
pub const DEFAULT_NAMESPACE: &str = "default";

const ALLOWED: &str = "use only ASCII letters, digits, '_', '-' and '.'";

/// Why a namespace or id cannot be a key segment.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum KeyError {
    /// The segment is empty.
    #[error("empty namespace or id: it must be at least one character ({ALLOWED})")]
    Empty,
    /// The segment contains a character outside `[A-Za-z0-9_.-]` (e.g. `/`, `*`, `$`, `?`,
    /// `#` or a space), which would change or break the key expression.
    #[error("invalid namespace or id {segment:?}: character {found:?} is not allowed ({ALLOWED})")]
    BadChar {
        /// The offending namespace or id.
        segment: String,
        /// The first character not allowed.
        found: char,
    },
}

/// Checks that `segment` (a namespace, worker id or learner id) is one non-empty key chunk of
/// `[A-Za-z0-9_.-]`.
pub fn validate_segment(segment: &str) -> Result<(), KeyError> {
    if segment.is_empty() {
        return Err(KeyError::Empty);
    }
    match segment
        .chars()
        .find(|&c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.')))
    {
        Some(found) => Err(KeyError::BadChar {
            segment: segment.to_owned(),
            found,
        }),
        None => Ok(()),
    }
}

fn key(ns: &str, rest: &[&str]) -> String {
    debug_assert!(validate_segment(ns).is_ok(), "invalid namespace {ns:?}");
    let mut key = format!("{ROOT}/{ns}");
    for chunk in rest {
        key.push('/');
        key.push_str(chunk);
    }
    key
}

/// `lookout/<ns>/**`: everything of a namespace.
pub fn namespace_all(ns: &str) -> String {
    key(ns, &["**"])
}

/// `lookout/<ns>/worker/<wid>`: a worker's liveliness token.
pub fn worker_token(ns: &str, worker_id: &str) -> String {
    key(ns, &["worker", worker_id])
}

/// `lookout/<ns>/worker/*`: every worker's liveliness token.
pub fn worker_tokens(ns: &str) -> String {
    key(ns, &["worker", "*"])
}

/// `lookout/<ns>/worker/<wid>/info`: a worker's info queryable
/// (replies [`WorkerInfo`](crate::WorkerInfo)).
pub fn worker_info(ns: &str, worker_id: &str) -> String {
    key(ns, &["worker", worker_id, "info"])
}

/// `lookout/<ns>/worker/*/info`: every worker's info queryable.
pub fn worker_infos(ns: &str) -> String {
    key(ns, &["worker", "*", "info"])
}

/// `lookout/<ns>/worker/<wid>/control`: a worker's control queryable
/// ([`ControlRequest`](crate::ControlRequest) -> [`ControlReply`](crate::ControlReply)).
pub fn worker_control(ns: &str, worker_id: &str) -> String {
    key(ns, &["worker", worker_id, "control"])
}

/// `lookout/<ns>/worker/<wid>/goodbye`: where a worker publishes its
/// [`Goodbye`](crate::Goodbye).
pub fn worker_goodbye(ns: &str, worker_id: &str) -> String {
    key(ns, &["worker", worker_id, "goodbye"])
}

/// `lookout/<ns>/worker/*/goodbye`: every worker's goodbye.
pub fn worker_goodbyes(ns: &str) -> String {
    key(ns, &["worker", "*", "goodbye"])
}

fn session_key(ns: &str, worker_id: &str, learner_id: &str, session_id: u64, leaf: &str) -> String {
    key(
        ns,
        &[
            "worker",
            worker_id,
            "session",
            learner_id,
            &session_id.to_string(),
            leaf,
        ],
    )
}

/// `lookout/<ns>/worker/<wid>/session/<lid>/<sid>/actions`: where a learner publishes the
/// [`StepRequest`](crate::StepRequest)s of one session.
pub fn step_actions(ns: &str, worker_id: &str, learner_id: &str, session_id: u64) -> String {
    session_key(ns, worker_id, learner_id, session_id, "actions")
}

/// `lookout/<ns>/worker/<wid>/session/*/*/actions`: the worker's subscription to the actions
/// of all its sessions.
pub fn step_actions_all(ns: &str, worker_id: &str) -> String {
    key(ns, &["worker", worker_id, "session", "*", "*", "actions"])
}

/// `lookout/<ns>/worker/<wid>/session/<lid>/<sid>/results`: where a worker publishes the
/// [`StepReply`](crate::StepReply)s of one session.
pub fn step_results(ns: &str, worker_id: &str, learner_id: &str, session_id: u64) -> String {
    session_key(ns, worker_id, learner_id, session_id, "results")
}

/// `lookout/<ns>/worker/<wid>/session/<lid>/<sid>/errors`: where a worker publishes the
/// [`StepError`](crate::StepError)s of one session.
pub fn step_errors(ns: &str, worker_id: &str, learner_id: &str, session_id: u64) -> String {
    session_key(ns, worker_id, learner_id, session_id, "errors")
}

/// `lookout/<ns>/worker/*/session/<lid>/*/results`: a learner's one subscription to the step
/// results of all its sessions on all workers.
pub fn learner_step_results(ns: &str, learner_id: &str) -> String {
    key(ns, &["worker", "*", "session", learner_id, "*", "results"])
}

/// `lookout/<ns>/worker/*/session/<lid>/*/errors`: a learner's one subscription to the step
/// errors of all its sessions on all workers.
pub fn learner_step_errors(ns: &str, learner_id: &str) -> String {
    key(ns, &["worker", "*", "session", learner_id, "*", "errors"])
}

/// `lookout/<ns>/learner/<lid>`: a learner's liveliness token.
pub fn learner_token(ns: &str, learner_id: &str) -> String {
    key(ns, &["learner", learner_id])
}

/// `lookout/<ns>/learner/*`: every learner's liveliness token.
pub fn learner_tokens(ns: &str) -> String {
    key(ns, &["learner", "*"])
}

/// `lookout/<ns>/learner/<lid>/info`: a learner's info queryable
/// (replies [`LearnerInfo`](crate::LearnerInfo)).
pub fn learner_info(ns: &str, learner_id: &str) -> String {
    key(ns, &["learner", learner_id, "info"])
}

/// `lookout/<ns>/learner/*/info`: every learner's info queryable.
pub fn learner_infos(ns: &str) -> String {
    key(ns, &["learner", "*", "info"])
}

/// The `<id>` of a token key `lookout/<ns>/<kind>/<id>`, when the key has exactly that shape.
fn parse_token<'a>(ns: &str, kind: &str, key: &'a str) -> Option<&'a str> {
    let mut chunks = key.split('/');
    let (root, namespace, k, id) = (chunks.next()?, chunks.next()?, chunks.next()?, chunks.next()?);
    let shaped = root == ROOT && namespace == ns && k == kind && chunks.next().is_none();
    (shaped && validate_segment(id).is_ok()).then_some(id)
}

/// The worker id of a [`worker_token`] key of namespace `ns`; `None` for any other key.
pub fn parse_worker_token<'a>(ns: &str, key: &'a str) -> Option<&'a str> {
    parse_token(ns, "worker", key)
}

/// The learner id of a [`learner_token`] key of namespace `ns`; `None` for any other key.
pub fn parse_learner_token<'a>(ns: &str, key: &'a str) -> Option<&'a str> {
    parse_token(ns, "learner", key)
}

/// Which step channel of a session a key names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepChannel {
    /// [`step_actions`]: learner to worker.
    Actions,
    /// [`step_results`]: worker to learner.
    Results,
    /// [`step_errors`]: worker to learner.
    Errors,
}

/// The parts of a step key ([`step_actions`], [`step_results`] or [`step_errors`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SessionKey<'a> {
    /// `<ns>`.
    pub namespace: &'a str,
    /// `<wid>`.
    pub worker_id: &'a str,
    /// `<lid>`.
    pub learner_id: &'a str,
    /// `<sid>`.
    pub session_id: u64,
    /// The last chunk.
    pub channel: StepChannel,
}

/// Splits a concrete step key back into its parts (the worker learns which learner a
/// [`StepRequest`](crate::StepRequest) belongs to from the key it arrived on). `None` for any
/// other key, including wildcards and non-canonical session ids such as `007`.
pub fn parse_session_key(key: &str) -> Option<SessionKey<'_>> {
    let mut chunks = key.split('/');
    let mut next = || chunks.next();
    let (root, namespace, worker, worker_id, session, learner_id, sid, leaf, rest) = (
        next()?,
        next()?,
        next()?,
        next()?,
        next()?,
        next()?,
        next()?,
        next()?,
        next(),
    );
    if root != ROOT || worker != "worker" || session != "session" || rest.is_some() {
        return None;
    }
    if [namespace, worker_id, learner_id]
        .iter()
        .any(|s| validate_segment(s).is_err())
    {
        return None;
    }
    let session_id: u64 = sid.parse().ok()?;
    if session_id.to_string() != sid {
        return None;
    }
    let channel = match leaf {
        "actions" => StepChannel::Actions,
        "results" => StepChannel::Results,
        "errors" => StepChannel::Errors,
        _ => return None,
    };
    Some(SessionKey {
        namespace,
        worker_id,
        learner_id,
        session_id,
        channel,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_have_the_documented_shapes() {
        let cases = [
            (namespace_all("ns"), "lookout/ns/**"),
            (worker_token("ns", "w1"), "lookout/ns/worker/w1"),
            (worker_tokens("ns"), "lookout/ns/worker/*"),
            (worker_info("ns", "w1"), "lookout/ns/worker/w1/info"),
            (worker_infos("ns"), "lookout/ns/worker/*/info"),
            (worker_control("ns", "w1"), "lookout/ns/worker/w1/control"),
            (worker_goodbye("ns", "w1"), "lookout/ns/worker/w1/goodbye"),
            (worker_goodbyes("ns"), "lookout/ns/worker/*/goodbye"),
            (
                step_actions("ns", "w1", "l1", 42),
                "lookout/ns/worker/w1/session/l1/42/actions",
            ),
            (
                step_actions_all("ns", "w1"),
                "lookout/ns/worker/w1/session/*/*/actions",
            ),
            (
                step_results("ns", "w1", "l1", 42),
                "lookout/ns/worker/w1/session/l1/42/results",
            ),
            (
                step_errors("ns", "w1", "l1", 42),
                "lookout/ns/worker/w1/session/l1/42/errors",
            ),
            (
                learner_step_results("ns", "l1"),
                "lookout/ns/worker/*/session/l1/*/results",
            ),
            (
                learner_step_errors("ns", "l1"),
                "lookout/ns/worker/*/session/l1/*/errors",
            ),
            (learner_token("ns", "l1"), "lookout/ns/learner/l1"),
            (learner_tokens("ns"), "lookout/ns/learner/*"),
            (learner_info("ns", "l1"), "lookout/ns/learner/l1/info"),
            (learner_infos("ns"), "lookout/ns/learner/*/info"),
        ];
        for (got, want) in cases {
            assert_eq!(got, want);
        }
        assert_eq!(worker_token(DEFAULT_NAMESPACE, "a"), "lookout/default/worker/a");
    }

    #[test]
    fn good_segments_pass() {
        for s in ["default", "run-1", "host_a.worker.3", "A", "0"] {
            assert_eq!(validate_segment(s), Ok(()), "{s}");
        }
    }

    #[test]
    fn bad_segments_are_named_with_the_bad_character() {
        assert_eq!(validate_segment(""), Err(KeyError::Empty));
        for (s, found) in [
            ("a/b", '/'),
            ("*", '*'),
            ("$x", '$'),
            ("a?", '?'),
            ("a#", '#'),
            ("a b", ' '),
            ("é", 'é'),
        ] {
            let err = validate_segment(s).unwrap_err();
            assert_eq!(
                err,
                KeyError::BadChar {
                    segment: s.into(),
                    found
                }
            );
            assert!(err.to_string().contains(&format!("{s:?}")), "{err}");
        }
    }

    #[test]
    fn session_keys_parse_back() {
        let key = step_actions("ns", "w1", "l1", 42);
        let parsed = parse_session_key(&key).unwrap();
        assert_eq!(
            parsed,
            SessionKey {
                namespace: "ns",
                worker_id: "w1",
                learner_id: "l1",
                session_id: 42,
                channel: StepChannel::Actions
            }
        );
        assert_eq!(
            parse_session_key(&step_results("ns", "w", "l", 0))
                .unwrap()
                .channel,
            StepChannel::Results
        );
        assert_eq!(
            parse_session_key(&step_errors("ns", "w", "l", u64::MAX))
                .unwrap()
                .session_id,
            u64::MAX
        );
    }

    #[test]
    fn token_keys_parse_back_to_their_ids() {
        assert_eq!(parse_worker_token("ns", &worker_token("ns", "w-1")), Some("w-1"));
        assert_eq!(
            parse_learner_token("ns", &learner_token("ns", "l.2")),
            Some("l.2")
        );
        for key in [
            worker_token("other", "w"),
            learner_token("ns", "w"),
            worker_info("ns", "w"),
            worker_tokens("ns"),
        ] {
            assert_eq!(parse_worker_token("ns", &key), None, "{key}");
        }
        assert_eq!(parse_learner_token("ns", &worker_token("ns", "l")), None);
    }

    #[test]
    fn other_keys_do_not_parse_as_session_keys() {
        for key in [
            step_actions_all("ns", "w1"),
            worker_info("ns", "w1"),
            "lookout/ns/worker/w1/session/l1/007/actions".to_string(),
            "lookout/ns/worker/w1/session/l1/+7/actions".to_string(),
            "lookout/ns/worker/w1/session/l1/7/actions/x".to_string(),
            "lookout/ns/worker/w1/session/l1/7/other".to_string(),
            "other/ns/worker/w1/session/l1/7/actions".to_string(),
        ] {
            assert_eq!(parse_session_key(&key), None, "{key}");
        }
    }
}
