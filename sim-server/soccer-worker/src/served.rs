//! How a `lookout-worker` serves the soccer world: [`SoccerServer`] implements the worker's
//! [`EnvServer`] (configurations from open and evaluate requests, game logs only from allowed
//! directories, baseline games) and `SoccerEnvs` its [`ServedEnvs`] (a [`VecEnv`] with its
//! [`EnvSpec`], attributes and frames). The wire form of the soccer metrics
//! ([`episode_metrics`]) is defined here, once.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use lookout_env_api::{EnvError, EnvServer, ResetStart, ServedEnvs, StepOutputs, StepThreads};
use lookout_proto::{
    EnvSpec, EpisodeEnd, EpisodeMetrics, ErrorCode, EvaluateReply, EvaluateRequest, GameResult, ObsPart,
    OpenRequest,
};
use rayon::ThreadPool;
use serde_json::json;

use lookout_sim::{ACTION_HIGH, ACTION_LOW};
use lookout_sim::{evaluate_games, BaselineKind};
use lookout_sim::{preset_names, ConfigError, ConfigFile, ConfigFormat, EnvConfig, Profile};
use lookout_sim::CoverageCounts;
use lookout_sim::SimError;
use lookout_sim::EvaluatedGame;
use lookout_sim::map_shape;
use lookout_sim::EpisodeSummary;
use lookout_sim::GameLog;
use lookout_sim::Renderer;
use lookout_sim::VecEnv;

/// Most env steps one evaluate request plays (games x episode steps): 64 games of 40,000
/// steps (10 x the thesis episode), a few seconds of one core.
pub const MAX_EVALUATE_STEPS: u64 = 64 * 40_000;

/// The soccer attributes of every env, after the worker's own (`preset`, `profile`, ...).
const ATTRIBUTES: &[&str] = &["episode_index", "episode_summary", "coverage"];

/// The profile a learner gets when it names none: the `game` profile, what a team trains a
/// head policy on (the simulation library's own default, [`Profile::default`], stays the
/// thesis'). Workers advertise it in their `WorkerInfo`.
pub const SERVED_DEFAULT_PROFILE: Profile = Profile::Game;

/// What a worker serves of the soccer world.
#[derive(Debug, Clone, Default)]
pub struct SoccerServer {
    game_log_dirs: Vec<PathBuf>,
}

impl SoccerServer {
    /// A server that loads game logs named by a learner only inside `game_log_dirs`
    /// (canonical paths; empty: none). Game logs are paths on the worker's machine, so a
    /// learner could otherwise make the worker open any file.
    pub fn new(game_log_dirs: Vec<PathBuf>) -> SoccerServer {
        SoccerServer { game_log_dirs }
    }

    /// The resolved configuration and profile of a preset, its TOML overrides and a profile
    /// name (empty: [`SERVED_DEFAULT_PROFILE`]).
    fn resolve(&self, preset: &str, overrides: &str, profile: &str) -> Result<(EnvConfig, Profile), EnvError> {
        let profile: Profile = match profile {
            "" => SERVED_DEFAULT_PROFILE,
            name => name.parse().map_err(config_error)?,
        };
        let file = ConfigFile::parse(overrides, ConfigFormat::Toml, "config_overrides").map_err(config_error)?;
        let cfg = file.resolve(Some(preset), Some(profile)).map_err(config_error)?;
        for log in &cfg.motion.game_logs {
            check_game_log(log, &self.game_log_dirs)?;
        }
        Ok((cfg, profile))
    }
}

impl EnvServer for SoccerServer {
    fn presets(&self) -> Vec<String> {
        preset_names()
    }

    fn profiles(&self) -> Vec<String> {
        Profile::ALL.iter().map(|p| p.name().to_owned()).collect()
    }

    fn default_profile(&self) -> String {
        SERVED_DEFAULT_PROFILE.name().to_owned()
    }

    fn scripted_policies(&self) -> Vec<String> {
        BaselineKind::ALL.iter().map(|k| k.name().to_owned()).collect()
    }

    fn open(&self, request: &OpenRequest, threads: &StepThreads) -> Result<Box<dyn ServedEnvs>, EnvError> {
        let (cfg, profile) = self.resolve(&request.preset, &request.config_overrides, &request.profile)?;
        let indices: Vec<u64> = request.env_indices.iter().map(|&i| u64::from(i)).collect();
        let envs = VecEnv::new(Arc::new(cfg), request.run_seed, &indices)
            .map_err(sim_error)?
            .with_thread_pool(Arc::clone(&threads.pool))
            .with_parallel_min_envs(threads.parallel_min_envs);
        let spec = env_spec(&envs, &request.preset, profile);
        Ok(Box::new(SoccerEnvs {
            envs,
            spec,
            renderer: None,
            frame: Vec::new(),
        }))
    }

