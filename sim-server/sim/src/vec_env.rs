//! Step N environments at once, on all cores, with auto-reset.
//!
//! Outputs live in contiguous buffers (`num_envs x obs_dim` floats, `num_envs x map_len` bytes,
//! one reward and flag per env) that stay allocated across steps, so a step allocates nothing.
//! When an env's episode ends, its terminal observation is kept (in slot order of
//! [`VecEnv::finished`]), its episode summary recorded, and the env is reset in the same step:
//! the observation buffer then holds the first observation of the next episode.

use std::sync::Arc;

use rayon::prelude::*;

use crate::config::EnvConfig;
use crate::env::{ObservationOut, SoccerEnv, StepOutcome};
use crate::error::SimError;
use crate::metrics::EpisodeSummary;
use crate::motion::GameLog;
use crate::observation::ObservationLayout;

/// An episode that ended in the last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FinishedEpisode {
    /// Index of the env within this vector env.
    pub slot: usize,
    /// The episode's metrics.
    pub summary: EpisodeSummary,
}

/// Per-env scratch written by the parallel step and gathered afterwards.
#[derive(Debug)]
struct SlotScratch {
    outcome: Option<StepOutcome>,
    finished: Option<EpisodeSummary>,
    terminal_obs: Vec<f32>,
    terminal_maps: Vec<u8>,
    reset_error: Option<SimError>,
}

impl SlotScratch {
    fn new(obs_dim: usize, map_len: usize) -> Self {
        SlotScratch {
            outcome: None,
            finished: None,
            terminal_obs: vec![0.0; obs_dim],
            terminal_maps: vec![0; map_len],
            reset_error: None,
        }
    }
}

/// N environments of one configuration.
pub struct VecEnv {
    envs: Vec<SoccerEnv>,
    pool: Option<Arc<rayon::ThreadPool>>,
    /// Steps of fewer envs run serially on the calling thread (0: always in parallel).
    parallel_min_envs: usize,
    obs_dim: usize,
    map_len: usize,
    obs: Vec<f32>,
    /// `num_envs x map_len.max(1)` bytes: rayon chunks must be non-empty, so without maps
    /// each env owns one unused byte. [`VecEnv::maps`] exposes only the real part.
    maps: Vec<u8>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    scratch: Vec<SlotScratch>,
    finished: Vec<FinishedEpisode>,
    terminal_obs: Vec<f32>,
    terminal_maps: Vec<u8>,
}

/// Loads every game log a configuration names.
pub fn load_game_logs(cfg: &EnvConfig) -> Result<Arc<[Arc<GameLog>]>, SimError> {
    let logs: Result<Vec<_>, _> = cfg
        .motion
        .game_logs
        .iter()
        .map(|p| GameLog::load(p, cfg.dt_s).map(Arc::new))
        .collect();
    Ok(logs?.into())
}

impl VecEnv {
    /// Envs with the given global indices (the determinism key of each), reset to episode 0.
    pub fn new(cfg: Arc<EnvConfig>, run_seed: u64, env_indices: &[u64]) -> Result<Self, SimError> {
        cfg.validate()?;
        let logs = load_game_logs(&cfg)?;
        let envs = env_indices
            .iter()
            .map(|&i| SoccerEnv::new(Arc::clone(&cfg), Arc::clone(&logs), run_seed, i))
            .collect::<Result<Vec<_>, _>>()?;
        let first = envs.first().ok_or(SimError::NoEnvs)?;
        let (obs_dim, map_len) = (first.layout().dim(), first.map_len());
        let n = envs.len();
        let mut v = VecEnv {
            envs,
            pool: None,
            parallel_min_envs: 0,
            obs_dim,
            map_len,
            obs: vec![0.0; n * obs_dim],
            maps: vec![0; n * map_len.max(1)],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            scratch: (0..n).map(|_| SlotScratch::new(obs_dim, map_len)).collect(),
            finished: Vec::with_capacity(n),
            terminal_obs: Vec::with_capacity(n * obs_dim),
            terminal_maps: Vec::with_capacity(n * map_len),
        };
        v.reset_all(None)?;
        Ok(v)
    }

