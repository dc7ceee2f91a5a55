//! The scripted-policy evaluations running on a worker, by learner, so that they stop when
//! their learner's liveliness token goes (a learner that died mid-`lookout eval` leaves no
//! work behind).

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use crate::table::lock;

/// The cancel flags of the running evaluations, by learner id.
#[derive(Debug, Default)]
pub(crate) struct Evaluations {
    running: Mutex<HashMap<String, Vec<Arc<AtomicBool>>>>,
}

/// One running evaluation; unregistered on drop.
pub(crate) struct Running<'a> {
    evaluations: &'a Evaluations,
    learner_id: String,
    /// Set when the evaluation should stop.
    pub(crate) flag: Arc<AtomicBool>,
}

impl Evaluations {
    /// Registers an evaluation of `learner_id`.
    pub(crate) fn start(&self, learner_id: &str) -> Running<'_> {
        let flag = Arc::new(AtomicBool::new(false));
        lock(&self.running)
            .entry(learner_id.to_owned())
            .or_default()
            .push(Arc::clone(&flag));
        Running {
            evaluations: self,
            learner_id: learner_id.to_owned(),
            flag,
        }
    }

    /// Cancels every running evaluation of `learner_id`; returns how many.
    pub(crate) fn cancel(&self, learner_id: &str) -> usize {
        let running = lock(&self.running);
        let flags = running.get(learner_id).map_or(&[][..], Vec::as_slice);
        for flag in flags {
            flag.store(true, Ordering::Relaxed);
        }
        flags.len()
    }
}

impl Drop for Running<'_> {
    fn drop(&mut self) {
        let mut running = lock(&self.evaluations.running);
        if let Some(flags) = running.get_mut(&self.learner_id) {
            flags.retain(|f| !Arc::ptr_eq(f, &self.flag));
            if flags.is_empty() {
                running.remove(&self.learner_id);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_learner_gone_cancels_only_its_own_evaluations() {
        let evaluations = Evaluations::default();
        let a = evaluations.start("a");
        let b = evaluations.start("b");
        assert_eq!(evaluations.cancel("a"), 1);
        assert!(a.flag.load(Ordering::Relaxed) && !b.flag.load(Ordering::Relaxed));
        drop(a);
        assert_eq!(evaluations.cancel("a"), 0, "a finished evaluation is forgotten");
    }
}
