//! The simulation throughput benchmark behind `lookout-worker bench`.
//!
//! Steps one [`VecEnv`] of a preset with uniform random actions for a wall-clock budget on a
//! thread pool of `threads` workers and reports env-steps per second, in total and per thread
//! (= per core when the threads have cores of their own). Actions are drawn before the clock
//! starts, so the number measures the simulation alone.

use std::sync::Arc;
use std::time::{Duration, Instant};

use serde::Serialize;

use lookout_sim::{EnvConfig, Profile};
use lookout_sim::SimError;
use lookout_sim::{episode_rng, uniform};
use lookout_sim::VecEnv;

/// What to benchmark.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Preset name, e.g. `pattern_base` or `pattern_base_maps`.
    pub preset: String,
    /// Profile of the preset.
    pub profile: Profile,
    /// Number of envs stepped together.
    pub envs: usize,
    /// Measurement time, seconds (after a short warm-up).
    pub seconds: f64,
    /// Worker threads.
    pub threads: usize,
}

/// The benchmark's result.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// Preset benchmarked.
    pub preset: String,
    /// Profile of the preset.
    pub profile: &'static str,
    /// Number of envs.
    pub envs: usize,
    /// Threads used.
    pub threads: usize,
    /// Vector steps taken while measuring.
    pub vector_steps: u64,
    /// Env steps taken while measuring.
    pub env_steps: u64,
    /// Measured wall time, seconds.
    pub seconds: f64,
    /// Env steps per second, all threads.
    pub env_steps_per_s: f64,
    /// Env steps per second per thread.
    pub env_steps_per_s_per_core: f64,
}

/// Distinct random action batches cycled through while measuring.
const ACTION_BATCHES: usize = 64;

/// Runs the benchmark.
pub fn run(opts: &BenchOptions) -> Result<BenchReport, SimError> {
    let cfg = Arc::new(EnvConfig::preset(&opts.preset, opts.profile)?);
    let pool = Arc::new(
        rayon::ThreadPoolBuilder::new()
            .num_threads(opts.threads.max(1))
            .build()
            .expect("a rayon pool of a few threads can always be built"),
    );
    let indices: Vec<u64> = (0..opts.envs as u64).collect();
    let mut vec_env = VecEnv::new(cfg, 0, &indices)?.with_thread_pool(Arc::clone(&pool));
    let batch = vec_env.num_envs() * vec_env.action_dim();
    let mut rng = episode_rng(0, 0, 0);
    let actions: Vec<f32> = (0..batch * ACTION_BATCHES)
        .map(|_| uniform(&mut rng, -1.0, 1.0) as f32)
        .collect();
    let budget = Duration::from_secs_f64(opts.seconds.max(0.01));
    let (start, vector_steps) = pool.install(|| -> Result<_, SimError> {
        let mut cycle = || -> Result<(), SimError> {
            for batch_actions in actions.chunks(batch) {
                vec_env.step(batch_actions)?;
            }
            Ok(())
        };
        cycle()?;
        let start = Instant::now();
        let mut vector_steps = 0u64;
        while start.elapsed() < budget {
            cycle()?;
            vector_steps += ACTION_BATCHES as u64;
        }
        Ok((start, vector_steps))
    })?;
    let seconds = start.elapsed().as_secs_f64();
    let env_steps = vector_steps * opts.envs as u64;
    let env_steps_per_s = env_steps as f64 / seconds;
    Ok(BenchReport {
        preset: opts.preset.clone(),
        profile: opts.profile.name(),
        envs: opts.envs,
        threads: opts.threads.max(1),
        vector_steps,
        env_steps,
        seconds,
        env_steps_per_s,
        env_steps_per_s_per_core: env_steps_per_s / opts.threads.max(1) as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_consistent_counts() {
        let opts = BenchOptions {
            preset: "pattern_base".into(),
            profile: Profile::Thesis,
            envs: 4,
            seconds: 0.05,
            threads: 1,
        };
        let r = run(&opts).unwrap();
        assert_eq!(r.env_steps, r.vector_steps * 4);
        assert!(r.env_steps_per_s > 0.0);
        assert_eq!(r.env_steps_per_s_per_core, r.env_steps_per_s);
    }

    #[test]
    fn unknown_presets_are_refused() {
        let opts = BenchOptions {
            preset: "nope".into(),
            profile: Profile::Thesis,
            envs: 1,
            seconds: 0.01,
            threads: 1,
        };
        assert!(run(&opts).unwrap_err().to_string().contains("nope"));
    }
}
