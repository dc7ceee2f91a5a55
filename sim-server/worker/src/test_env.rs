//! A tiny environment for the worker's own tests, so that they need no real simulation and
//! the worker stays honest about knowing none: [`TestServer`] opens sessions of the `count`
//! preset, envs that count their steps.
//!
//! Each env's observation is (steps into the episode / episode steps, its start value), the
//! start value drawn from (run seed, env index, episode); the reward is the sum of the env's
//! actions. An episode is truncated after `episode_steps` steps (10 unless the overrides say
//! `episode_steps = N`, the only key) and the env resets itself. The envs render a frame of
//! 12 x 8 m, filled with the step count, and play the scripted policies `still` and `push`.
//! Each episode reports one metric, `mean_reward` (its return over its length).

use std::sync::atomic::AtomicBool;

use lookout_env_api::{EnvError, EnvServer, ResetStart, ServedEnvs, StepOutputs, StepThreads};
use lookout_proto::{
    Better, EnvSpec, EpisodeEnd, ErrorCode, EvaluateReply, EvaluateRequest, GameResult, MetricSpec, ObsPart,
    OpenRequest, Spaces,
};
use rayon::ThreadPool;
use serde_json::json;

/// The one preset.
pub(crate) const PRESET: &str = "count";
/// Action values per env.
pub(crate) const ACTION_DIM: usize = 4;
/// Observation values per env.
const OBS_DIM: usize = 2;
/// Episode steps unless the overrides say otherwise.
const EPISODE_STEPS: u32 = 10;
/// The scripted policies: `still` acts 0, `push` acts 1.
const POLICIES: [&str; 2] = ["still", "push"];

/// The one metric of every episode.
fn metrics() -> Vec<MetricSpec> {
    vec![MetricSpec {
        name: "mean_reward".to_owned(),
        label: "mean reward".to_owned(),
        unit: "1".to_owned(),
        better: Better::Higher,
        headline: true,
    }]
}

/// Opens `count` sessions.
#[derive(Debug, Default)]
pub(crate) struct TestServer;

/// The episode steps of `overrides` (`episode_steps = N` lines, N >= 1).
fn episode_steps(overrides: &str) -> Result<u32, EnvError> {
    let invalid = |problem: String| {
        EnvError::new(
            ErrorCode::InvalidConfig,
            format!("invalid configuration: {problem}"),
        )
    };
    let mut steps = EPISODE_STEPS;
    for line in overrides.lines().filter(|line| !line.trim().is_empty()) {
        let (key, value) = line.split_once('=').unwrap_or((line, ""));
        if key.trim() != "episode_steps" {
            return Err(invalid(format!("unknown key `{}`", key.trim())));
        }
        steps = value.trim().parse().ok().filter(|&n| n >= 1).ok_or_else(|| {
            invalid(format!(
                "episode_steps = {}: give a whole number of at least 1",
                value.trim()
            ))
        })?;
    }
    Ok(steps)
}

/// Checks the preset and profile of a request and returns its episode steps.
fn resolve(preset: &str, overrides: &str, profile: &str) -> Result<u32, EnvError> {
    if preset != PRESET {
        return Err(EnvError::new(
            ErrorCode::UnknownPreset,
            format!("unknown preset `{preset}`; this worker serves `{PRESET}`"),
        ));
    }
    if !matches!(profile, "" | "default") {
        return Err(EnvError::new(
            ErrorCode::InvalidConfig,
            format!("invalid configuration: unknown profile `{profile}`"),
        ));
    }
    episode_steps(overrides)
}

/// The start value of episode `episode` of env `index` in run `seed`, in [0, 1).
fn start_value(seed: u64, index: u64, episode: u64) -> f32 {
    (seed
        .wrapping_mul(31)
        .wrapping_add(index.wrapping_mul(7))
        .wrapping_add(episode)
        % 16) as f32
        / 16.0
}

impl EnvServer for TestServer {
    fn presets(&self) -> Vec<String> {
        vec![PRESET.to_owned()]
    }

    fn profiles(&self) -> Vec<String> {
        vec!["default".to_owned()]
    }

    fn default_profile(&self) -> String {
        "default".to_owned()
    }

    fn scripted_policies(&self) -> Vec<String> {
        POLICIES.map(str::to_owned).to_vec()
    }

    fn open(&self, request: &OpenRequest, _threads: &StepThreads) -> Result<Box<dyn ServedEnvs>, EnvError> {
        let episode_steps = resolve(&request.preset, &request.config_overrides, &request.profile)?;
        Ok(Box::new(Counters::new(request, episode_steps)))
    }

    fn evaluate(
        &self,
        request: &EvaluateRequest,
        _pool: &ThreadPool,
        _cancel: &AtomicBool,
    ) -> Result<EvaluateReply, EnvError> {
        let episode_steps = resolve(&request.preset, &request.config_overrides, &request.profile)?;
        let action = match POLICIES.iter().position(|&p| p == request.policy) {
            Some(i) => i as f64,
            None => {
                return Err(EnvError::new(
                    ErrorCode::BadRequest,
                    format!(
                        "unknown scripted policy `{}`; this env plays {}",
                        request.policy,
                        POLICIES.join(", ")
                    ),
                ))
            }
        };
        Ok(EvaluateReply {
            preset: PRESET.to_owned(),
            profile: "default".to_owned(),
            coverage_cells_per_m: 0,
            coverage_rows: 0,
            coverage_cols: 0,
            metrics: metrics(),
            games: request
                .games
                .iter()
                .map(|&game| GameResult {
                    game,
                    episode_return: action * (ACTION_DIM as f64) * f64::from(episode_steps),
                    length: episode_steps,
                    metrics: vec![action * (ACTION_DIM as f64)],
                    field_coverage: 0.0,
                    coverage_counts: Vec::new(),
                })
                .collect(),
        })
    }

