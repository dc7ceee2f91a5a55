//! Rules 3 to 5 of the [`game_log`](super) module doc: on-field samples with an unwrapped
//! heading, the common span's time grid, and the tracks interpolated on it (field frame).

use nalgebra::Vector2;
use std::f64::consts::{PI, TAU};

use super::parse::Sample;
use crate::field::{FIELD_LENGTH_M, FIELD_WIDTH_M};

/// The log frame has its origin at the field centre.
const CENTRE_M: Vector2<f64> = Vector2::new(FIELD_LENGTH_M / 2.0, FIELD_WIDTH_M / 2.0);

/// One object's poses at every grid point, field frame.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Track {
    pub(super) position_m: Vec<Vector2<f64>>,
    pub(super) yaw_rad: Vec<f64>,
}

/// Rules 3 and 4.
pub(super) fn on_field_unwrapped(samples: Vec<Sample>) -> Vec<Sample> {
    let is_on_field = |s: &Sample| s.xy_m.x.abs() < CENTRE_M.x && s.xy_m.y.abs() < CENTRE_M.y;
    let mut kept: Vec<Sample> = samples.into_iter().filter(is_on_field).collect();
    for i in 1..kept.len() {
        let step_rad = (kept[i].yaw_rad - kept[i - 1].yaw_rad + PI).rem_euclid(TAU) - PI;
        kept[i].yaw_rad = kept[i - 1].yaw_rad + step_rad;
    }
    kept
}

/// The time grid of a log's common span.
pub(super) struct Grid {
    start_s: f64,
    dt_s: f64,
    points: usize,
}

impl Grid {
    /// Rule 5; every series must be non-empty.
    pub(super) fn common_span<'a>(series: impl Iterator<Item = &'a Vec<Sample>> + Clone, dt_s: f64) -> Grid {
        let start_s = series.clone().map(|s| s[0].t_s).fold(f64::NEG_INFINITY, f64::max);
        let end_s = series.map(|s| s[s.len() - 1].t_s).fold(f64::INFINITY, f64::min);
        let span_steps = ((end_s - start_s) / dt_s + 1e-9).floor();
        let points = if span_steps >= 0.0 {
            span_steps as usize + 1
        } else {
            0
        };
        Grid {
            start_s,
            dt_s,
            points,
        }
    }

    /// `samples` (which cover the span) linearly interpolated at every grid point and shifted
    /// to the field frame.
    pub(super) fn interpolate(&self, samples: &[Sample]) -> Track {
        let mut track = Track {
            position_m: Vec::with_capacity(self.points),
            yaw_rad: Vec::with_capacity(self.points),
        };
        let mut j = 0;
        for k in 0..self.points {
            let t_s = self.start_s + k as f64 * self.dt_s;
            while j + 1 < samples.len() && samples[j + 1].t_s <= t_s {
                j += 1;
            }
            let a = samples[j];
            let f = samples
                .get(j + 1)
                .map_or(0.0, |b| ((t_s - a.t_s) / (b.t_s - a.t_s)).max(0.0));
            let b = samples.get(j + 1).unwrap_or(&a);
            track.position_m.push(a.xy_m.lerp(&b.xy_m, f) + CENTRE_M);
            track.yaw_rad.push(a.yaw_rad + f * (b.yaw_rad - a.yaw_rad));
        }
        track
    }
}
