//! The session table: which learner owns which sessions, how many env slots are free, and
//! which learners have shown a liveliness token.
//!
//! Opening a session takes a [`Reservation`] first (slots counted, id taken) and commits it
//! once the envs are built, so a slow open never holds the table lock and two opens never
//! oversubscribe the worker. Every lock is taken through [`lock`], which ignores poisoning:
//! nothing panics while holding one, and the table stays consistent between calls.

use std::collections::{HashMap, HashSet};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use lookout_proto::{Capability, SessionKey};

use crate::error::RequestError;
use crate::session::Session;

/// Locks `mutex`, recovering the data if a previous holder panicked.
pub(crate) fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

/// An open session and the handle its step replies go out on.
pub(crate) struct Entry<O> {
    /// The session; locked for the duration of one request on it.
    pub(crate) session: Mutex<Session>,
    /// Where its step replies are published (a Zenoh publisher in the daemon).
    pub(crate) outbox: O,
    /// What names the session; every request on it must carry it.
    capability: Capability,
    /// The session's key: every control request on it must be sealed with it.
    pub(crate) key: SessionKey,
    /// The session's control plane; locked for the duration of one control request on it,
    /// so its requests are answered one at a time, in their order.
    pub(crate) control: Mutex<ControlState>,
    num_envs: u32,
}

/// Where a session's control requests are: the last control seq answered and that reply
/// (sealed), which a request of the same seq gets again (a replay does nothing twice).
pub(crate) struct ControlState {
    /// The control seq of the last answered request (0: the `Open`).
    pub(crate) last_seq: u64,
    /// Its sealed reply.
    pub(crate) last_reply: Vec<u8>,
}

/// The sessions of one learner.
struct Learner<O> {
    sessions: HashMap<u64, Arc<Entry<O>>>,
    /// Session ids reserved by opens still building their envs.
    pending: HashSet<u64>,
    /// Slots held by this learner's sessions and reservations.
    slots: u32,
    /// When this learner's first session was opened (for the no-token grace period).
    since: Instant,
}

impl<O> Learner<O> {
    fn new() -> Self {
        Learner {
            sessions: HashMap::new(),
            pending: HashSet::new(),
            slots: 0,
            since: Instant::now(),
        }
    }
}

struct Inner<O> {
    /// Slots held by sessions and reservations.
    used: u32,
    learners: HashMap<String, Learner<O>>,
    /// Learners whose liveliness token is present.
    alive: HashSet<String>,
    /// Learners whose token disappeared, and when: their sessions are freed once the return
    /// grace has passed without the token coming back.
    gone: HashMap<String, Instant>,
}

/// Every session of the worker, by (learner id, session id).
pub(crate) struct SessionTable<O> {
    worker_id: String,
    capacity: u32,
    /// The most slots one learner may hold.
    max_slots_per_learner: u32,
    inner: Mutex<Inner<O>>,
}

impl<O> SessionTable<O> {
    /// An empty table of `capacity` env slots, at most `max_slots_per_learner` of them for
    /// any one learner.
    pub(crate) fn new(worker_id: &str, capacity: u32, max_slots_per_learner: u32) -> Self {
        SessionTable {
            worker_id: worker_id.to_owned(),
            capacity,
            max_slots_per_learner,
            inner: Mutex::new(Inner {
                used: 0,
                learners: HashMap::new(),
                alive: HashSet::new(),
                gone: HashMap::new(),
            }),
        }
    }

    /// Env slots in total.
    pub(crate) fn capacity(&self) -> u32 {
        self.capacity
    }

    /// (free slots, open sessions).
    pub(crate) fn usage(&self) -> (u32, u32) {
        let inner = lock(&self.inner);
        let sessions = inner.learners.values().map(|l| l.sessions.len()).sum::<usize>();
        (
            self.capacity - inner.used,
            u32::try_from(sessions).unwrap_or(u32::MAX),
        )
    }

