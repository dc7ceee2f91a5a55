//! What a worker is told at start: namespace, id, capacity, threads, grace periods. Validated
//! once here, so the rest of the worker can build keys without checking again.

use std::time::Duration;

use lookout_proto::{validate_segment, KeyError};

/// Env slots per core when `--capacity` is not given: 64 envs of a vector preset step in
/// about 0.1 ms per core, which keeps a vector step's latency well under a millisecond while
/// leaving room for several learners.
pub const SLOTS_PER_CORE: u32 = 64;

/// Sessions with fewer envs step on the thread that received the request, without waking the
/// pool (measured on the simulation's `VecEnv::with_parallel_min_envs`).
pub const DEFAULT_PARALLEL_MIN_ENVS: usize = 128;

/// How long a learner may hold sessions without a liveliness token before they are freed.
pub const DEFAULT_LEARNER_GRACE: Duration = Duration::from_secs(10);

/// How long a worker keeps the sessions of a learner whose liveliness token disappeared: long
/// enough for a Zenoh session that missed its lease on a starved host to reconnect (measured:
/// a training learner niced on an overloaded 2-core host lost its token mid-run), short
/// enough that a killed learner's slots are free again within a few seconds.
pub const DEFAULT_LEARNER_RETURN_GRACE: Duration = Duration::from_secs(2);

/// A worker's validated settings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Settings {
    /// Namespace of every key (a valid key segment).
    pub namespace: String,
    /// Worker id, the `<wid>` of its keys (a valid key segment).
    pub worker_id: String,
    /// Env slots offered in total.
    pub capacity: u32,
    /// The most env slots one learner may hold (default: all of them).
    pub max_slots_per_learner: u32,
    /// Threads of the rayon pool the envs step on.
    pub threads: usize,
    /// Sessions with fewer envs step serially on the receiving thread.
    pub parallel_min_envs: usize,
    /// Sessions of a learner that never declared a liveliness token are freed after this.
    pub learner_grace: Duration,
    /// Sessions of a learner whose token disappeared are freed after this, unless the token
    /// returns first (a Zenoh session that missed its lease under load and reconnected).
    pub learner_return_grace: Duration,
}

impl Settings {
    /// Settings for worker `worker_id` in `namespace` with defaults for the rest: all cores,
    /// [`SLOTS_PER_CORE`] slots each, [`DEFAULT_LEARNER_GRACE`].
    pub fn new(namespace: &str, worker_id: &str) -> Result<Settings, KeyError> {
        validate_segment(namespace)?;
        validate_segment(worker_id)?;
        let threads = cores();
        Ok(Settings {
            namespace: namespace.to_owned(),
            worker_id: worker_id.to_owned(),
            capacity: default_capacity(threads),
            max_slots_per_learner: u32::MAX,
            threads,
            parallel_min_envs: DEFAULT_PARALLEL_MIN_ENVS,
            learner_grace: DEFAULT_LEARNER_GRACE,
            learner_return_grace: DEFAULT_LEARNER_RETURN_GRACE,
        })
    }
}

/// The machine's CPU cores (1 when unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// [`SLOTS_PER_CORE`] slots per thread.
pub fn default_capacity(threads: usize) -> u32 {
    u32::try_from(threads.max(1))
        .unwrap_or(u32::MAX)
        .saturating_mul(SLOTS_PER_CORE)
}

/// `<hostname>-<pid>`, with characters a key segment cannot hold replaced by `-`.
pub fn default_worker_id() -> String {
    format!("{}-{}", host_name(), std::process::id())
}

/// This machine's host name as a valid key segment (`host` when it cannot be read).
pub fn host_name() -> String {
    let raw = ["/proc/sys/kernel/hostname", "/etc/hostname"]
        .iter()
        .find_map(|path| std::fs::read_to_string(path).ok())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_default();
    let clean: String = raw
        .trim()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '-'
            }
        })
        .collect();
    if clean.is_empty() {
        "host".to_owned()
    } else {
        clean
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_segments() {
        let settings = Settings::new("default", &default_worker_id()).unwrap();
        assert!(settings.worker_id.ends_with(&format!("-{}", std::process::id())));
        assert_eq!(validate_segment(&settings.worker_id), Ok(()));
        assert_eq!(settings.capacity, default_capacity(settings.threads));
        assert_eq!(default_capacity(2), 128);
    }

    #[test]
    fn bad_segments_are_refused() {
        assert!(Settings::new("a/b", "w").is_err());
        assert!(Settings::new("ns", "").is_err());
    }
}
