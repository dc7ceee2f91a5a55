//! How a `lookout-worker` serves the soccer world: [`SoccerServer`] implements the worker's
//! [`EnvServer`] (configurations from open and evaluate requests, game logs only from allowed
//! directories, baseline games) and `SoccerEnvs` its [`ServedEnvs`] (a [`VecEnv`] with its
//! [`EnvSpec`], attributes and frames). The soccer metrics a worker reports
//! ([`SOCCER_METRICS`], their names, labels and units, and each episode's values) are defined
//! here, once.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use lookout_env_api::{EnvError, EnvServer, ResetStart, ServedEnvs, StepOutputs, StepThreads};
use lookout_proto::{
    Better, EnvSpec, EpisodeEnd, ErrorCode, EvaluateReply, EvaluateRequest, GameResult, MetricSpec,
    OpenRequest,
};
use rayon::ThreadPool;
use serde_json::json;

use lookout_sim::EpisodeSummary;
use lookout_sim::EvaluatedGame;
use lookout_sim::GameLog;
use lookout_sim::Renderer;
use lookout_sim::SimError;
use lookout_sim::VecEnv;
use lookout_sim::{evaluate_games, BaselineKind};
use lookout_sim::{preset_names, ConfigError, ConfigFile, ConfigFormat, EnvConfig, Profile};
use lookout_sim::{CoverageCounts, EVALUATION_CELLS_PER_M};

/// Most env steps one evaluate request plays (games x episode steps): 64 games of 40,000
/// steps (10 x the thesis episode), a few seconds of one core.
pub const MAX_EVALUATE_STEPS: u64 = 64 * 40_000;

/// The soccer attributes of every env, after the worker's own (`preset`, `profile`, ...).
const ATTRIBUTES: &[&str] = &["episode_index", "episode_summary", "coverage"];

/// The preset an evaluate request naming none plays: the baselines act through the `position`
/// action space.
pub const SCRIPTED_POLICY_PRESET: &str = "position_base";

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
    fn resolve(
        &self,
        preset: &str,
        overrides: &str,
        profile: &str,
    ) -> Result<(EnvConfig, Profile), EnvError> {
        let profile: Profile = match profile {
            "" => SERVED_DEFAULT_PROFILE,
            name => name.parse().map_err(config_error)?,
        };
        let file =
            ConfigFile::parse(overrides, ConfigFormat::Toml, "config_overrides").map_err(config_error)?;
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

    /// Field coverage counts at [`EVALUATION_CELLS_PER_M`], as `lookout-deploy eval` counts
    /// them.
    fn evaluation_overrides(&self) -> String {
        format!("[metrics]\ncoverage_cells_per_m = {EVALUATION_CELLS_PER_M}\n")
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
        let preset = match request.preset.as_str() {
            "" => SCRIPTED_POLICY_PRESET,
            named => named,
        };
        let (cfg, profile) = self.resolve(preset, &request.config_overrides, &request.profile)?;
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
        Ok(evaluate_reply(&games, preset, profile))
    }

    fn name(&self) -> String {
        "soccer".to_owned()
    }
}

