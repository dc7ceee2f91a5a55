//! The load generator behind `lookout-worker loadgen`: N envs split over W workers of a
//! namespace, stepped in lock step like a learner does (publish every session's actions,
//! then collect every reply), for a wall-clock budget.
//!
//! It reports vector steps/s, env steps/s, the p50/p99 round trip of one vector step and the
//! mean `step_time_us` the workers report, so the gap between the round trip and the stepping
//! time is what serialisation and Zenoh cost.

use std::time::{Duration, Instant};

use serde::Serialize;

use rand::{Rng, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

use crate::{Client, ClientError, OpenParams, RemoteSession};

/// Distinct random action batches cycled through.
const ACTION_BATCHES: usize = 16;
/// Steps before the clock starts.
const WARMUP_STEPS: usize = 200;
/// How long to wait for the workers to show up.
const DISCOVERY_TIMEOUT: Duration = Duration::from_secs(10);

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadgenOptions {
    /// Envs in total.
    pub envs: usize,
    /// Workers to spread them over (the ones with the most free slots).
    pub workers: usize,
    /// Measurement time, seconds.
    pub seconds: f64,
    /// Preset of every session.
    pub preset: String,
    /// Profile of every session.
    pub profile: String,
}

/// The measured load.
#[derive(Debug, Clone, Serialize)]
pub struct LoadgenReport {
    /// Preset stepped.
    pub preset: String,
    /// Envs in total.
    pub envs: usize,
    /// Workers used, by id.
    pub workers: Vec<String>,
    /// Measured wall time, seconds.
    pub seconds: f64,
    /// Vector steps (every session stepped once) taken while measuring.
    pub vector_steps: u64,
    /// Vector steps per second.
    pub vector_steps_per_s: f64,
    /// Env steps per second.
    pub env_steps_per_s: f64,
    /// Median round trip of one vector step, microseconds.
    pub rtt_p50_us: f64,
    /// 99th percentile round trip, microseconds.
    pub rtt_p99_us: f64,
    /// Mean of the workers' `step_time_us` (the simulation alone), microseconds.
    pub mean_step_time_us: f64,
}

/// Opens the sessions, measures, closes them.
pub fn run(client: &Client, opts: &LoadgenOptions) -> Result<LoadgenReport, ClientError> {
    let mut workers = client.wait_for_workers(opts.workers, DISCOVERY_TIMEOUT)?;
    workers.sort_by(|a, b| {
        b.free_slots
            .cmp(&a.free_slots)
            .then(a.worker_id.cmp(&b.worker_id))
    });
    workers.truncate(opts.workers.max(1));
    let mut sessions = Vec::with_capacity(workers.len());
    let mut first = 0u32;
    for (i, worker) in workers.iter().enumerate() {
        let share = split(opts.envs, workers.len(), i);
        let last = first + u32::try_from(share).unwrap_or(u32::MAX);
        let mut params = OpenParams::new(&opts.preset, first..last);
        params.profile.clone_from(&opts.profile);
        let mut session = client.open(&worker.worker_id, params)?;
        session.reset(None)?;
        sessions.push(session);
        first = last;
    }
    let actions: Vec<Vec<Vec<f32>>> = sessions.iter().map(action_batches).collect();
    for step in 0..WARMUP_STEPS {
        vector_step(&mut sessions, &actions, step)?;
    }
    let budget = Duration::from_secs_f64(opts.seconds.max(0.01));
    let (mut rtts_us, mut step_time_us_sum, mut replies) = (Vec::new(), 0u64, 0u64);
    let started = Instant::now();
    while started.elapsed() < budget {
        let t0 = Instant::now();
        let step_times = vector_step(&mut sessions, &actions, rtts_us.len())?;
        rtts_us.push(t0.elapsed().as_secs_f64() * 1e6);
        step_time_us_sum += step_times.iter().sum::<u64>();
        replies += step_times.len() as u64;
    }
    let seconds = started.elapsed().as_secs_f64();
    for session in sessions {
        session.close()?;
    }
    rtts_us.sort_by(f64::total_cmp);
    let vector_steps = rtts_us.len() as u64;
    Ok(LoadgenReport {
        preset: opts.preset.clone(),
        envs: opts.envs,
        workers: workers.into_iter().map(|w| w.worker_id).collect(),
        seconds,
        vector_steps,
        vector_steps_per_s: vector_steps as f64 / seconds,
        env_steps_per_s: (vector_steps * opts.envs as u64) as f64 / seconds,
        rtt_p50_us: percentile(&rtts_us, 0.50),
        rtt_p99_us: percentile(&rtts_us, 0.99),
        mean_step_time_us: step_time_us_sum as f64 / replies.max(1) as f64,
    })
}

/// Envs of worker `i` when `envs` are split over `workers` (the first ones get one more).
fn split(envs: usize, workers: usize, i: usize) -> usize {
    envs / workers + usize::from(i < envs % workers)
}

fn action_batches(session: &RemoteSession) -> Vec<Vec<f32>> {
    let spec = session.spec();
    let len = session.num_envs() * spec.spaces.action_dim as usize;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(session.session_id());
    (0..ACTION_BATCHES)
        .map(|_| {
            (0..len)
                .map(|_| rng.random_range(spec.spaces.action_low..=spec.spaces.action_high))
                .collect()
        })
        .collect()
}

/// Publishes every session's actions, then collects every reply; returns each reply's
/// `step_time_us`.
fn vector_step(
    sessions: &mut [RemoteSession],
    actions: &[Vec<Vec<f32>>],
    step: usize,
) -> Result<Vec<u64>, ClientError> {
    for (session, batches) in sessions.iter_mut().zip(actions) {
        session.send_step(&batches[step % ACTION_BATCHES])?;
    }
    sessions
        .iter_mut()
        .map(|session| session.recv_step().map(|reply| u64::from(reply.step_time_us)))
        .collect()
}

/// The `q` quantile of sorted `values` (nearest rank), 0 when empty.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((sorted.len() as f64 * q).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn envs_split_evenly_with_the_rest_up_front() {
        let shares: Vec<usize> = (0..3).map(|i| split(8, 3, i)).collect();
        assert_eq!(shares, [3, 3, 2]);
        assert_eq!(split(64, 1, 0), 64);
    }

    #[test]
    fn percentiles_use_the_nearest_rank() {
        let values: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(percentile(&values, 0.5), 50.0);
        assert_eq!(percentile(&values, 0.99), 99.0);
        assert_eq!(percentile(&[], 0.5), 0.0);
    }
}
