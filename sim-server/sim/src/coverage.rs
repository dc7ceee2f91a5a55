//! Field coverage: how many steps each field cell spent inside the camera's field of view
//! (SPEC section 10's coverage heatmap, thesis figure 5.5), counted per episode on the grid of
//! [`Grid`] when `metrics.coverage_cells_per_m` is set.

use nalgebra::Vector2;

use crate::maps::Grid;

/// The resolution evaluations count coverage at, cells per metre (a 24 x 36 grid): what the
/// soccer workers advertise as their evaluation overrides to `lookout eval`, and what
/// `lookout-deploy eval` counts.
pub const EVALUATION_CELLS_PER_M: u32 = 4;

/// Steps in view per field cell over one episode. Counting allocates nothing.
#[derive(Clone, Debug, PartialEq)]
pub struct CoverageCounts {
    grid: Grid,
    /// Row-major (row = y), one count per cell of `grid`.
    counts: Vec<u32>,
    /// Steps counted.
    steps: u32,
}

impl CoverageCounts {
    /// Zero counts on the field grid at `cells_per_m`.
    pub fn new(cells_per_m: u32) -> Self {
        let grid = Grid::new(cells_per_m);
        CoverageCounts {
            grid,
            counts: vec![0; grid.len()],
            steps: 0,
        }
    }

    /// The grid the counts are on.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// Steps in view per cell, row-major (row = y, column = x).
    pub fn counts(&self) -> &[u32] {
        &self.counts
    }

    /// Counts one step whose field of view is `fov_polygon_m` (field frame, metres).
    pub fn add_view(&mut self, fov_polygon_m: &[Vector2<f64>; 4]) {
        self.steps += 1;
        let (cols, counts) = (self.grid.cols, &mut self.counts);
        self.grid.for_each_span(fov_polygon_m, |row, c0, c1| {
            counts[row * cols + c0..=row * cols + c1]
                .iter_mut()
                .for_each(|c| *c += 1)
        });
    }

    /// Zeroes every count (episode start).
    pub fn clear(&mut self) {
        self.counts.fill(0);
        self.steps = 0;
    }

    /// The field coverage metric: the mean over steps of the fraction of the field's cells in
    /// view, in [0, 1] (0 before the first step).
    pub fn field_coverage(&self) -> f64 {
        let in_view: u64 = self.counts.iter().map(|&c| u64::from(c)).sum();
        in_view as f64 / (self.counts.len() as f64 * f64::from(self.steps.max(1)))
    }
}

/// The counts of the current episode and of the one before it (with its episode index), so the
/// finished episode's counts survive the auto-reset that follows its last step.
#[derive(Clone, Debug)]
pub(crate) struct EpisodeCoverage {
    pub(crate) current: CoverageCounts,
    pub(crate) finished: Option<(u64, CoverageCounts)>,
}

impl EpisodeCoverage {
    pub(crate) fn new(cells_per_m: u32) -> Self {
        EpisodeCoverage {
            current: CoverageCounts::new(cells_per_m),
            finished: None,
        }
    }

    /// Episode start: the current counts become the finished episode's when the episode
    /// before, `played`, was stepped at least once (`None` when it was not).
    pub(crate) fn start_episode(&mut self, played: Option<u64>) {
        if let Some(episode) = played {
            let fresh = match self.finished.take() {
                Some((_, counts)) => counts,
                None => self.current.clone(),
            };
            self.finished = Some((episode, std::mem::replace(&mut self.current, fresh)));
        }
        self.current.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, side_m: f64) -> [Vector2<f64>; 4] {
        [
            Vector2::new(x0, y0),
            Vector2::new(x0 + side_m, y0),
            Vector2::new(x0 + side_m, y0 + side_m),
            Vector2::new(x0, y0 + side_m),
        ]
    }

    #[test]
    fn counts_steps_per_cell_inside_the_view() {
        let mut coverage = CoverageCounts::new(1);
        assert_eq!((coverage.grid().rows, coverage.grid().cols), (6, 9));
        coverage.add_view(&square(0.0, 0.0, 2.0));
        coverage.add_view(&square(1.0, 1.0, 2.0));
        let at = |row: usize, col: usize| coverage.counts()[row * 9 + col];
        assert_eq!(at(0, 0), 1);
        assert_eq!(at(1, 1), 2);
        assert_eq!(at(2, 2), 1);
        assert_eq!(at(5, 8), 0);
        assert_eq!(coverage.counts().iter().sum::<u32>(), 8);
        assert!((coverage.field_coverage() - 8.0 / (54.0 * 2.0)).abs() < 1e-12);
    }

    #[test]
    fn a_view_beyond_the_field_counts_only_field_cells() {
        let mut coverage = CoverageCounts::new(2);
        coverage.add_view(&square(-50.0, -50.0, 100.0));
        assert!(coverage.counts().iter().all(|&c| c == 1));
        assert_eq!(coverage.field_coverage(), 1.0);
    }

    #[test]
    fn the_finished_episode_survives_the_next_start() {
        let mut coverage = EpisodeCoverage::new(1);
        coverage.start_episode(None);
        assert!(coverage.finished.is_none());
        coverage.current.add_view(&square(0.0, 0.0, 1.0));
        coverage.start_episode(Some(0));
        let (episode, finished) = coverage.finished.as_ref().unwrap();
        assert_eq!((*episode, finished.counts()[0]), (0, 1));
        assert!(coverage.current.counts().iter().all(|&c| c == 0));
        coverage.current.add_view(&square(8.0, 5.0, 1.0));
        coverage.start_episode(Some(1));
        let (episode, finished) = coverage.finished.as_ref().unwrap();
        assert_eq!((*episode, finished.counts()[0], finished.counts()[53]), (1, 0, 1));
    }
}