    fn evaluate(
        &self,
        request: &EvaluateRequest,
        pool: &ThreadPool,
        cancel: &AtomicBool,
    ) -> Result<EvaluateReply, EnvError> {
        let (cfg, _) = self.resolve(&request.preset, &request.config_overrides, &request.profile)?;
        let steps = u64::from(cfg.episode_steps).saturating_mul(request.games.len() as u64);
        if steps > MAX_EVALUATE_STEPS {
            return Err(EnvError::new(
                ErrorCode::InvalidConfig,
                format!(
                    "invalid configuration: {} games of {} steps are {steps} env steps, over the {MAX_EVALUATE_STEPS} \
                     one evaluate request may play; send fewer games per request or shorter episodes",
                    request.games.len(),
                    cfg.episode_steps
                ),
            ));
        }
        let kind: BaselineKind = request
            .policy
            .parse()
            .map_err(|message: String| EnvError::new(ErrorCode::BadRequest, message))?;
        let games = pool
            .install(|| evaluate_games(Arc::new(cfg), kind, request.run_seed, &request.games, cancel))
            .map_err(sim_error)?;
        Ok(evaluate_reply(&games))
    }

    fn name(&self) -> String {
        "soccer".to_owned()
    }
}

/// A configuration error as the learner sees it: an unknown preset lists the ones that exist.
fn config_error(err: ConfigError) -> EnvError {
    match err {
        ConfigError::UnknownPreset { .. } => EnvError::new(ErrorCode::UnknownPreset, err.to_string()),
        other => EnvError::new(ErrorCode::InvalidConfig, format!("invalid configuration: {other}")),
    }
}

fn sim_error(err: SimError) -> EnvError {
    match err {
        SimError::Config(err) => config_error(err),
        other => EnvError::new(ErrorCode::Internal, format!("simulation error: {other}")),
    }
}

