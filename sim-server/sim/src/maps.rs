//! The two-channel feature maps (SPEC section 8) and polygon rasterisation on the field grid.
//!
//! Grid of `6 r x 9 r` cells (r cells per metre), row = y, column = x, cell (row, col) covering
//! [col/r, (col+1)/r) x [row/r, (row+1)/r) metres. A cell belongs to a polygon when its centre
//! lies inside (even-odd rule). Channel 0 is the view history (a Motion History Image): each
//! step every cell is multiplied by the decay and truncated, then the projected field of view is
//! filled with 255. Channel 1 holds the world-model robot estimates when enabled, else zeros.

use nalgebra::Vector2;

use serde::{Deserialize, Serialize};

use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};
use crate::world_model::Estimate;

/// The optional two-channel feature maps (SPEC section 8).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MapConfig {
    /// Whether the observation carries the maps (a dict observation). Default false.
    pub enabled: bool,
    /// Grid resolution, cells per metre. Default 10 (60 x 90 cells).
    pub cells_per_m: u32,
    /// Per-step multiplicative decay of the view history before truncation. Default 0.99.
    pub view_decay: f64,
    /// Whether channel 1 shows the world-model robot estimates (off in the thesis' CNN
    /// presets: channel 1 stays zero). Default false.
    pub robot_channel: bool,
}

impl Default for MapConfig {
    fn default() -> Self {
        MapConfig {
            enabled: false,
            cells_per_m: 10,
            view_decay: 0.99,
            robot_channel: false,
        }
    }
}

/// Number of map channels.
pub const MAP_CHANNELS: usize = 2;

/// Grid geometry: rows (y) and columns (x) at a resolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Grid {
    /// Cells per metre.
    pub cells_per_m: u32,
    /// Number of rows (along y).
    pub rows: usize,
    /// Number of columns (along x).
    pub cols: usize,
}

impl Grid {
    /// The field grid at `cells_per_m`.
    pub fn new(cells_per_m: u32) -> Self {
        let r = f64::from(cells_per_m);
        Grid {
            cells_per_m,
            rows: (FIELD_WIDTH_M * r).round() as usize,
            cols: (FIELD_LENGTH_M * r).round() as usize,
        }
    }

    /// Number of cells.
    pub fn len(&self) -> usize {
        self.rows * self.cols
    }

    /// Whether the grid has no cells (never, for a valid resolution).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The cell holding a field position, clamped to the grid.
    pub fn cell_of(&self, p_m: Vector2<f64>) -> usize {
        let r = f64::from(self.cells_per_m);
        let row = ((p_m.y * r).floor().max(0.0) as usize).min(self.rows - 1);
        let col = ((p_m.x * r).floor().max(0.0) as usize).min(self.cols - 1);
        row * self.cols + col
    }

    /// Calls `fill(row, col_start, col_end_inclusive)` for every run of cells whose centre lies
    /// inside the polygon (field frame, metres). Polygons reaching far beyond the field are fine.
    pub fn for_each_span(&self, polygon_m: &[Vector2<f64>; 4], mut fill: impl FnMut(usize, usize, usize)) {
        let r = f64::from(self.cells_per_m);
        let pts = polygon_m.map(|p| p * r);
        let (y_min, y_max) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.y), hi.max(p.y))
            });
        if !(y_min.is_finite() && y_max.is_finite()) {
            return;
        }
        let row_lo = (y_min - 0.5).ceil().max(0.0) as usize;
        let row_hi = ((y_max - 0.5).floor()).min(self.rows as f64 - 1.0);
        if row_hi < 0.0 {
            return;
        }
        for row in row_lo..=row_hi as usize {
            let yc = row as f64 + 0.5;
            let mut xs = [0.0f64; 4];
            let mut n = 0;
            for i in 0..4 {
                let (a, b) = (pts[i], pts[(i + 1) % 4]);
                if (a.y <= yc) != (b.y <= yc) {
                    xs[n] = a.x + (yc - a.y) * (b.x - a.x) / (b.y - a.y);
                    n += 1;
                }
            }
            let xs = &mut xs[..n];
            xs.sort_unstable_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                let c0 = (pair[0] - 0.5).ceil().max(0.0);
                let c1 = (pair[1] - 0.5).floor().min(self.cols as f64 - 1.0);
                if c1 >= c0 {
                    fill(row, c0 as usize, c1 as usize);
                }
            }
        }
    }
}

