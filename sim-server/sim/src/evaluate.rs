//! Aggregates of per-episode metrics over a set of evaluation games.

use serde::Serialize;

use crate::coverage::CoverageCounts;
use crate::metrics::EpisodeSummary;

/// One evaluated game: the env index it is episode 0 of, its metrics and (when counted) its
/// field coverage.
#[derive(Clone, Debug, PartialEq)]
pub struct EvaluatedGame {
    /// The game's env index.
    pub game: u64,
    /// The episode's metrics.
    pub summary: EpisodeSummary,
    /// Steps each field cell spent in view; `None` unless `metrics.coverage_cells_per_m` is set.
    pub coverage: Option<CoverageCounts>,
}

/// Mean and standard deviation over episodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MeanStd {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
}

impl MeanStd {
    fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let n = values.clone().count().max(1) as f64;
        let mean = values.clone().sum::<f64>() / n;
        let var = values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
        MeanStd {
            mean,
            std: var.sqrt(),
        }
    }
}

/// The thesis metrics over a set of episodes.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct EvaluationSummary {
    /// Number of episodes.
    pub episodes: usize,
    /// Per-episode mean ball confidence, over episodes.
    pub ball_confidence: MeanStd,
    /// Per-episode mean robot confidence, over episodes.
    pub robot_confidence: MeanStd,
    /// Fraction of steps with the ball in view.
    pub ball_visible_fraction: MeanStd,
    /// Mean visible robots per step.
    pub visible_robots: MeanStd,
    /// Fraction of steps with the ball localised (SPEC section 12.3).
    pub ball_localised: MeanStd,
    /// Mean fraction of the robots localised per step (SPEC section 12.3).
    pub robots_localised: MeanStd,
    /// Episode return.
    pub episode_return: MeanStd,
    /// Mean fraction of the field in view per step ([`CoverageCounts::field_coverage`]), when
    /// every game counted coverage.
    pub field_coverage: Option<MeanStd>,
}

impl EvaluationSummary {
    /// Aggregates episodes.
    pub fn of(episodes: &[EpisodeSummary]) -> Self {
        let field = |f: fn(&EpisodeSummary) -> f64| MeanStd::of(episodes.iter().map(f));
        EvaluationSummary {
            episodes: episodes.len(),
            ball_confidence: field(|e| e.mean_ball_confidence),
            robot_confidence: field(|e| e.mean_robot_confidence),
            ball_visible_fraction: field(|e| e.ball_visible_fraction),
            visible_robots: field(|e| e.mean_visible_robots),
            ball_localised: field(|e| e.ball_localised_fraction),
            robots_localised: field(|e| e.robots_localised_fraction),
            episode_return: field(|e| e.episode_return),
            field_coverage: None,
        }
    }

    /// Aggregates evaluated games, with their field coverage when all of them counted it.
    pub fn of_games(games: &[EvaluatedGame]) -> Self {
        let summaries: Vec<EpisodeSummary> = games.iter().map(|g| g.summary).collect();
        let coverage: Option<Vec<f64>> = games
            .iter()
            .map(|g| g.coverage.as_ref().map(CoverageCounts::field_coverage))
            .collect();
        EvaluationSummary {
            field_coverage: coverage.map(|c| MeanStd::of(c.into_iter())),
            ..Self::of(&summaries)
        }
    }
}

/// A markdown table of evaluation results, one row per `(label, profile, summary)`;
/// `label_header` names the first column (e.g. `baseline` or `policy`).
pub fn markdown_table<'a>(
    label_header: &str,
    rows: impl IntoIterator<Item = (&'a str, &'a str, &'a EvaluationSummary)>,
) -> String {
    let mut out = format!(
        "| {label_header} | profile | episodes | ball confidence | robot confidence | ball localised | robots localised | ball visible | visible robots | field coverage |\n\
         |---|---|---|---|---|---|---|---|---|---|\n"
    );
    for (label, profile, s) in rows {
        let coverage = s
            .field_coverage
            .map_or("–".to_owned(), |c| format!("{:.3}", c.mean));
        out += &format!(
            "| {label} | {profile} | {} | {:.3} ± {:.3} | {:.3} ± {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {coverage} |\n",
            s.episodes,
            s.ball_confidence.mean,
            s.ball_confidence.std,
            s.robot_confidence.mean,
            s.robot_confidence.std,
            s.ball_localised.mean,
            s.robots_localised.mean,
            s.ball_visible_fraction.mean,
            s.visible_robots.mean
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aggregates_over_episodes() {
        let e = |c| EpisodeSummary {
            mean_ball_confidence: c,
            ..Default::default()
        };
        let s = EvaluationSummary::of(&[e(0.2), e(0.4)]);
        assert_eq!(s.episodes, 2);
        assert!((s.ball_confidence.mean - 0.3).abs() < 1e-12);
        assert!((s.ball_confidence.std - 0.1).abs() < 1e-12);
        let table = markdown_table("policy", [("p", "default", &s)]);
        assert!(table.starts_with("| policy | profile |"));
        assert!(table.contains("| p | default | 2 | 0.300 ± 0.100 |"), "{table}");
        assert!(
            table.trim_end().ends_with("| – |"),
            "no coverage counted: {table}"
        );
    }
}
