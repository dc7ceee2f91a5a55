//! `lookout-worker baselines`: the baselines on seeded games, as a table or JSON, plus a
//! rendered top-down frame.

use std::path::Path;
use std::sync::Arc;

use serde::Serialize;

use lookout_sim::{evaluate_baseline, run_episode, BaselineKind};
use lookout_sim::{EnvConfig, Profile};
use lookout_sim::SoccerEnv;
use lookout_sim::SimError;
use lookout_sim::{markdown_table, EvaluationSummary};
use lookout_sim::{RenderError, Renderer};
use lookout_sim::episode_rng;

/// One baseline's result.
#[derive(Clone, Debug, Serialize)]
pub struct BaselineResult {
    /// Baseline name.
    pub baseline: &'static str,
    /// Profile it ran under.
    pub profile: &'static str,
    /// Aggregated metrics.
    pub summary: EvaluationSummary,
}

/// Evaluates each baseline on the same `episodes` games of `preset`.
pub fn evaluate_all(
    preset: &str,
    profile: Profile,
    kinds: &[BaselineKind],
    seed: u64,
    episodes: u32,
) -> Result<Vec<BaselineResult>, SimError> {
    let cfg = Arc::new(EnvConfig::preset(preset, profile)?);
    kinds
        .iter()
        .map(|&kind| {
            let episodes = evaluate_baseline(Arc::clone(&cfg), kind, seed, episodes)?;
            Ok(BaselineResult {
                baseline: kind.name(),
                profile: profile.name(),
                summary: EvaluationSummary::of(&episodes),
            })
        })
        .collect()
}

/// A readable table of results.
pub fn table(results: &[BaselineResult]) -> String {
    markdown_table(
        "baseline",
        results.iter().map(|r| (r.baseline, r.profile, &r.summary)),
    )
}

/// Renders game 0 of `preset` under `kind` at step `at_step` to a PNG.
pub fn render_frame(
    preset: &str,
    profile: Profile,
    kind: BaselineKind,
    seed: u64,
    at_step: u32,
    path: &Path,
) -> Result<(), SimError> {
    let mut cfg = EnvConfig::preset(preset, profile)?;
    cfg.episode_steps = at_step.max(1);
    cfg.observation.maps.enabled = false;
    let mut env = SoccerEnv::new(Arc::new(cfg), Arc::from(vec![]), seed, 0)?;
    let mut policy = kind.policy(episode_rng(seed, 0, 0));
    run_episode(&mut env, policy.as_mut(), |_| {});
    let view = env.view();
    let caption = format!("{}  {}", kind.name(), view.caption());
    let mut renderer = Renderer::new(80);
    view.with_scene(Some(&caption), |scene| renderer.save_png(scene, path))
        .map_err(|e: RenderError| SimError::Render(e.to_string()))
}
