//! Evaluation of an exported policy in the Rust simulation, on the games the baselines and
//! `lookout eval` meet: game j is episode 0 of env index j in a run seeded `seed` (as
//! [`lookout_sim::evaluate_baseline`] seeds them), played to its end. Games run in
//! parallel, each with its own [`Policy`] instance.
//!
//! The policy plays its mean ([`ActionMode::Mean`]) or samples its Gaussian
//! ([`ActionMode::Sampled`]); then game j draws its noise from its own [`action_rng`] stream,
//! keyed by (action seed, j) only, so the results do not depend on how the games are spread
//! over threads, and the noise is independent of the simulation's streams.

use std::sync::Arc;

use lookout_sim::load_game_logs;
use lookout_sim::EpisodeSummary;
use lookout_sim::SimError;
use lookout_sim::EVALUATION_CELLS_PER_M;
use lookout_sim::{markdown_table, EvaluatedGame, EvaluationSummary};
use lookout_sim::{ObservationOut, SoccerEnv};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Serialize;

use crate::spec::ExpectedEnv;
use crate::error::DeployError;
use crate::policy::{Policy, SharedPolicy};
use crate::spec::EnvSpecLike;

/// The generator of a game's action noise.
pub type ActionRng = Xoshiro256PlusPlus;

/// Domain tag of the action streams, so that an action seed equal to a run seed does not
/// replay any simulation stream.
const ACTION_STREAM_TAG: u64 = 0x6163_7469_6f6e_7321; // "actions!"

/// How the policy picks each action.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ActionMode {
    /// The mean, clipped to the action bounds: `predict(obs, deterministic=True)`
    /// ([`Policy::act_with_maps`]).
    Mean,
    /// A sample of the Gaussian, clipped: `predict(obs, deterministic=False)`
    /// ([`Policy::act_sampled`]); game j draws from [`action_rng`]`(seed, j)`.
    Sampled {
        /// The action seed (any `u64`).
        seed: u64,
    },
}

impl ActionMode {
    /// `"mean"` or `"sampled"`, as the report records it.
    pub fn name(self) -> &'static str {
        match self {
            ActionMode::Mean => "mean",
            ActionMode::Sampled { .. } => "sampled",
        }
    }

    /// The action seed of a sampled mode, `None` for the mean.
    pub fn seed(self) -> Option<u64> {
        match self {
            ActionMode::Mean => None,
            ActionMode::Sampled { seed } => Some(seed),
        }
    }
}

/// SplitMix64 finaliser: a bijective 64-bit mixer.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The action-noise stream of game `game` under action seed `action_seed`: a function of the
/// pair only.
pub fn action_rng(action_seed: u64, game: u64) -> ActionRng {
    ActionRng::seed_from_u64(mix64(mix64(action_seed ^ ACTION_STREAM_TAG) ^ game))
}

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
    /// How the actions were picked: `"mean"` or `"sampled"` ([`ActionMode::name`]).
    pub actions: &'static str,
    /// The action seed of sampled actions; `None` (JSON `null`) for the mean.
    pub action_seed: Option<u64>,
    /// The thesis metrics over the games.
    pub summary: EvaluationSummary,
}

impl EvalReport {
    /// The report of `games` played by the model at `model` (a path, for the record) with
    /// actions picked by `actions`.
    pub fn new(
        model: &str,
        spec: &EnvSpecLike,
        seed: u64,
        actions: ActionMode,
        games: &[EvaluatedGame],
    ) -> Self {
        EvalReport {
            model: model.to_owned(),
            preset: spec.preset().to_owned(),
            profile: spec.profile().name(),
            seed,
            actions: actions.name(),
            action_seed: actions.seed(),
            summary: EvaluationSummary::of_games(games),
        }
    }

    /// A one-row table with the columns of `lookout-worker baselines`; a sampled policy's row
    /// says so (`policy.onnx (sampled, action seed 3)`).
    pub fn table(&self) -> String {
        let label = match self.action_seed {
            Some(action_seed) => format!("{} ({}, action seed {action_seed})", self.model, self.actions),
            None => self.model.clone(),
        };
        markdown_table("policy", [(label.as_str(), self.profile, &self.summary)])
    }
}

/// Plays `episodes` seeded games of `spec`'s configuration with `policy`, its actions picked
/// by `actions`; one result per game, in game order, with its field coverage counted at
/// [`EVALUATION_CELLS_PER_M`] (as `lookout eval` counts it) unless the configuration sets
/// another resolution. Sampling a model that records no action std fails before any game,
/// with [`DeployError::NoActionStd`].
pub fn evaluate(
    policy: &SharedPolicy,
    spec: &EnvSpecLike,
    seed: u64,
    episodes: u32,
    actions: ActionMode,
) -> Result<Vec<EvaluatedGame>, DeployError> {
    if let ActionMode::Sampled { .. } = actions {
        policy.sampling_std()?;
    }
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
            let mut noise = actions.seed().map(|action_seed| action_rng(action_seed, game));
            let summary = play_episode(&mut env, &mut policy.instance()?, noise.as_mut())?;
            Ok(EvaluatedGame {
                game,
                summary,
                coverage: env.coverage().cloned(),
            })
        })
        .collect()
}

/// Resets `env` (its next episode) and plays it to the end with `policy`: its mean, or with
/// `noise`, its samples drawn from that stream.
pub fn play_episode(
    env: &mut SoccerEnv,
    policy: &mut Policy,
    mut noise: Option<&mut ActionRng>,
) -> Result<EpisodeSummary, DeployError> {
    let mut obs = vec![0.0; env.layout().dim()];
    let mut maps = vec![0; env.map_len()];
    let mut action = vec![0.0; env.action_dim()];
    env.reset(out(&mut obs, &mut maps)).map_err(SimError::from)?;
    loop {
        let next = match noise.as_deref_mut() {
            Some(rng) => policy.act_sampled(&obs, &maps, rng)?,
            None => policy.act_with_maps(&obs, &maps)?,
        };
        action.copy_from_slice(next);
        if env.step(&action, out(&mut obs, &mut maps)).done() {
            return Ok(env.episode_summary());
        }
    }
}

/// Where one observation goes: the vector, and the maps when there are any.
pub(crate) fn out<'a>(vec: &'a mut [f32], maps: &'a mut [u8]) -> ObservationOut<'a> {
    ObservationOut {
        vec,
        maps: (!maps.is_empty()).then_some(maps),
    }
}