    fn name(&self) -> String {
        PRESET.to_owned()
    }
}

/// One session's counting envs.
struct Counters {
    spec: EnvSpec,
    seed: u64,
    indices: Vec<u64>,
    episodes: Vec<u64>,
    steps: Vec<u32>,
    returns: Vec<f64>,
    /// (episode, length) of each env's last finished episode.
    last_finished: Vec<Option<(u64, u32)>>,
    obs: Vec<f32>,
    rewards: Vec<f32>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    terminal_obs: Vec<f32>,
    finished: Vec<EpisodeEnd>,
}

impl Counters {
    fn new(request: &OpenRequest, episode_steps: u32) -> Counters {
        let n = request.env_indices.len();
        Counters {
            spec: EnvSpec {
                preset: PRESET.to_owned(),
                profile: "default".to_owned(),
                spaces: Spaces {
                    obs_dim: OBS_DIM as u32,
                    obs_parts: vec![ObsPart {
                        name: "progress_start".to_owned(),
                        dims: OBS_DIM as u32,
                    }],
                    map_shape: None,
                    action_dim: ACTION_DIM as u32,
                    action_low: -1.0,
                    action_high: 1.0,
                },
                episode_steps,
                dt_s: 0.1,
                metrics: metrics(),
                config_toml: format!("episode_steps = {episode_steps}\n"),
            },
            seed: request.run_seed,
            indices: request.env_indices.iter().map(|&i| u64::from(i)).collect(),
            episodes: vec![0; n],
            steps: vec![0; n],
            returns: vec![0.0; n],
            last_finished: vec![None; n],
            obs: vec![0.0; n * OBS_DIM],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            terminal_obs: Vec::new(),
            finished: Vec::new(),
        }
    }

    /// Env `slot` starts its episode `episode`.
    fn start(&mut self, slot: usize, episode: u64) {
        self.episodes[slot] = episode;
        self.steps[slot] = 0;
        self.returns[slot] = 0.0;
        self.obs[slot * OBS_DIM] = 0.0;
        self.obs[slot * OBS_DIM + 1] = start_value(self.seed, self.indices[slot], episode);
    }
}

impl ServedEnvs for Counters {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn num_envs(&self) -> usize {
        self.indices.len()
    }

    fn reset(&mut self, start: ResetStart<'_>) -> Result<(), EnvError> {
        if let ResetStart::Reseed(seed) = start {
            self.seed = seed;
        }
        for slot in 0..self.num_envs() {
            let episode = match start {
                ResetStart::Reseed(_) => 0,
                ResetStart::Episodes(first) => first[slot],
                ResetStart::Next => self.episodes[slot] + 1,
            };
            self.start(slot, episode);
        }
        self.rewards.fill(0.0);
        self.terminated.fill(false);
        self.truncated.fill(false);
        self.terminal_obs.clear();
        self.finished.clear();
        Ok(())
    }

    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        self.terminal_obs.clear();
        self.finished.clear();
        let episode_steps = self.spec.episode_steps;
        for (slot, row) in actions.chunks(ACTION_DIM).enumerate() {
            self.steps[slot] += 1;
            self.rewards[slot] = row.iter().sum();
            self.returns[slot] += f64::from(self.rewards[slot]);
            self.obs[slot * OBS_DIM] = self.steps[slot] as f32 / episode_steps as f32;
            self.truncated[slot] = self.steps[slot] >= episode_steps;
            if self.truncated[slot] {
                self.terminal_obs
                    .extend_from_slice(&self.obs[slot * OBS_DIM..(slot + 1) * OBS_DIM]);
                self.finished.push(EpisodeEnd {
                    slot: slot as u32,
                    length: self.steps[slot],
                    episode_return: self.returns[slot],
                    worker_lost: false,
                });
                self.last_finished[slot] = Some((self.episodes[slot], self.steps[slot]));
                self.start(slot, self.episodes[slot] + 1);
            }
        }
        Ok(())
    }

    fn outputs(&self) -> StepOutputs<'_> {
        StepOutputs {
            obs: &self.obs,
            maps: &[],
            rewards: &self.rewards,
            terminated: &self.terminated,
            truncated: &self.truncated,
            terminal_obs: &self.terminal_obs,
            terminal_maps: &[],
        }
    }

    fn finished_episodes(&self, ends: &mut Vec<EpisodeEnd>, metrics: &mut Vec<f64>) {
        ends.extend_from_slice(&self.finished);
        metrics.extend(
            self.finished
                .iter()
                .map(|e| e.episode_return / f64::from(e.length.max(1))),
        );
    }

    fn attribute_names(&self) -> &'static [&'static str] {
        &["episode_index", "last_episode"]
    }

    fn attribute(&self, name: &str, slot: usize) -> Option<serde_json::Value> {
        Some(match name {
            "episode_index" => json!(self.episodes[slot]),
            "last_episode" => self.last_finished[slot].map_or(
                serde_json::Value::Null,
                |(episode, length)| json!({"episode_index": episode, "length": length}),
            ),
            _ => return None,
        })
    }

    fn frame_size_px(&self, px_per_m: u32) -> Option<(u32, u32)> {
        Some((12 * px_per_m, 8 * px_per_m))
    }

    fn render(&mut self, slot: usize, px_per_m: u32, frames: &mut Vec<u8>) -> Result<(), EnvError> {
        let (width, height) = self.frame_size_px(px_per_m).expect("the envs render");
        let fill = u8::try_from(self.steps[slot]).unwrap_or(u8::MAX);
        frames.resize(frames.len() + width as usize * height as usize * 3, fill);
        Ok(())
    }
}
