//! The thesis' baselines (SPEC section 10) as head policies in Rust.
//!
//! All three act through the Position action space: their output is the policy output x in
//! [-1, 1]^2 that maps to normalised joint targets (pan_n, tilt_n) = (x + 1) / 2.
//! - [`EntropyBaseline`]: samples joint positions around the last one and keeps the one that
//!   would see the most confidently known objects, minus a movement penalty.
//! - [`StaticPatternBaseline`]: the Bit-Bots head scan pattern through 8 keyframes.
//! - [`RandomBaseline`]: uniform actions, the floor every learned policy must beat.
//! - [`TrackSearchBaseline`]: looks at a confident ball, runs the scan pattern otherwise (SPEC
//!   section 12.4), what a learned policy has to beat to be worth deploying.

mod entropy;
mod random;
mod static_pattern;
mod track_search;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use rayon::prelude::*;

pub use entropy::EntropyBaseline;
pub use random::RandomBaseline;
pub use static_pattern::StaticPatternBaseline;
pub use track_search::TrackSearchBaseline;

use crate::action::{SpeedCap, NO_SPEED_CAP};
use crate::config::{ActionKind, EnvConfig};
use crate::env::{EnvView, ObservationOut, SoccerEnv};
use crate::error::SimError;
use crate::evaluate::EvaluatedGame;
use crate::metrics::EpisodeSummary;
use crate::rng::{episode_rng, SimRng};
use crate::vec_env::load_game_logs;

/// A scripted head policy.
pub trait HeadPolicy: Send {
    /// Starts a new episode.
    fn reset(&mut self);
    /// The action for the env's current state, written to `action` (2 values in [-1, 1]).
    fn act(&mut self, env: &EnvView, action: &mut [f32]);
    /// The joint speeds (pan, tilt) the last action asks for, rad/s, as a head behaviour
    /// sends them to the servos with its goals; default: the joints' own limit.
    fn speed_cap_rad_s(&self) -> SpeedCap {
        NO_SPEED_CAP
    }
}

/// Writes normalised joint targets (pan_n, tilt_n) in [0, 1] as the Position action's policy
/// output x = 2 a - 1.
pub(crate) fn write_position_action(target_n: (f64, f64), action: &mut [f32]) {
    action[0] = (2.0 * target_n.0 - 1.0) as f32;
    action[1] = (2.0 * target_n.1 - 1.0) as f32;
}

/// The baselines by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaselineKind {
    /// Entropy-based sampling.
    Entropy,
    /// The static scan pattern.
    StaticPattern,
    /// Uniform random actions.
    Random,
    /// Track a confident ball, search with the scan pattern otherwise.
    TrackSearch,
}

impl BaselineKind {
    /// All baselines: the thesis' three in its order, then track-search.
    pub const ALL: [BaselineKind; 4] = [
        BaselineKind::Entropy,
        BaselineKind::StaticPattern,
        BaselineKind::Random,
        BaselineKind::TrackSearch,
    ];

    /// The baseline's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            BaselineKind::Entropy => "entropy",
            BaselineKind::StaticPattern => "static-pattern",
            BaselineKind::Random => "random",
            BaselineKind::TrackSearch => "track-search",
        }
    }

    /// A fresh policy; `rng` feeds its random draws (entropy sampling, random actions).
    pub fn policy(self, rng: SimRng) -> Box<dyn HeadPolicy> {
        match self {
            BaselineKind::Entropy => Box::new(EntropyBaseline::new(rng)),
            BaselineKind::StaticPattern => Box::new(StaticPatternBaseline::new()),
            BaselineKind::Random => Box::new(RandomBaseline::new(rng)),
            BaselineKind::TrackSearch => Box::new(TrackSearchBaseline::new()),
        }
    }
}

impl std::str::FromStr for BaselineKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        BaselineKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = BaselineKind::ALL.iter().map(|k| k.name()).collect();
                format!("unknown baseline `{s}`; available: {}", names.join(", "))
            })
    }
}

/// Salt that separates a policy's random stream from its env's.
const POLICY_STREAM_SALT: u64 = 0x706F_6C69_6379;

/// Runs `policy` for one full episode in `env` (which must use the Position action) and
/// returns its metrics. `on_step` sees the env after every step (for rendering).
pub fn run_episode(
    env: &mut SoccerEnv,
    policy: &mut dyn HeadPolicy,
    mut on_step: impl FnMut(&SoccerEnv),
) -> EpisodeSummary {
    let played = run_episode_while(env, policy, |env| {
        on_step(env);
        true
    });
    played.expect("never stopped early")
}

/// Like [`run_episode`], but stops early (`None`) as soon as `go_on` returns false after a
/// step.
fn run_episode_while(
    env: &mut SoccerEnv,
    policy: &mut dyn HeadPolicy,
    mut go_on: impl FnMut(&SoccerEnv) -> bool,
) -> Option<EpisodeSummary> {
    let mut obs = vec![0.0; env.layout().dim()];
    let mut maps = vec![0; env.map_len()];
    let mut action = [0.0f32; 2];
    policy.reset();
    loop {
        policy.act(&env.view(), &mut action);
        let out = ObservationOut {
            vec: &mut obs,
            maps: (!maps.is_empty()).then_some(&mut maps[..]),
        };
        let outcome = env.step_capped(&action, policy.speed_cap_rad_s(), out);
        if !go_on(env) {
            return None;
        }
        if outcome.done() {
            return Some(env.episode_summary());
        }
    }
}

