//! Evaluation of an exported policy on the workers of a namespace, for any env a worker serves
//! (`lookout-deploy eval --on-workers`): the model is checked against the worker's own
//! [`EnvSpec`] (spaces, preset, profile and configuration), then plays the games `lookout
//! eval` plays, game j being episode 0 of env j in a run seeded `seed`, in one session of as
//! many envs on one worker. The results are named as the worker names its metrics.
//!
//! The policy acts on every env's observation in turn; sampled actions draw game j's noise from
//! [`action_rng`]`(action seed, j)`, as [`crate::evaluate`] does in the simulation.

use std::time::Duration;

use lookout_client::{Client, ClientError, OpenParams};
use lookout_proto::{EnvSpec, MetricSpec};
use serde::Serialize;

use crate::error::DeployError;
use crate::eval::{action_rng, ActionMode, ActionRng};
use crate::metadata::ModelSpec;
use crate::policy::{Policy, SharedPolicy};

/// How long to look for a worker offering the model's preset.
pub const FIND_WORKER_TIMEOUT: Duration = Duration::from_secs(10);

/// One game played on a worker.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RemoteGame {
    /// The game (env index of its episode 0).
    pub game: u64,
    /// Steps played.
    pub length: u32,
    /// Sum of rewards.
    pub episode_return: f64,
    /// One value per metric of the report, in order.
    pub metrics: Vec<f64>,
}

/// The games of one evaluation on a worker, with what they were played in.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RemoteReport {
    /// The model file.
    pub model: String,
    /// The worker that played them.
    pub worker: String,
    /// Preset and profile, as the worker's spec names them.
    pub preset: String,
    /// The profile.
    pub profile: String,
    /// Run seed of the games.
    pub seed: u64,
    /// `"mean"` or `"sampled"`.
    pub actions: &'static str,
    /// The action seed of sampled actions.
    pub action_seed: Option<u64>,
    /// The metrics of the games, as the worker names them.
    pub metrics: Vec<MetricSpec>,
    /// The games, in game order.
    pub games: Vec<RemoteGame>,
}

impl RemoteReport {
    /// A table: one row per game, then the mean over games, a column per metric.
    pub fn table(&self) -> String {
        let header: Vec<&str> = ["game", "steps", "return"]
            .into_iter()
            .chain(self.metrics.iter().map(|m| m.label.as_str()))
            .collect();
        let mut lines = vec![
            format!("| {} |", header.join(" | ")),
            format!("|{}", "---|".repeat(header.len())),
        ];
        let row = |name: String, length: f64, ret: f64, values: &[f64]| {
            let cells: Vec<String> = values.iter().map(|v| format!("{v:.3}")).collect();
            format!("| {name} | {length:.0} | {ret:.1} | {} |", cells.join(" | "))
        };
        for g in &self.games {
            lines.push(row(
                g.game.to_string(),
                f64::from(g.length),
                g.episode_return,
                &g.metrics,
            ));
        }
        let n = self.games.len().max(1) as f64;
        let mean = |f: &dyn Fn(&RemoteGame) -> f64| self.games.iter().map(f).sum::<f64>() / n;
        let means: Vec<f64> = (0..self.metrics.len()).map(|k| mean(&|g| g.metrics[k])).collect();
        lines.push(row(
            "mean".into(),
            mean(&|g| f64::from(g.length)),
            mean(&|g| g.episode_return),
            &means,
        ));
        lines.join("\n") + "\n"
    }
}

/// Plays `games` games of the model at `model` on a worker of `client`'s namespace offering its
/// preset (or `preset`), in its recorded profile, with the TOML `overrides` (the run's own).
pub fn evaluate_on_workers(
    client: &Client,
    model: &std::path::Path,
    preset: Option<&str>,
    overrides: &str,
    games: u32,
    seed: u64,
    actions: ActionMode,
) -> Result<RemoteReport, DeployError> {
    let recorded = ModelSpec::read(model)?;
    let preset = preset.unwrap_or(&recorded.preset).to_owned();
    let worker = offering_worker(client, &preset)?;
    let params = OpenParams {
        preset: preset.clone(),
        config_overrides: overrides.to_owned(),
        profile: recorded.profile.clone(),
        run_seed: seed,
        env_indices: (0..games).collect(),
        first_episodes: Vec::new(),
    };
    let mut session = client.open(&worker, params).map_err(worker_error(&worker))?;
    let spec = session.spec().clone();
    // The spec arrived over the network: its sizes are checked before anything is sized by them.
    if let Err(err) = spec.check_bounds() {
        // a close that fails too says nothing more than the spec
        let _ = session.close();
        return Err(DeployError::Transport {
            what: "evaluate on the workers",
            problem: format!("worker {worker} opened a session whose spec is refused: {err}"),
        });
    }
    let played = SharedPolicy::load(model, &spec).and_then(|policy| {
        if let ActionMode::Sampled { .. } = actions {
            policy.sampling_std()?;
        }
        let mut policy = policy.instance()?;
        play(&mut session, &spec, &mut policy, seed, actions).map_err(worker_error(&worker))
    });
    let closed = session.close().map_err(worker_error(&worker));
    let games = played?;
    closed?;
    Ok(RemoteReport {
        model: model.display().to_string(),
        worker,
        preset: spec.preset,
        profile: spec.profile,
        seed,
        actions: actions.name(),
        action_seed: actions.seed(),
        metrics: spec.metrics,
        games,
    })
}