    /// Takes `envs` slots and the id (`learner_id`, `session_id`) for an open in progress.
    pub(crate) fn reserve(
        &self,
        learner_id: &str,
        session_id: u64,
        envs: usize,
    ) -> Result<Reservation<'_, O>, RequestError> {
        let mut inner = lock(&self.inner);
        let free = self.capacity - inner.used;
        let slots = u32::try_from(envs).ok().filter(|&n| n <= free);
        let Some(slots) = slots else {
            return Err(RequestError::CapacityExhausted {
                worker_id: self.worker_id.clone(),
                requested: envs,
                free,
            });
        };
        let learner = inner
            .learners
            .entry(learner_id.to_owned())
            .or_insert_with(Learner::new);
        if learner.slots.saturating_add(slots) > self.max_slots_per_learner {
            let held = learner.slots;
            Self::forget_if_empty(&mut inner, learner_id);
            return Err(RequestError::LearnerQuota {
                worker_id: self.worker_id.clone(),
                learner_id: learner_id.to_owned(),
                requested: envs,
                held,
                max: self.max_slots_per_learner,
            });
        }
        if learner.sessions.contains_key(&session_id) || !learner.pending.insert(session_id) {
            return Err(RequestError::DuplicateSession {
                worker_id: self.worker_id.clone(),
                learner_id: learner_id.to_owned(),
                session_id,
            });
        }
        learner.slots += slots;
        inner.used += slots;
        Ok(Reservation {
            table: self,
            learner_id: learner_id.to_owned(),
            session_id,
            slots,
            committed: false,
        })
    }

    /// The session (`learner_id`, `session_id`), if open.
    pub(crate) fn get(&self, learner_id: &str, session_id: u64) -> Option<Arc<Entry<O>>> {
        let inner = lock(&self.inner);
        inner.learners.get(learner_id)?.sessions.get(&session_id).cloned()
    }

    /// Like [`get`](Self::get) for a request that carries `capability`, with the error a
    /// control request answers: the session must be open and named by that capability.
    pub(crate) fn find(
        &self,
        learner_id: &str,
        session_id: u64,
        capability: &Capability,
    ) -> Result<Arc<Entry<O>>, RequestError> {
        let entry = self
            .get(learner_id, session_id)
            .ok_or_else(|| self.unknown(learner_id, session_id))?;
        if entry.capability.matches(capability) {
            Ok(entry)
        } else {
            Err(self.forged(learner_id, session_id))
        }
    }

    /// Removes the session named by `capability` and frees its slots.
    pub(crate) fn close(
        &self,
        learner_id: &str,
        session_id: u64,
        capability: &Capability,
    ) -> Result<Arc<Entry<O>>, RequestError> {
        let mut inner = lock(&self.inner);
        let learner = inner
            .learners
            .get_mut(learner_id)
            .ok_or_else(|| self.unknown(learner_id, session_id))?;
        let entry = learner
            .sessions
            .get(&session_id)
            .ok_or_else(|| self.unknown(learner_id, session_id))?;
        if !entry.capability.matches(capability) {
            return Err(self.forged(learner_id, session_id));
        }
        let entry = learner.sessions.remove(&session_id).expect("found above");
        learner.slots -= entry.num_envs;
        inner.used -= entry.num_envs;
        Self::forget_if_empty(&mut inner, learner_id);
        Ok(entry)
    }

    /// Records that `learner_id`'s liveliness token is present (again: a learner whose token
    /// came back within the return grace keeps its sessions).
    pub(crate) fn learner_alive(&self, learner_id: &str) {
        let mut inner = lock(&self.inner);
        inner.gone.remove(learner_id);
        inner.alive.insert(learner_id.to_owned());
    }

    /// The learner's token disappeared; returns how many sessions it holds. They are freed by
    /// [`SessionTable::reap_gone`] unless the token returns first (a Zenoh session that
    /// dropped under load and reconnected declares the token again).
    pub(crate) fn learner_gone(&self, learner_id: &str) -> usize {
        let mut inner = lock(&self.inner);
        inner.alive.remove(learner_id);
        let held = inner.learners.get(learner_id).map_or(0, |l| l.sessions.len());
        if held > 0 {
            inner.gone.insert(learner_id.to_owned(), Instant::now());
        }
        held
    }

    /// Frees the sessions of every learner whose token has been gone for longer than
    /// `grace`; returns (learner, sessions freed) pairs.
    pub(crate) fn reap_gone(&self, grace: Duration) -> Vec<(String, usize)> {
        let mut inner = lock(&self.inner);
        let overdue: Vec<String> = inner
            .gone
            .iter()
            .filter(|(_, since)| since.elapsed() > grace)
            .map(|(id, _)| id.clone())
            .collect();
        overdue
            .into_iter()
            .map(|id| {
                inner.gone.remove(&id);
                let freed = Self::free_learner(&mut inner, &id);
                (id, freed)
            })
            .collect()
    }

    /// Frees the sessions of every learner that has held sessions for longer than `grace`
    /// without ever showing a liveliness token; returns (learner, sessions freed) pairs.
    pub(crate) fn reap_tokenless(&self, grace: Duration) -> Vec<(String, usize)> {
        let mut inner = lock(&self.inner);
        let overdue: Vec<String> = inner
            .learners
            .iter()
            .filter(|(id, l)| !inner.alive.contains(*id) && l.since.elapsed() > grace && l.pending.is_empty())
            .map(|(id, _)| id.clone())
            .collect();
        overdue
            .into_iter()
            .map(|id| {
                let freed = Self::free_learner(&mut inner, &id);
                (id, freed)
            })
            .collect()
    }

    /// Removes every session (shutdown); returns how many there were.
    pub(crate) fn clear(&self) -> usize {
        let mut inner = lock(&self.inner);
        let ids: Vec<String> = inner.learners.keys().cloned().collect();
        ids.iter().map(|id| Self::free_learner(&mut inner, id)).sum()
    }

    fn free_learner(inner: &mut Inner<O>, learner_id: &str) -> usize {
        let Some(learner) = inner.learners.get_mut(learner_id) else {
            return 0;
        };
        let sessions: Vec<_> = learner.sessions.drain().map(|(_, e)| e).collect();
        for entry in &sessions {
            inner.used -= entry.num_envs;
        }
        Self::forget_if_empty(inner, learner_id);
        sessions.len()
    }

    fn forget_if_empty(inner: &mut Inner<O>, learner_id: &str) {
        if inner
            .learners
            .get(learner_id)
            .is_some_and(|l| l.sessions.is_empty() && l.pending.is_empty())
        {
            inner.learners.remove(learner_id);
        }
    }

    fn forged(&self, learner_id: &str, session_id: u64) -> RequestError {
        RequestError::WrongCapability {
            worker_id: self.worker_id.clone(),
            learner_id: learner_id.to_owned(),
            session_id,
        }
    }

    fn unknown(&self, learner_id: &str, session_id: u64) -> RequestError {
        RequestError::UnknownSession {
            worker_id: self.worker_id.clone(),
            learner_id: learner_id.to_owned(),
            session_id,
        }
    }
}