/// Shape of the map observation, `[channels, rows, cols]`, under `cfg`; `None` without maps.
pub fn map_shape(cfg: &MapConfig) -> Option<[usize; 3]> {
    cfg.enabled.then(|| {
        let grid = Grid::new(cfg.cells_per_m);
        [MAP_CHANNELS, grid.rows, grid.cols]
    })
}

/// The view history's per-step decay of a cell value `v`: `(v as f64 * view_decay) as u8`.
#[derive(Clone, Debug)]
enum Decay {
    /// `v - #{k : v > steps[k]}`: the decayed value drops by one at each of a few steps (the
    /// default 0.99 has three: at 1, 101 and 201), which the compiler vectorises; unused
    /// steps are 255, which no `v` exceeds.
    Steps([u8; DECAY_STEPS]),
    /// The value table, for decays with more steps.
    Table(Box<[u8; 256]>),
}

/// The most steps of [`Decay::Steps`].
const DECAY_STEPS: usize = 4;

impl Decay {
    /// The decay by `view_decay`, tabulated, then as steps when it has at most `DECAY_STEPS`
    /// of one each.
    fn new(view_decay: f64) -> Self {
        let mut table = [0u8; 256];
        for (v, out) in table.iter_mut().enumerate() {
            *out = (v as f64 * view_decay) as u8;
        }
        let mut steps = [u8::MAX; DECAY_STEPS];
        let mut n = 0;
        let fall = |v: usize| v as i32 - i32::from(table[v]);
        for v in 1..=255u8 {
            match fall(v.into()) - fall(usize::from(v) - 1) {
                0 => {}
                1 if n < DECAY_STEPS => {
                    steps[n] = v - 1;
                    n += 1;
                }
                _ => return Decay::Table(Box::new(table)),
            }
        }
        Decay::Steps(steps)
    }

    /// Decays every cell of `view`.
    fn apply(&self, view: &mut [u8]) {
        match self {
            Decay::Steps(steps) => view.iter_mut().for_each(|v| {
                let x = *v;
                *v = steps.iter().fold(x, |y, &s| y - u8::from(x > s));
            }),
            Decay::Table(table) => view.iter_mut().for_each(|v| *v = table[*v as usize]),
        }
    }
}

/// The view history and the robot-estimate channel of one env.
#[derive(Clone, Debug)]
pub struct FeatureMaps {
    grid: Grid,
    decay: Decay,
    robot_channel: bool,
    view: Vec<u8>,
}

impl FeatureMaps {
    /// Empty maps for a configuration.
    pub fn new(cfg: &MapConfig) -> Self {
        let grid = Grid::new(cfg.cells_per_m);
        FeatureMaps {
            grid,
            decay: Decay::new(cfg.view_decay),
            robot_channel: cfg.robot_channel,
            view: vec![0; grid.len()],
        }
    }

    /// The grid.
    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// The view history, row-major.
    pub fn view_history(&self) -> &[u8] {
        &self.view
    }

    /// Clears the view history (episode start).
    pub fn clear(&mut self) {
        self.view.fill(0);
    }

    /// One step of the view history: decay, then fill the field of view with 255.
    pub fn update_view(&mut self, fov_polygon_m: &[Vector2<f64>; 4]) {
        self.decay.apply(&mut self.view);
        let (cols, view) = (self.grid.cols, &mut self.view);
        self.grid.for_each_span(fov_polygon_m, |row, c0, c1| {
            view[row * cols + c0..=row * cols + c1].fill(255)
        });
    }

    /// Mean and standard deviation of the view history, in cell units [0, 255].
    pub fn view_mean_std(&self) -> (f64, f64) {
        let n = self.view.len() as f64;
        let (sum, sum_sq) = self.view.iter().fold((0u64, 0u64), |(s, q), &v| {
            (s + u64::from(v), q + u64::from(v) * u64::from(v))
        });
        let mean = sum as f64 / n;
        (mean, (sum_sq as f64 / n - mean * mean).max(0.0).sqrt())
    }