    /// Runs steps on this pool instead of rayon's global one. A step called from outside the
    /// pool is injected into it, and rayon's injector queue allocates a block every 63 jobs;
    /// drive the steps from inside `pool.install` (as the benchmark and the worker do) to keep
    /// the hot path free of allocations.
    pub fn with_thread_pool(mut self, pool: Arc<rayon::ThreadPool>) -> Self {
        self.pool = Some(pool);
        self
    }

    /// Steps serially on the calling thread when there are fewer than `min_envs` envs. Handing
    /// a step to pool threads costs tens of microseconds of wake-ups, more than a few envs take
    /// to step (about 1 us each for the vector presets): a latency-bound caller such as the
    /// worker steps small sessions itself.
    pub fn with_parallel_min_envs(mut self, min_envs: usize) -> Self {
        self.parallel_min_envs = min_envs;
        self
    }

    /// Number of envs.
    pub fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Floats per observation vector.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Bytes per map observation (0 without maps).
    pub fn map_len(&self) -> usize {
        self.map_len
    }

    /// Action values per env.
    pub fn action_dim(&self) -> usize {
        self.envs[0].action_dim()
    }

    /// The observation layout.
    pub fn layout(&self) -> &ObservationLayout {
        self.envs[0].layout()
    }

    /// The configuration.
    pub fn config(&self) -> &EnvConfig {
        self.envs[0].config()
    }

    /// The env in slot `i`.
    pub fn env(&self, i: usize) -> &SoccerEnv {
        &self.envs[i]
    }

    /// Makes the next reset of env `i` start episode `first_episodes[i]` of its stream, then
    /// resets every env.
    pub fn reset_at_episodes(&mut self, first_episodes: &[u64]) -> Result<(), SimError> {
        if first_episodes.len() != self.num_envs() {
            return Err(SimError::EpisodeCount {
                expected: self.num_envs(),
                got: first_episodes.len(),
            });
        }
        for (env, &episode) in self.envs.iter_mut().zip(first_episodes) {
            env.set_next_episode(episode);
        }
        self.reset_all(None)
    }

    /// Starts a new episode in every env, after switching to `reseed` when given (episode
    /// counters restart at 0 of the new seed's streams).
    pub fn reset_all(&mut self, reseed: Option<u64>) -> Result<(), SimError> {
        let (d, m) = (self.obs_dim, self.map_len);
        let mc = m.max(1);
        for (i, env) in self.envs.iter_mut().enumerate() {
            if let Some(seed) = reseed {
                env.reseed(seed);
            }
            let maps = (m > 0).then(|| &mut self.maps[i * mc..i * mc + m]);
            env.reset(ObservationOut {
                vec: &mut self.obs[i * d..(i + 1) * d],
                maps,
            })?;
        }
        self.finished.clear();
        self.terminal_obs.clear();
        self.terminal_maps.clear();
        Ok(())
    }

    /// One step of every env with `actions` (`num_envs x action_dim`, row-major).
    pub fn step(&mut self, actions: &[f32]) -> Result<(), SimError> {
        self.check_actions(actions)?;
        let (d, m, a) = (self.obs_dim, self.map_len, self.action_dim());
        let serial = self.envs.len() < self.parallel_min_envs;
        let VecEnv {
            envs,
            pool,
            obs,
            maps,
            scratch,
            ..
        } = self;
        if serial {
            let rows = envs
                .iter_mut()
                .zip(obs.chunks_mut(d))
                .zip(maps.chunks_mut(m.max(1)));
            for (((env, obs), maps), (scratch, action)) in rows.zip(scratch.iter_mut().zip(actions.chunks(a)))
            {
                step_one(env, action, obs, &mut maps[..m], scratch);
            }
            return self.gather();
        }
        let mut work = move || {
            envs.par_iter_mut()
                .zip(obs.par_chunks_mut(d))
                .zip(maps.par_chunks_mut(m.max(1)))
                .zip(scratch.par_iter_mut())
                .zip(actions.par_chunks(a))
                .for_each(|((((env, obs), maps), scratch), action)| {
                    step_one(env, action, obs, &mut maps[..m], scratch)
                });
        };
        match pool {
            Some(pool) if pool.current_thread_index().is_none() => pool.install(work),
            _ => work(),
        }
        self.gather()
    }