/// A configuration error as the learner sees it: an unknown preset lists the ones that exist.
fn config_error(err: ConfigError) -> EnvError {
    match err {
        ConfigError::UnknownPreset { .. } => EnvError::new(ErrorCode::UnknownPreset, err.to_string()),
        other => EnvError::new(
            ErrorCode::InvalidConfig,
            format!("invalid configuration: {other}"),
        ),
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
    EnvSpec {
        preset: preset.to_owned(),
        profile: profile.name().to_owned(),
        spaces: lookout_sim::spaces(cfg),
        episode_steps: cfg.episode_steps,
        dt_s: cfg.dt_s,
        metrics: metric_specs(),
        config_toml: cfg.to_toml(),
    }
}

/// One soccer metric: its wire description and how an episode's summary gives its value.
pub struct SoccerMetric {
    /// The metric's name (the key of infos, evaluation files and reports).
    pub name: &'static str,
    /// Its label in tables (its summary key with `_` for spaces).
    pub label: &'static str,
    /// Which way is better.
    pub better: Better,
    /// A headline metric of comparisons.
    pub headline: bool,
    /// Its value for a finished episode.
    pub value: fn(&EpisodeSummary) -> f64,
}

/// The metrics a soccer worker reports for every episode, in wire order: the thesis' four
/// (ball and robot confidence, ball in view, robots in view), the localised fractions of SPEC
/// section 12.3, then the two spreads, which describe an episode and are not compared.
pub const SOCCER_METRICS: [SoccerMetric; 8] = [
    metric(
        "mean_ball_confidence",
        "ball confidence",
        Better::Higher,
        true,
        |s| s.mean_ball_confidence,
    ),
    metric(
        "mean_robot_confidence",
        "robot confidence",
        Better::Higher,
        true,
        |s| s.mean_robot_confidence,
    ),
    metric(
        "ball_localised_fraction",
        "ball localised",
        Better::Higher,
        true,
        |s| s.ball_localised_fraction,
    ),
    metric(
        "robots_localised_fraction",
        "robots localised",
        Better::Higher,
        true,
        |s| s.robots_localised_fraction,
    ),
    metric(
        "ball_visible_fraction",
        "ball visible fraction",
        Better::Higher,
        false,
        |s| s.ball_visible_fraction,
    ),
    metric(
        "mean_visible_robots",
        "visible robots",
        Better::Higher,
        false,
        |s| s.mean_visible_robots,
    ),
    metric(
        "std_ball_confidence",
        "ball confidence spread",
        Better::Neither,
        false,
        |s| s.std_ball_confidence,
    ),
    metric(
        "std_robot_confidence",
        "robot confidence spread",
        Better::Neither,
        false,
        |s| s.std_robot_confidence,
    ),
];

const fn metric(
    name: &'static str,
    label: &'static str,
    better: Better,
    headline: bool,
    value: fn(&EpisodeSummary) -> f64,
) -> SoccerMetric {
    SoccerMetric {
        name,
        label,
        better,
        headline,
        value,
    }
}

/// The wire descriptions of [`SOCCER_METRICS`] (every value is a fraction or a mean count, so
/// the unit is `"1"` but for the robots in view).
pub fn metric_specs() -> Vec<MetricSpec> {
    SOCCER_METRICS
        .iter()
        .map(|m| MetricSpec {
            name: m.name.to_owned(),
            label: m.label.to_owned(),
            unit: if m.name == "mean_visible_robots" {
                "robots"
            } else {
                "1"
            }
            .to_owned(),
            better: m.better,
            headline: m.headline,
        })
        .collect()
}

/// Appends the values of [`SOCCER_METRICS`] for one episode.
fn push_metric_values(summary: &EpisodeSummary, out: &mut Vec<f64>) {
    out.extend(SOCCER_METRICS.iter().map(|m| (m.value)(summary)));
}

/// The wire form of evaluated games.
fn evaluate_reply(games: &[EvaluatedGame], preset: &str, profile: Profile) -> EvaluateReply {
    let grid = games.iter().find_map(|g| g.coverage.as_ref()).map(|c| c.grid());
    EvaluateReply {
        preset: preset.to_owned(),
        profile: profile.name().to_owned(),
        coverage_cells_per_m: grid.map_or(0, |g| g.cells_per_m),
        coverage_rows: grid.map_or(0, |g| to_u32(g.rows)),
        coverage_cols: grid.map_or(0, |g| to_u32(g.cols)),
        metrics: metric_specs(),
        games: games
            .iter()
            .map(|g| GameResult {
                game: g.game,
                episode_return: g.summary.episode_return,
                length: g.summary.length,
                metrics: {
                    let mut values = Vec::with_capacity(SOCCER_METRICS.len());
                    push_metric_values(&g.summary, &mut values);
                    values
                },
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

    fn finished_episodes(&self, ends: &mut Vec<EpisodeEnd>, metrics: &mut Vec<f64>) {
        for finished in self.envs.finished() {
            ends.push(EpisodeEnd {
                slot: to_u32(finished.slot),
                length: finished.summary.length,
                episode_return: finished.summary.episode_return,
                worker_lost: false,
            });
            push_metric_values(&finished.summary, metrics);
        }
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
            learner_share: lookout_proto::KeyShare([1; 32]),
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
        let spaces = &spec.spaces;
        assert_eq!(spaces.obs_dim as usize, envs.obs_dim());
        assert_eq!(spaces.map_len(), envs.map_len());
        assert_eq!(spaces.map_shape, Some([2, 60, 90]));
        assert_eq!(
            (spaces.action_dim, spaces.action_low, spaces.action_high),
            (4, -1.0, 1.0)
        );
        assert_eq!(spec.profile, "thesis");
        let back: EnvConfig = toml::from_str(&spec.config_toml).unwrap();
        assert_eq!(&back, envs.config());
    }

    #[test]
    fn a_request_naming_no_profile_gets_the_advertised_default() {
        let server = SoccerServer::default();
        let (_, profile) = resolve(
            &server,
            &OpenRequest {
                profile: String::new(),
                ..open_request("")
            },
        )
        .unwrap();
        assert_eq!(profile.name(), server.default_profile());
        assert_eq!(profile, Profile::Game);
        assert!(server.profiles().contains(&server.default_profile()));
        assert_eq!(
            server.scripted_policies(),
            ["entropy", "static-pattern", "random", "track-search"]
        );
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
        assert_eq!(
            resolve(&server, &request).unwrap_err().code,
            ErrorCode::UnknownPreset
        );
        request.preset = "pattern_base".into();
        request.profile = "weird".into();
        assert_eq!(
            resolve(&server, &request).unwrap_err().code,
            ErrorCode::InvalidConfig
        );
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
        let refused = resolve(&SoccerServer::default(), &inside)
            .unwrap_err()
            .to_string();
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
        let (mut ends, mut metrics) = (Vec::new(), Vec::new());
        for _ in 0..2 {
            envs.step(&[0.0; 4]).unwrap();
            ends.clear();
            metrics.clear();
            envs.finished_episodes(&mut ends, &mut metrics);
        }
        assert_eq!(ends.len(), 1);
        assert_eq!((ends[0].slot, ends[0].length, ends[0].worker_lost), (0, 2, false));
        let summary = envs.attribute("episode_summary", 0).unwrap();
        for (spec, value) in envs.spec().metrics.iter().zip(&metrics) {
            assert_eq!(summary[&spec.name].as_f64(), Some(*value), "{}", spec.name);
        }
        assert_eq!(metrics.len(), SOCCER_METRICS.len());
    }

    #[test]
    fn the_soccer_metrics_are_a_valid_list_with_four_headlines() {
        assert_eq!(lookout_proto::MetricSpec::check_all(&metric_specs()), Ok(()));
        let headlines: Vec<_> = SOCCER_METRICS
            .iter()
            .filter(|m| m.headline)
            .map(|m| m.label)
            .collect();
        assert_eq!(
            headlines,
            [
                "ball confidence",
                "robot confidence",
                "ball localised",
                "robots localised"
            ]
        );
    }
}
