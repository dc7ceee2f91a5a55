//! The worker's counters (env steps, dropped messages, recent throughput) and a rate limit for
//! log lines about hostile or broken input.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use crate::table::lock;

/// Counters shared by every task and callback of a worker; all updates are lock-free except
/// the once-per-tick throughput sample.
#[derive(Debug)]
pub(crate) struct Stats {
    started: Instant,
    env_steps: AtomicU64,
    dropped: AtomicU64,
    forged: AtomicU64,
    refused: AtomicU64,
    /// `f64::to_bits` of the env steps per second over the last tick.
    rate_bits: AtomicU64,
    /// (time, env steps) at the last tick.
    last_sample: Mutex<(Instant, u64)>,
}

impl Stats {
    /// Zeroed counters; uptime counts from now.
    pub(crate) fn new() -> Stats {
        let now = Instant::now();
        Stats {
            started: now,
            env_steps: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            forged: AtomicU64::new(0),
            refused: AtomicU64::new(0),
            rate_bits: AtomicU64::new(0f64.to_bits()),
            last_sample: Mutex::new((now, 0)),
        }
    }

    /// Counts `n` env steps (one vector step of K envs is K).
    pub(crate) fn add_env_steps(&self, n: u64) {
        self.env_steps.fetch_add(n, Ordering::Relaxed);
    }

    /// Counts one dropped data-plane message.
    pub(crate) fn add_dropped(&self) {
        self.dropped.fetch_add(1, Ordering::Relaxed);
    }

    /// Counts one message on a session not sealed with its key, or without its capability
    /// (dropped too).
    pub(crate) fn add_forged(&self) {
        self.forged.fetch_add(1, Ordering::Relaxed);
        self.add_dropped();
    }

    /// Counts one refused control request.
    pub(crate) fn add_refused(&self) {
        self.refused.fetch_add(1, Ordering::Relaxed);
    }

    /// Step requests without their session's capability since start.
    pub(crate) fn forged(&self) -> u64 {
        self.forged.load(Ordering::Relaxed)
    }

    /// Refused control requests since start.
    pub(crate) fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }

    /// Env steps since start.
    pub(crate) fn env_steps(&self) -> u64 {
        self.env_steps.load(Ordering::Relaxed)
    }

    /// Dropped data-plane messages since start.
    pub(crate) fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Seconds since start.
    pub(crate) fn uptime_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Env steps per second over the last completed tick.
    pub(crate) fn env_steps_per_s(&self) -> f64 {
        f64::from_bits(self.rate_bits.load(Ordering::Relaxed))
    }

    /// Updates the throughput from the steps taken since the previous tick (called about once a
    /// second by the worker's housekeeping task).
    pub(crate) fn tick(&self) {
        let now = Instant::now();
        let steps = self.env_steps();
        let mut last = lock(&self.last_sample);
        let dt = now.duration_since(last.0).as_secs_f64();
        if dt > 0.0 {
            let rate = steps.saturating_sub(last.1) as f64 / dt;
            self.rate_bits.store(rate.to_bits(), Ordering::Relaxed);
        }
        *last = (now, steps);
    }
}

/// Lets one log line through per interval and counts the ones it held back, so a flood of
/// garbage costs a line a second, not a line a message.
#[derive(Debug)]
pub(crate) struct RateLimit {
    started: Instant,
    interval_ms: u64,
    /// Milliseconds since `started` of the last line let through, `u64::MAX` before the first.
    last_ms: AtomicU64,
    suppressed: AtomicU64,
}

impl RateLimit {
    /// At most one line per `interval`.
    pub(crate) fn new(interval: Duration) -> RateLimit {
        RateLimit {
            started: Instant::now(),
            interval_ms: interval.as_millis().try_into().unwrap_or(u64::MAX),
            last_ms: AtomicU64::new(u64::MAX),
            suppressed: AtomicU64::new(0),
        }
    }

    /// `Some(lines held back since the last one)` when a line may be written now, else `None`
    /// (and the line is counted as held back).
    pub(crate) fn permit(&self) -> Option<u64> {
        let now_ms = self.started.elapsed().as_millis().try_into().unwrap_or(u64::MAX);
        let last = self.last_ms.load(Ordering::Relaxed);
        let due = last == u64::MAX || now_ms.saturating_sub(last) >= self.interval_ms;
        if due
            && self
                .last_ms
                .compare_exchange(last, now_ms, Ordering::Relaxed, Ordering::Relaxed)
                .is_ok()
        {
            Some(self.suppressed.swap(0, Ordering::Relaxed))
        } else {
            self.suppressed.fetch_add(1, Ordering::Relaxed);
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_add_up_and_the_rate_follows_the_ticks() {
        let stats = Stats::new();
        stats.add_env_steps(64);
        stats.add_env_steps(64);
        stats.add_dropped();
        assert_eq!((stats.env_steps(), stats.dropped()), (128, 1));
        std::thread::sleep(Duration::from_millis(5));
        stats.tick();
        assert!(stats.env_steps_per_s() > 0.0);
        stats.tick();
        assert_eq!(stats.env_steps_per_s(), 0.0, "no steps since the last tick");
    }

    #[test]
    fn the_rate_limit_lets_one_line_through_and_counts_the_rest() {
        let limit = RateLimit::new(Duration::from_secs(3600));
        assert_eq!(limit.permit(), Some(0));
        assert_eq!(limit.permit(), None);
        assert_eq!(limit.permit(), None);
        let open = RateLimit::new(Duration::ZERO);
        assert_eq!(open.permit(), Some(0));
        assert_eq!(open.permit(), Some(0));
    }
}