    /// Writes both channels, `[2, rows, cols]`, into `out`.
    pub fn write(&self, robots: &[Estimate], out: &mut [u8]) {
        let (view_out, robot_out) = out.split_at_mut(self.grid.len());
        view_out.copy_from_slice(&self.view);
        robot_out.fill(0);
        if self.robot_channel {
            for e in robots {
                let cell = &mut robot_out[self.grid.cell_of(e.position_m)];
                *cell = (*cell).max((e.confidence * 254.0 + 1.0) as u8);
            }
        }
    }

    /// Length of the written maps.
    pub fn out_len(&self) -> usize {
        MAP_CHANNELS * self.grid.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(x0: f64, y0: f64, x1: f64, y1: f64) -> [Vector2<f64>; 4] {
        [
            Vector2::new(x0, y0),
            Vector2::new(x1, y0),
            Vector2::new(x1, y1),
            Vector2::new(x0, y1),
        ]
    }

    #[test]
    fn the_decay_steps_decay_every_value_as_the_table_does() {
        for view_decay in [0.99, 0.999, 0.995, 0.98, 0.9, 0.5, 1.0, 0.0] {
            let decay = Decay::new(view_decay);
            let mut values: Vec<u8> = (0..=255).collect();
            decay.apply(&mut values);
            for (v, decayed) in values.iter().enumerate() {
                assert_eq!(*decayed, (v as f64 * view_decay) as u8, "{view_decay}: {v}");
            }
        }
        assert!(matches!(Decay::new(0.99), Decay::Steps([0, 100, 200, 255])));
        assert!(matches!(Decay::new(0.5), Decay::Table(_)));
    }

    #[test]
    fn grid_is_60_by_90_at_10_cells_per_m() {
        let g = Grid::new(10);
        assert_eq!((g.rows, g.cols), (60, 90));
        assert_eq!(g.cell_of(Vector2::new(8.99, 5.99)), 60 * 90 - 1);
        assert_eq!(g.cell_of(Vector2::new(9.0, 6.0)), 60 * 90 - 1, "clamped");
    }

    #[test]
    fn fill_covers_exactly_the_cells_whose_centres_are_inside() {
        let g = Grid::new(10);
        let mut cells = 0;
        g.for_each_span(&square(1.0, 1.0, 2.0, 3.0), |row, c0, c1| {
            assert!((10..30).contains(&row), "y 1..3 m is rows 10..30");
            assert_eq!((c0, c1), (10, 19));
            cells += c1 - c0 + 1;
        });
        assert_eq!(cells, 10 * 20);
        let mut total = 0;
        g.for_each_span(&square(-1000.0, -1000.0, 1000.0, 1000.0), |_, c0, c1| {
            total += c1 - c0 + 1
        });
        assert_eq!(
            total, 5400,
            "a huge polygon fills the whole grid and nothing else"
        );
    }

    #[test]
    fn view_history_decays_by_truncation_then_refills() {
        let cfg = MapConfig {
            enabled: true,
            ..MapConfig::default()
        };
        let mut maps = FeatureMaps::new(&cfg);
        maps.update_view(&square(0.0, 0.0, 1.0, 1.0));
        assert_eq!(maps.view_history()[0], 255);
        let away = square(5.0, 5.0, 6.0, 6.0);
        maps.update_view(&away);
        assert_eq!(maps.view_history()[0], 252, "255 * 0.99 = 252.45 -> 252");
        maps.update_view(&away);
        assert_eq!(maps.view_history()[0], 249);
        let (mean, std) = maps.view_mean_std();
        assert!(mean > 0.0 && std > 0.0);
    }

    #[test]
    fn robot_channel_marks_estimates_when_enabled() {
        let mut e = Estimate::default();
        e.position_m = Vector2::new(4.55, 3.05);
        let mut out = vec![7u8; 2 * 5400];
        FeatureMaps::new(&MapConfig::default()).write(&[e], &mut out);
        assert!(
            out.iter().all(|&v| v == 0),
            "channel 1 off: zeros (the thesis' CNN presets)"
        );
        let on = MapConfig {
            robot_channel: true,
            ..MapConfig::default()
        };
        FeatureMaps::new(&on).write(&[e], &mut out);
        assert_eq!(out[5400 + 30 * 90 + 45], 1, "confidence 0 -> 0 * 254 + 1");
        assert_eq!(out[5400..].iter().filter(|&&v| v != 0).count(), 1);
    }
}