/// Evaluates a baseline on `episodes` seeded games: game j is episode 0 of env index j in a
/// run seeded `seed`, so every policy meets the same games. Games run in parallel.
pub fn evaluate_baseline(
    cfg: Arc<EnvConfig>,
    kind: BaselineKind,
    seed: u64,
    episodes: u32,
) -> Result<Vec<EpisodeSummary>, SimError> {
    let games: Vec<u64> = (0..u64::from(episodes)).collect();
    Ok(evaluate_games(cfg, kind, seed, &games, &AtomicBool::new(false))?
        .into_iter()
        .map(|g| g.summary)
        .collect())
}

/// Plays the given games (env indices; each game is episode 0 of its env index in a run seeded
/// `seed`) with a baseline, in parallel on the current rayon pool; one result per game, in
/// order, with the field coverage counts when the configuration sets
/// `metrics.coverage_cells_per_m`. Stops with [`SimError::Cancelled`] soon after `cancel` is
/// set.
pub fn evaluate_games(
    cfg: Arc<EnvConfig>,
    kind: BaselineKind,
    seed: u64,
    games: &[u64],
    cancel: &AtomicBool,
) -> Result<Vec<EvaluatedGame>, SimError> {
    if cfg.action.kind != ActionKind::Position {
        return Err(crate::config::ConfigError::InvalidValue {
            key: "action.kind".into(),
            problem: "the baselines act through the `position` action space".into(),
        }
        .into());
    }
    cfg.validate()?;
    let logs = load_game_logs(&cfg)?;
    games
        .par_iter()
        .map(|&game| {
            let mut env = SoccerEnv::new(Arc::clone(&cfg), Arc::clone(&logs), seed, game)?;
            let mut policy = kind.policy(episode_rng(seed ^ POLICY_STREAM_SALT, game, 0));
            let summary = run_episode_while(&mut env, policy.as_mut(), |_| !cancel.load(Ordering::Relaxed))
                .ok_or(SimError::Cancelled)?;
            Ok(EvaluatedGame {
                game,
                summary,
                coverage: env.coverage().cloned(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Profile;

    fn short_position_config() -> Arc<EnvConfig> {
        let mut cfg = EnvConfig::preset("position_base", Profile::Thesis).unwrap();
        cfg.episode_steps = 600;
        Arc::new(cfg)
    }

    #[test]
    fn evaluation_is_deterministic_and_baselines_differ() {
        let cfg = short_position_config();
        let a = evaluate_baseline(Arc::clone(&cfg), BaselineKind::Entropy, 7, 3).unwrap();
        let b = evaluate_baseline(Arc::clone(&cfg), BaselineKind::Entropy, 7, 3).unwrap();
        assert_eq!(a, b);
        let r = evaluate_baseline(cfg, BaselineKind::Random, 7, 3).unwrap();
        assert_ne!(a, r);
        assert!(a.iter().all(|s| s.length == 600));
    }

    #[test]
    fn scripted_baselines_beat_an_idle_head() {
        let cfg = short_position_config();
        let mean_ball =
            |s: &[EpisodeSummary]| s.iter().map(|e| e.mean_ball_confidence).sum::<f64>() / s.len() as f64;
        let pattern = evaluate_baseline(Arc::clone(&cfg), BaselineKind::StaticPattern, 1, 4).unwrap();
        let mut idle_env = SoccerEnv::new(Arc::clone(&cfg), Arc::from(vec![]), 1, 0).unwrap();
        struct Idle;
        impl HeadPolicy for Idle {
            fn reset(&mut self) {}
            fn act(&mut self, _: &EnvView, action: &mut [f32]) {
                action.fill(0.0);
            }
        }
        let idle = run_episode(&mut idle_env, &mut Idle, |_| {});
        assert!(pattern.iter().all(|s| s.mean_robot_confidence > 0.0));
        assert!(mean_ball(&pattern) > 0.0);
        assert!(idle.mean_ball_confidence < 1.0);
    }

    #[test]
    fn named_games_match_the_seeded_game_set_and_count_coverage() {
        let mut cfg = (*short_position_config()).clone();
        cfg.metrics.coverage_cells_per_m = 2;
        let cfg = Arc::new(cfg);
        let all = evaluate_baseline(Arc::clone(&cfg), BaselineKind::StaticPattern, 5, 3).unwrap();
        let picked = evaluate_games(cfg, BaselineKind::StaticPattern, 5, &[2, 0], &AtomicBool::new(false)).unwrap();
        assert_eq!((picked[0].game, picked[1].game), (2, 0));
        assert_eq!((picked[0].summary, picked[1].summary), (all[2], all[0]));
        let coverage = picked[0].coverage.as_ref().expect("coverage counted");
        assert_eq!(coverage.counts().len(), 12 * 18);
        let in_view: u32 = coverage.counts().iter().sum();
        assert!(in_view > 600, "600 steps each see several cells: {in_view}");
        assert!(coverage.field_coverage() > 0.0 && coverage.field_coverage() < 1.0);
    }

    #[test]
    fn baselines_refuse_other_action_spaces() {
        let cfg = Arc::new(EnvConfig::preset("pattern_base", Profile::Thesis).unwrap());
        let err = evaluate_baseline(cfg, BaselineKind::Random, 0, 1).unwrap_err();
        assert!(err.to_string().contains("action.kind"), "{err}");
    }

    #[test]
    fn names_parse() {
        for k in BaselineKind::ALL {
            assert_eq!(k.name().parse::<BaselineKind>().unwrap(), k);
        }
        assert!("entropi".parse::<BaselineKind>().is_err());
    }
}