    fn check_actions(&self, actions: &[f32]) -> Result<(), SimError> {
        Ok(lookout_proto::check_actions(actions, self.num_envs(), self.action_dim())?)
    }

    /// Serial pass after the parallel step: flags, rewards, finished episodes in slot order.
    fn gather(&mut self) -> Result<(), SimError> {
        self.finished.clear();
        self.terminal_obs.clear();
        self.terminal_maps.clear();
        for (slot, s) in self.scratch.iter_mut().enumerate() {
            if let Some(err) = s.reset_error.take() {
                return Err(err);
            }
            let outcome = s.outcome.take().expect("every env stepped");
            self.rewards[slot] = outcome.reward as f32;
            self.terminated[slot] = outcome.terminated;
            self.truncated[slot] = outcome.truncated;
            if let Some(summary) = s.finished.take() {
                self.finished.push(FinishedEpisode { slot, summary });
                self.terminal_obs.extend_from_slice(&s.terminal_obs);
                self.terminal_maps.extend_from_slice(&s.terminal_maps);
            }
        }
        Ok(())
    }

    /// Observations after the last step or reset, `num_envs x obs_dim`.
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }

    /// Maps after the last step or reset, `num_envs x map_len` (empty without maps).
    pub fn maps(&self) -> &[u8] {
        if self.map_len == 0 {
            &[]
        } else {
            &self.maps
        }
    }

    /// Rewards of the last step.
    pub fn rewards(&self) -> &[f32] {
        &self.rewards
    }

    /// Termination flags of the last step.
    pub fn terminated(&self) -> &[bool] {
        &self.terminated
    }

    /// Truncation flags of the last step.
    pub fn truncated(&self) -> &[bool] {
        &self.truncated
    }

    /// Episodes that ended in the last step, in slot order.
    pub fn finished(&self) -> &[FinishedEpisode] {
        &self.finished
    }

    /// Terminal observations of [`finished`](Self::finished), one row each, same order.
    pub fn terminal_obs(&self) -> &[f32] {
        &self.terminal_obs
    }

    /// Terminal maps of [`finished`](Self::finished), one block each (empty without maps).
    pub fn terminal_maps(&self) -> &[u8] {
        &self.terminal_maps
    }
}