/// Accepts a game log (a base path: `<base>.x3d` + `<base>.json`) only inside an allowed
/// directory, after resolving `..` and symbolic links.
fn check_game_log(base: &Path, game_log_dirs: &[PathBuf]) -> Result<(), EnvError> {
    let refuse = |problem: String| {
        config_error(ConfigError::InvalidValue {
            key: "motion.game_logs".into(),
            problem,
        })
    };
    if game_log_dirs.is_empty() {
        return Err(refuse(
            "this worker loads no game logs named by a learner (they are paths on the worker's \
             machine); start it with `--game-log-dir DIR` to allow the logs in DIR"
                .into(),
        ));
    }
    for file in GameLog::files(base) {
        let resolved = file
            .canonicalize()
            .map_err(|err| refuse(format!("game log {}: {err}", file.display())))?;
        if !game_log_dirs.iter().any(|dir| resolved.starts_with(dir)) {
            return Err(refuse(format!(
                "game log {} is outside the directories this worker allows (--game-log-dir {})",
                file.display(),
                game_log_dirs
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    Ok(())
}

fn to_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// The spaces and resolved configuration of `envs`, opened as `preset` under `profile`.
fn env_spec(envs: &VecEnv, preset: &str, profile: Profile) -> EnvSpec {
    let cfg = envs.config();
    let map_shape = map_shape(&cfg.observation.maps).map(|shape| shape.map(to_u32));
    debug_assert_eq!(map_shape.map_or(0, |[c, r, w]| (c * r * w) as usize), envs.map_len());
    EnvSpec {
        preset: preset.to_owned(),
        profile: profile.name().to_owned(),
        obs_dim: to_u32(envs.obs_dim()),
        obs_parts: envs
            .layout()
            .parts()
            .iter()
            .map(|part| ObsPart {
                name: part.name().to_owned(),
                dims: to_u32(part.dims()),
            })
            .collect(),
        map_shape,
        action_dim: to_u32(envs.action_dim()),
        action_low: ACTION_LOW,
        action_high: ACTION_HIGH,
        episode_steps: cfg.episode_steps,
        dt_s: cfg.dt_s,
        config_toml: cfg.to_toml(),
    }
}

/// The wire form of an episode's thesis metrics.
pub(crate) fn episode_metrics(s: &EpisodeSummary) -> EpisodeMetrics {
    EpisodeMetrics {
        mean_ball_confidence: s.mean_ball_confidence,
        std_ball_confidence: s.std_ball_confidence,
        mean_robot_confidence: s.mean_robot_confidence,
        std_robot_confidence: s.std_robot_confidence,
        ball_visible_fraction: s.ball_visible_fraction,
        mean_visible_robots: s.mean_visible_robots,
        ball_localised_fraction: s.ball_localised_fraction,
        robots_localised_fraction: s.robots_localised_fraction,
    }
}

/// The wire form of evaluated games.
fn evaluate_reply(games: &[EvaluatedGame]) -> EvaluateReply {
    let grid = games.iter().find_map(|g| g.coverage.as_ref()).map(|c| c.grid());
    EvaluateReply {
        coverage_rows: grid.map_or(0, |g| to_u32(g.rows)),
        coverage_cols: grid.map_or(0, |g| to_u32(g.cols)),
        games: games
            .iter()
            .map(|g| GameResult {
                game: g.game,
                episode_return: g.summary.episode_return,
                length: g.summary.length,
                metrics: episode_metrics(&g.summary),
                field_coverage: g.coverage.as_ref().map_or(0.0, CoverageCounts::field_coverage),
                coverage_counts: g.coverage.as_ref().map_or_else(Vec::new, |c| c.counts().to_vec()),
            })
            .collect(),
    }
}

/// One session's soccer envs.
struct SoccerEnvs {
    envs: VecEnv,
    spec: EnvSpec,
    /// The renderer of the last render request, with its scale.
    renderer: Option<(u32, Renderer)>,
    /// One frame, reused.
    frame: Vec<u8>,
}

impl ServedEnvs for SoccerEnvs {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn num_envs(&self) -> usize {
        self.envs.num_envs()
    }

    fn reset(&mut self, start: ResetStart<'_>) -> Result<(), EnvError> {
        match start {
            ResetStart::Reseed(seed) => self.envs.reset_all(Some(seed)),
            ResetStart::Episodes(first) => self.envs.reset_at_episodes(first),
            ResetStart::Next => self.envs.reset_all(None),
        }
        .map_err(sim_error)
    }

    fn step(&mut self, actions: &[f32]) -> Result<(), EnvError> {
        self.envs.step(actions).map_err(sim_error)
    }

    fn outputs(&self) -> StepOutputs<'_> {
        let envs = &self.envs;
        StepOutputs {
            obs: envs.obs(),
            maps: envs.maps(),
            rewards: envs.rewards(),
            terminated: envs.terminated(),
            truncated: envs.truncated(),
            terminal_obs: envs.terminal_obs(),
            terminal_maps: envs.terminal_maps(),
        }
    }

    fn finished_episodes(&self, out: &mut Vec<EpisodeEnd>) {
        out.extend(self.envs.finished().iter().map(|finished| EpisodeEnd {
            slot: to_u32(finished.slot),
            length: finished.summary.length,
            episode_return: finished.summary.episode_return,
            metrics: episode_metrics(&finished.summary),
            worker_lost: false,
        }));
    }

    fn attribute_names(&self) -> &'static [&'static str] {
        ATTRIBUTES
    }

    fn attribute(&self, name: &str, slot: usize) -> Option<serde_json::Value> {
        let env = self.envs.env(slot);
        Some(match name {
            "episode_index" => json!(env.episode_index()),
            "episode_summary" => json!(env.episode_summary()),
            "coverage" => env
                .finished_coverage()
                .map_or(serde_json::Value::Null, |(episode, c)| {
                    let grid = c.grid();
                    json!({
                        "episode_index": episode,
                        "cells_per_m": grid.cells_per_m,
                        "rows": grid.rows,
                        "cols": grid.cols,
                        "field_coverage": c.field_coverage(),
                        "counts": c.counts(),
                    })
                }),
            _ => return None,
        })
    }

    fn frame_size_px(&self, px_per_m: u32) -> Option<(u32, u32)> {
        Some(Renderer::frame_size_px(px_per_m))
    }

    fn render(&mut self, slot: usize, px_per_m: u32, frames: &mut Vec<u8>) -> Result<(), EnvError> {
        if !matches!(self.renderer, Some((px, _)) if px == px_per_m) {
            self.renderer = Some((px_per_m, Renderer::new(px_per_m)));
        }
        let (_, renderer) = self.renderer.as_mut().expect("made above");
        let view = self.envs.env(slot).view();
        let caption = view.caption();
        let frame = &mut self.frame;
        view.with_scene(Some(&caption), |scene| renderer.rgb_frame(scene, frame));
        frames.extend_from_slice(frame);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_request(overrides: &str) -> OpenRequest {
        OpenRequest {
            learner_id: "l".into(),
            session_id: 1,
            preset: "pattern_base".into(),
            config_overrides: overrides.into(),
            profile: "default".into(),
            run_seed: 5,
            env_indices: vec![0],
            first_episodes: vec![],
        }
    }

    fn resolve(server: &SoccerServer, r: &OpenRequest) -> Result<(EnvConfig, Profile), EnvError> {
        server.resolve(&r.preset, &r.config_overrides, &r.profile)
    }

    #[test]
    fn the_spec_describes_the_envs() {
        let cfg = Arc::new(EnvConfig::preset("pattern_base_maps", Profile::Thesis).unwrap());
        let envs = VecEnv::new(cfg, 0, &[0]).unwrap();
        let spec = env_spec(&envs, "pattern_base_maps", Profile::Thesis);
        assert_eq!(spec.obs_dim as usize, envs.obs_dim());
        assert_eq!(spec.obs_parts.iter().map(|p| p.dims).sum::<u32>(), spec.obs_dim);
        assert_eq!(spec.map_len(), envs.map_len());
        assert_eq!(spec.map_shape, Some([2, 60, 90]));
        assert_eq!(
            (spec.action_dim, spec.action_low, spec.action_high),
            (4, -1.0, 1.0)
        );
        assert_eq!(spec.profile, "thesis");
        let back: EnvConfig = toml::from_str(&spec.config_toml).unwrap();
        assert_eq!(&back, envs.config());
    }

    #[test]
    fn a_request_naming_no_profile_gets_the_advertised_default() {
        let server = SoccerServer::default();
        let (_, profile) = resolve(&server, &OpenRequest { profile: String::new(), ..open_request("") }).unwrap();
        assert_eq!(profile.name(), server.default_profile());
        assert_eq!(profile, Profile::Game);
        assert!(server.profiles().contains(&server.default_profile()));
        assert_eq!(server.scripted_policies(), ["entropy", "static-pattern", "random", "track-search"]);
    }

    #[test]
    fn configuration_errors_name_the_problem() {
        let server = SoccerServer::default();
        let mut request = open_request("[reward]\nball_visble = 1.0\n");
        let err = resolve(&server, &request).unwrap_err();
        assert_eq!(err.code, ErrorCode::InvalidConfig);
        assert!(err.to_string().contains("reward.ball_visble"), "{err}");
        request.config_overrides.clear();
        request.preset = "nope".into();
        assert_eq!(resolve(&server, &request).unwrap_err().code, ErrorCode::UnknownPreset);
        request.preset = "pattern_base".into();
        request.profile = "weird".into();
        assert_eq!(resolve(&server, &request).unwrap_err().code, ErrorCode::InvalidConfig);
    }

    #[test]
    fn game_logs_load_only_from_allowed_directories() {
        let dir = tempfile::tempdir().unwrap();
        let allowed = dir.path().join("allowed");
        std::fs::create_dir_all(&allowed).unwrap();
        for file in [
            allowed.join("game.json"),
            allowed.join("game.x3d"),
            dir.path().join("secret.json"),
            dir.path().join("secret.x3d"),
        ] {
            std::fs::write(file, "{}").unwrap();
        }
        let names = |base: &Path| format!("[motion]\ngame_logs = [{:?}]\n", base.display().to_string());
        let inside = open_request(&names(&allowed.join("game")));
        let escaping = open_request(&names(&allowed.join("../secret")));
        let refused = resolve(&SoccerServer::default(), &inside).unwrap_err().to_string();
        assert!(refused.contains("--game-log-dir"), "{refused}");
        let server = SoccerServer::new(vec![allowed.canonicalize().unwrap()]);
        let (cfg, _) = resolve(&server, &inside).unwrap();
        assert_eq!(cfg.motion.game_logs, [allowed.join("game")]);
        let outside = resolve(&server, &escaping).unwrap_err().to_string();
        assert!(outside.contains("outside the directories"), "{outside}");
        let missing = resolve(&server, &open_request(&names(&allowed.join("nope"))));
        assert!(missing.unwrap_err().to_string().contains("nope.x3d"));
    }

    #[test]
    fn episode_ends_carry_the_summary_of_the_finished_episode() {
        let threads = StepThreads {
            pool: Arc::new(rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap()),
            parallel_min_envs: 0,
        };
        let mut envs = SoccerServer::default()
            .open(&open_request("episode_steps = 2\n"), &threads)
            .unwrap();
        envs.reset(ResetStart::Next).unwrap();
        let mut ends = Vec::new();
        for _ in 0..2 {
            envs.step(&[0.0; 4]).unwrap();
            ends.clear();
            envs.finished_episodes(&mut ends);
        }
        assert_eq!(ends.len(), 1);
        assert_eq!((ends[0].slot, ends[0].length, ends[0].worker_lost), (0, 2, false));
        assert!((0.0..=1.0).contains(&ends[0].metrics.mean_ball_confidence));
    }
}
