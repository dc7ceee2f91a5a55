//! Evaluation of an exported policy in the Rust simulation, on the games the baselines and
//! `lookout eval` meet: game j is episode 0 of env index j in a run seeded `seed` (as
//! [`lookout_sim::evaluate_baseline`] seeds them), played to its end. Games run in
//! parallel, each with its own [`Policy`] instance.

use std::sync::Arc;

use lookout_sim::EVALUATION_CELLS_PER_M;
use lookout_sim::{ObservationOut, SoccerEnv};
use lookout_sim::SimError;
use lookout_sim::{markdown_table, EvaluatedGame, EvaluationSummary};
use lookout_sim::EpisodeSummary;
use lookout_sim::load_game_logs;
use rayon::prelude::*;
use serde::Serialize;

use crate::error::DeployError;
use crate::policy::{Policy, SharedPolicy};
use crate::spec::EnvSpecLike;

/// The result of `lookout-deploy eval`, as printed with `--json`: the `summary` is the
/// simulation's [`EvaluationSummary`], the shape `lookout-worker baselines --json` prints.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EvalReport {
    /// The model file.
    pub model: String,
    /// The preset the games ran in.
    pub preset: String,
    /// The simulation profile.
    pub profile: &'static str,
    /// The run seed of the games.
    pub seed: u64,
    /// The thesis metrics over the games.
    pub summary: EvaluationSummary,
}

impl EvalReport {
    /// The report of `games` played by the model at `model` (a path, for the record).
    pub fn new(model: &str, spec: &EnvSpecLike, seed: u64, games: &[EvaluatedGame]) -> Self {
        EvalReport {
            model: model.to_owned(),
            preset: spec.preset().to_owned(),
            profile: spec.profile().name(),
            seed,
            summary: EvaluationSummary::of_games(games),
        }
    }

    /// A one-row table with the columns of `lookout-worker baselines`.
    pub fn table(&self) -> String {
        markdown_table("policy", [(self.model.as_str(), self.profile, &self.summary)])
    }
}

/// Plays `episodes` seeded games of `spec`'s configuration with `policy`; one result per
/// game, in game order, with its field coverage counted at
/// [`EVALUATION_CELLS_PER_M`] (as `lookout eval` counts it) unless the configuration sets
/// another resolution.
pub fn evaluate(
    policy: &SharedPolicy,
    spec: &EnvSpecLike,
    seed: u64,
    episodes: u32,
) -> Result<Vec<EvaluatedGame>, DeployError> {
    let mut cfg = (**spec.config()).clone();
    if cfg.metrics.coverage_cells_per_m == 0 {
        cfg.metrics.coverage_cells_per_m = EVALUATION_CELLS_PER_M;
    }
    let cfg = Arc::new(cfg);
    let logs = load_game_logs(&cfg)?;
    (0..u64::from(episodes))
        .into_par_iter()
        .map(|game| {
            let mut env =
                SoccerEnv::new(Arc::clone(&cfg), Arc::clone(&logs), seed, game).map_err(SimError::from)?;
            let summary = play_episode(&mut env, &mut policy.instance()?)?;
            Ok(EvaluatedGame {
                game,
                summary,
                coverage: env.coverage().cloned(),
            })
        })
        .collect()
}

/// Resets `env` (its next episode) and plays it to the end with `policy`.
pub fn play_episode(env: &mut SoccerEnv, policy: &mut Policy) -> Result<EpisodeSummary, DeployError> {
    let mut obs = vec![0.0; env.layout().dim()];
    let mut maps = vec![0; env.map_len()];
    let mut action = vec![0.0; env.action_dim()];
    env.reset(out(&mut obs, &mut maps)).map_err(SimError::from)?;
    loop {
        action.copy_from_slice(policy.act_with_maps(&obs, &maps)?);
        if env.step(&action, out(&mut obs, &mut maps)).done() {
            return Ok(env.episode_summary());
        }
    }
}

/// Where one observation goes: the vector, and the maps when there are any.
fn out<'a>(vec: &'a mut [f32], maps: &'a mut [u8]) -> ObservationOut<'a> {
    ObservationOut {
        vec,
        maps: (!maps.is_empty()).then_some(maps),
    }
}