fn step_one(
    env: &mut SoccerEnv,
    action: &[f32],
    obs: &mut [f32],
    maps: &mut [u8],
    scratch: &mut SlotScratch,
) {
    let has_maps = !maps.is_empty();
    let outcome = env.step(
        action,
        ObservationOut {
            vec: obs,
            maps: has_maps.then_some(&mut *maps),
        },
    );
    scratch.outcome = Some(outcome);
    if outcome.done() {
        scratch.finished = Some(env.episode_summary());
        scratch.terminal_obs.copy_from_slice(obs);
        scratch.terminal_maps.copy_from_slice(maps);
        if let Err(e) = env.reset(ObservationOut {
            vec: obs,
            maps: has_maps.then_some(maps),
        }) {
            scratch.reset_error = Some(e.into());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{preset_names, Profile};
    use crate::rng::{episode_rng, uniform};

    fn config(preset: &str, profile: Profile, steps: u32) -> Arc<EnvConfig> {
        let mut cfg = EnvConfig::preset(preset, profile).unwrap();
        cfg.episode_steps = steps;
        Arc::new(cfg)
    }

    /// Random actions for `steps` vector steps; returns every observation row of env `slot`.
    fn trajectory(v: &mut VecEnv, slot: usize, steps: usize, action_seed: u64) -> Vec<f32> {
        let a = v.action_dim();
        let mut rows = v.obs()[slot * v.obs_dim()..(slot + 1) * v.obs_dim()].to_vec();
        for t in 0..steps {
            let actions: Vec<f32> = (0..v.num_envs())
                .flat_map(|i| {
                    let mut rng = episode_rng(
                        action_seed,
                        v.envs[i].episode_index() * 1_000_000 + t as u64,
                        i as u64,
                    );
                    (0..a)
                        .map(move |_| uniform(&mut rng, -1.0, 1.0) as f32)
                        .collect::<Vec<_>>()
                })
                .collect();
            v.step(&actions).unwrap();
            rows.extend_from_slice(&v.obs()[slot * v.obs_dim()..(slot + 1) * v.obs_dim()]);
            rows.push(v.rewards()[slot]);
        }
        rows
    }

    #[test]
    fn same_seed_same_episode_whatever_the_other_envs() {
        let cfg = config("position_history", Profile::Thesis, 50);
        let mut alone = VecEnv::new(Arc::clone(&cfg), 11, &[5]).unwrap();
        let mut crowd = VecEnv::new(Arc::clone(&cfg), 11, &[0, 9, 5, 3]).unwrap();
        let mut again = VecEnv::new(Arc::clone(&cfg), 11, &[5]).unwrap();
        // Env 5 gets the same actions in every set-up only if actions depend on the env index:
        // the action generator is keyed by the slot, so compare slot 0 of `alone` with slot 2.
        let a = trajectory(&mut alone, 0, 120, 3);
        let b = trajectory(&mut again, 0, 120, 3);
        assert_eq!(a, b, "bit for bit across runs");
        let mut crowd_single = VecEnv::new(Arc::clone(&cfg), 11, &[5, 0]).unwrap();
        assert_eq!(
            trajectory(&mut crowd_single, 0, 120, 3),
            a,
            "bit for bit with another env beside it"
        );
        let other = trajectory(&mut crowd, 0, 120, 3);
        assert_ne!(other, a, "env 0 plays another game");
        let reseeded = VecEnv::new(cfg, 12, &[5]).unwrap().obs().to_vec();
        assert_ne!(reseeded[..], a[..alone.obs_dim()], "another seed, another game");
    }

    #[test]
    fn auto_reset_keeps_the_terminal_observation_and_summary() {
        let cfg = config("pattern_base", Profile::Thesis, 30);
        let mut v = VecEnv::new(cfg, 0, &[0, 1]).unwrap();
        let actions = vec![0.1f32; 2 * v.action_dim()];
        for step in 1..=30 {
            v.step(&actions).unwrap();
            let done = step == 30;
            assert_eq!(v.truncated(), &[done, done][..]);
            assert_eq!(v.terminated(), &[false, false][..]);
            assert_eq!(v.finished().len(), if done { 2 } else { 0 });
        }
        assert_eq!(v.terminal_obs().len(), 2 * v.obs_dim());
        assert_ne!(
            v.terminal_obs()[..v.obs_dim()],
            v.obs()[..v.obs_dim()],
            "obs is the next episode's first"
        );
        assert_eq!(v.finished()[1].slot, 1);
        assert_eq!(v.finished()[0].summary.length, 30);
        assert_eq!(v.env(0).episode_index(), 1);
    }

    #[test]
    fn serial_and_parallel_steps_agree() {
        let cfg = config("pattern_base_maps", Profile::Thesis, 5);
        let mut parallel = VecEnv::new(Arc::clone(&cfg), 3, &[0, 1, 2]).unwrap();
        let mut serial = VecEnv::new(cfg, 3, &[0, 1, 2]).unwrap().with_parallel_min_envs(4);
        let actions: Vec<f32> = (0..12).map(|i| (i as f32 / 6.0) - 1.0).collect();
        for _ in 0..7 {
            parallel.step(&actions).unwrap();
            serial.step(&actions).unwrap();
            assert_eq!(parallel.obs(), serial.obs());
            assert_eq!(parallel.maps(), serial.maps());
            assert_eq!(parallel.rewards(), serial.rewards());
            assert_eq!(parallel.finished(), serial.finished());
            assert_eq!(parallel.terminal_obs(), serial.terminal_obs());
        }
    }

    #[test]
    fn reference_profile_terminates_after_4002_steps_and_starts_from_zeros() {
        let mut v = VecEnv::new(
            Arc::new(EnvConfig::preset("velocity_base", Profile::Reference).unwrap()),
            0,
            &[0],
        )
        .unwrap();
        assert!(v.obs().iter().all(|&x| x == 0.0));
        let actions = [0.3f32, -0.3];
        for _ in 0..4001 {
            v.step(&actions).unwrap();
            assert!(!v.terminated()[0] && !v.truncated()[0]);
        }
        v.step(&actions).unwrap();
        assert!(v.terminated()[0] && !v.truncated()[0]);
    }

    #[test]
    fn observations_stay_in_bounds_for_every_preset() {
        for preset in preset_names() {
            for profile in [Profile::Thesis, Profile::Reference] {
                let mut v = VecEnv::new(config(&preset, profile, 1500), 1, &[0, 1]).unwrap();
                let a = v.action_dim();
                let mut rng = episode_rng(2, 0, 0);
                for _ in 0..1600 {
                    let actions: Vec<f32> = (0..2 * a).map(|_| uniform(&mut rng, -1.0, 1.0) as f32).collect();
                    v.step(&actions).unwrap();
                    for (i, x) in v.obs().iter().chain(v.terminal_obs()).enumerate() {
                        assert!(
                            (0.0..=1.0).contains(x),
                            "{preset}/{profile:?}: entry {} = {x}",
                            i % v.obs_dim()
                        );
                    }
                }
                assert_eq!(
                    v.maps().len(),
                    if preset.ends_with("_maps") {
                        2 * 2 * 60 * 90
                    } else {
                        0
                    }
                );
            }
        }
    }

    #[test]
    fn a_reopened_slot_continues_its_episode_numbering() {
        let cfg = config("pattern_base", Profile::Thesis, 5);
        let mut original = VecEnv::new(Arc::clone(&cfg), 4, &[2]).unwrap();
        for _ in 0..5 {
            original.step(&[0.0; 4]).unwrap();
        }
        assert_eq!(original.env(0).episode_index(), 1);
        let mut reopened = VecEnv::new(cfg, 4, &[2]).unwrap();
        reopened.reset_at_episodes(&[1]).unwrap();
        assert_eq!(
            reopened.obs(),
            original.obs(),
            "episode 1 of env 2, wherever it runs"
        );
        assert!(matches!(
            reopened.reset_at_episodes(&[]),
            Err(SimError::EpisodeCount { expected: 1, got: 0 })
        ));
    }

    #[test]
    fn bad_action_batches_are_refused() {
        use lookout_proto::ActionError;
        let mut v = VecEnv::new(config("position_base", Profile::Thesis, 10), 0, &[0, 1]).unwrap();
        assert!(matches!(
            v.step(&[0.0; 3]),
            Err(SimError::Action(ActionError::Count { expected: 4, got: 3, .. }))
        ));
        assert!(matches!(
            v.step(&[0.0, 0.0, f32::NAN, 0.0]),
            Err(SimError::Action(ActionError::NonFinite { slot: 1, index: 0 }))
        ));
        assert!(v.step(&[0.0; 4]).is_ok(), "the env is still usable");
        assert!(matches!(
            VecEnv::new(config("position_base", Profile::Thesis, 10), 0, &[]),
            Err(SimError::NoEnvs)
        ));
    }
}