/// Slots and an id held for an open in progress; released on drop unless committed.
pub(crate) struct Reservation<'t, O> {
    table: &'t SessionTable<O>,
    learner_id: String,
    session_id: u64,
    slots: u32,
    committed: bool,
}

impl<O> Reservation<'_, O> {
    /// Turns the reservation into the open session, whose `Open` was answered `opened`
    /// (sealed, control seq 0).
    pub(crate) fn commit(mut self, session: Session, outbox: O, opened: Vec<u8>) -> Arc<Entry<O>> {
        let entry = Arc::new(Entry {
            capability: *session.capability(),
            key: session.key().clone(),
            control: Mutex::new(ControlState {
                last_seq: 0,
                last_reply: opened,
            }),
            session: Mutex::new(session),
            outbox,
            num_envs: self.slots,
        });
        let mut inner = lock(&self.table.inner);
        let learner = inner
            .learners
            .entry(self.learner_id.clone())
            .or_insert_with(Learner::new);
        learner.pending.remove(&self.session_id);
        learner.sessions.insert(self.session_id, Arc::clone(&entry));
        self.committed = true;
        entry
    }
}

impl<O> Drop for Reservation<'_, O> {
    fn drop(&mut self) {
        if self.committed {
            return;
        }
        let mut inner = lock(&self.table.inner);
        inner.used -= self.slots;
        if let Some(learner) = inner.learners.get_mut(&self.learner_id) {
            learner.pending.remove(&self.session_id);
            learner.slots -= self.slots;
        }
        SessionTable::forget_if_empty(&mut inner, &self.learner_id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::tests::session;

    #[test]
    fn reservations_count_slots_and_give_them_back_unless_committed() {
        let table: SessionTable<()> = SessionTable::new("w", 8, 8);
        let pending = table.reserve("l", 1, 6).unwrap();
        assert_eq!(table.usage(), (2, 0));
        assert!(matches!(
            table.reserve("l", 1, 1),
            Err(RequestError::DuplicateSession { .. })
        ));
        assert!(matches!(
            table.reserve("m", 1, 3),
            Err(RequestError::CapacityExhausted {
                requested: 3,
                free: 2,
                ..
            })
        ));
        drop(pending);
        assert_eq!(table.usage(), (8, 0), "a failed open gives its slots back");
        table.reserve("l", 1, 2).unwrap().commit(session(2, ""), (), Vec::new());
        assert_eq!(table.usage(), (6, 1));
        assert!(table.get("l", 1).is_some() && table.get("m", 1).is_none());
        assert_eq!(table.learner_gone("l"), 1);
        assert_eq!(table.usage(), (6, 1), "kept through the return grace");
        assert_eq!(table.reap_gone(Duration::from_secs(60)), vec![]);
        std::thread::sleep(Duration::from_millis(1));
        assert_eq!(table.reap_gone(Duration::ZERO), vec![("l".to_owned(), 1)]);
        assert_eq!(table.usage(), (8, 0));
        assert!(table.close("l", 1, &Capability([0; 16])).is_err());
    }

    #[test]
    fn only_the_capability_acts_on_a_session() {
        let table: SessionTable<()> = SessionTable::new("w", 8, 8);
        let s = session(2, "");
        let capability = *s.capability();
        table.reserve("l", 1, 2).unwrap().commit(s, (), Vec::new());
        let mut forged = capability;
        forged.0[0] ^= 1;
        let err = table.find("l", 1, &forged).err().unwrap();
        assert!(matches!(err, RequestError::WrongCapability { .. }), "{err}");
        assert!(matches!(table.close("l", 1, &forged), Err(RequestError::WrongCapability { .. })));
        assert_eq!(table.usage(), (6, 1), "a forged close frees nothing");
        assert!(table.find("l", 1, &capability).is_ok());
        table.close("l", 1, &capability).unwrap();
        assert_eq!(table.usage(), (8, 0));
    }

    #[test]
    fn a_learner_holds_at_most_its_quota() {
        let table: SessionTable<()> = SessionTable::new("w", 16, 6);
        table.reserve("a", 1, 4).unwrap().commit(session(4, ""), (), Vec::new());
        let err = table.reserve("a", 2, 3).err().unwrap();
        assert!(matches!(err, RequestError::LearnerQuota { held: 4, max: 6, .. }), "{err}");
        assert!(table.reserve("b", 1, 6).is_ok(), "another learner has its own quota");
    }
}