/// The first worker (by id) that offers `preset`, waiting up to [`FIND_WORKER_TIMEOUT`].
fn offering_worker(client: &Client, preset: &str) -> Result<String, DeployError> {
    let deadline = std::time::Instant::now() + FIND_WORKER_TIMEOUT;
    loop {
        let mut offering: Vec<String> = client
            .discover()
            .map_err(worker_error("of the namespace"))?
            .into_iter()
            .filter(|w| w.presets.iter().any(|p| p == preset))
            .map(|w| w.worker_id)
            .collect();
        offering.sort();
        if let Some(first) = offering.into_iter().next() {
            return Ok(first);
        }
        if std::time::Instant::now() >= deadline {
            return Err(DeployError::Settings(format!(
                "no worker in namespace {} offers preset {preset} (looked for {} s): start one, or pass --namespace / --connect",
                client.namespace(),
                FIND_WORKER_TIMEOUT.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// Steps the session until every env's first episode has ended (at most the spec's
/// `episode_steps`, its time limit; a worker whose games run longer is named).
fn play(
    session: &mut lookout_client::RemoteSession,
    spec: &EnvSpec,
    policy: &mut Policy,
    seed: u64,
    actions: ActionMode,
) -> Result<Vec<RemoteGame>, PlayError> {
    let n = session.num_envs();
    let spaces = &spec.spaces;
    let (obs_dim, map_len, action_dim) = (
        spaces.obs_dim as usize,
        spaces.map_len(),
        spaces.action_dim as usize,
    );
    let mut noise: Vec<Option<ActionRng>> = (0..n as u64)
        .map(|game| actions.seed().map(|action_seed| action_rng(action_seed, game)))
        .collect();
    let first = session.reset(Some(seed))?;
    let (mut obs, mut maps) = (first.obs, first.maps);
    let mut games: Vec<Option<RemoteGame>> = vec![None; n];
    let mut step_actions = vec![0.0; n * action_dim];
    let mut steps = 0u64;
    while games.iter().any(Option::is_none) {
        steps += 1;
        if steps > u64::from(spec.episode_steps) {
            return Err(PlayError::Malformed(format!(
                "games that did not end within their time limit of {} steps",
                spec.episode_steps
            )));
        }
        for slot in 0..n {
            let (o, m) = (
                &obs[slot * obs_dim..(slot + 1) * obs_dim],
                &maps[slot * map_len..(slot + 1) * map_len],
            );
            let action = match noise[slot].as_mut() {
                Some(rng) => policy.act_sampled(o, m, rng)?,
                None => policy.act_with_maps(o, m)?,
            };
            step_actions[slot * action_dim..(slot + 1) * action_dim].copy_from_slice(action);
        }
        let reply = session.step(&step_actions)?;
        let values = spec.metrics.len();
        if reply.episode_metrics.len() != reply.episodes.len() * values
            || reply.obs.len() != n * obs_dim
            || reply.maps.len() != n * map_len
        {
            return Err(PlayError::Malformed(format!(
                "a step reply of {} episode ends with {} metric values ({values} per episode), {} observation values and {} map bytes for {n} envs",
                reply.episodes.len(),
                reply.episode_metrics.len(),
                reply.obs.len(),
                reply.maps.len()
            )));
        }
        for (k, end) in reply.episodes.iter().enumerate() {
            let slot = end.slot as usize;
            if games.get(slot).is_some_and(Option::is_none) {
                games[slot] = Some(RemoteGame {
                    game: slot as u64,
                    length: end.length,
                    episode_return: end.episode_return,
                    metrics: reply.episode_metrics[k * values..(k + 1) * values].to_vec(),
                });
            }
        }
        (obs, maps) = (reply.obs, reply.maps);
    }
    Ok(games.into_iter().flatten().collect())
}

/// What can stop a game on a worker: the worker, a reply that does not fit the session, or the
/// policy.
enum PlayError {
    Worker(ClientError),
    Malformed(String),
    Policy(DeployError),
}

impl From<ClientError> for PlayError {
    fn from(err: ClientError) -> Self {
        PlayError::Worker(err)
    }
}

impl From<DeployError> for PlayError {
    fn from(err: DeployError) -> Self {
        PlayError::Policy(err)
    }
}

/// A worker's failure as a deployment error naming the worker.
fn worker_error<E: Into<PlayError>>(worker: &str) -> impl Fn(E) -> DeployError + '_ {
    move |err| match err.into() {
        PlayError::Worker(err) => DeployError::Transport {
            what: "evaluate on the workers",
            problem: err.to_string(),
        },
        PlayError::Malformed(problem) => DeployError::Transport {
            what: "evaluate on the workers",
            problem: format!("worker {worker} sent {problem}"),
        },
        PlayError::Policy(err) => err,
    }
}
