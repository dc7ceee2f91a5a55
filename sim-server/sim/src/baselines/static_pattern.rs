//! The static scan pattern (the Bit-Bots head pattern, SPEC section 10).

use super::{write_position_action, HeadPolicy};
use crate::env::EnvView;

/// Normalised (pan_n, tilt_n) keyframes, cycled: three scan lines, near the feet (tilt_n 1,
/// 60 deg down), in the middle (0.5) and at the horizon (0); the horizon line is reduced to a
/// single point at pan_n 0, as the Bit-Bots pattern generator does with
/// `reduce_last_scanline = 0`.
pub const KEYFRAMES: [(f64, f64); 8] = [
    (0.0, 1.0),
    (1.0, 1.0),
    (1.0, 0.5),
    (0.0, 0.5),
    (0.0, 0.0),
    (0.0, 0.0),
    (1.0, 0.5),
    (0.0, 0.5),
];

/// Speed along the larger axis, normalised units per step.
const MAX_STEP_N: f64 = 0.03;
/// A keyframe counts as reached within this distance on both axes.
pub(super) const REACHED_N: f64 = 0.1;

/// Moves along straight lines between keyframes at 0.03 per step (larger axis; the other
/// proportionally) and advances when within 0.1 of the next keyframe on both axes.
#[derive(Clone, Debug, Default)]
pub struct StaticPatternBaseline {
    /// Index of the keyframe the current segment starts at.
    index: usize,
    /// Steps taken along the current segment.
    step: u32,
}

/// The index of the keyframe nearest the head position `neck_n` (normalised pan, tilt; the
/// first of equally near ones).
pub(super) fn nearest_keyframe(neck_n: (f64, f64)) -> usize {
    let distance = |k: &(f64, f64)| (k.0 - neck_n.0).hypot(k.1 - neck_n.1);
    (0..KEYFRAMES.len())
        .min_by(|&a, &b| distance(&KEYFRAMES[a]).total_cmp(&distance(&KEYFRAMES[b])))
        .unwrap_or(0)
}

impl StaticPatternBaseline {
    /// At the first keyframe.
    pub fn new() -> Self {
        Self::default()
    }

    /// The keyframe the current segment heads to.
    pub fn next_keyframe_index(&self) -> usize {
        (self.index + 1) % KEYFRAMES.len()
    }

    /// The next commanded (pan_n, tilt_n), advancing the pattern.
    pub fn next_target(&mut self) -> (f64, f64) {
        let from = KEYFRAMES[self.index];
        let to = KEYFRAMES[self.next_keyframe_index()];
        let (dx, dy) = (to.0 - from.0, to.1 - from.1);
        let scale = MAX_STEP_N / dx.abs().max(dy.abs()).max(MAX_STEP_N);
        let t = scale * f64::from(self.step);
        let target = (from.0 + dx * t, from.1 + dy * t);
        if (target.0 - to.0).abs() < REACHED_N && (target.1 - to.1).abs() < REACHED_N {
            self.index = self.next_keyframe_index();
            self.step = 0;
        }
        self.step += 1;
        target
    }
}

impl HeadPolicy for StaticPatternBaseline {
    fn reset(&mut self) {
        *self = Self::new();
    }

    fn act(&mut self, _env: &EnvView, action: &mut [f32]) {
        write_position_action(self.next_target(), action);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn visits_the_8_keyframes_in_order_and_cycles() {
        let mut p = StaticPatternBaseline::new();
        let mut visited = vec![];
        for _ in 0..2000 {
            let before = p.next_keyframe_index();
            let (pan, tilt) = p.next_target();
            assert!((0.0..=1.0).contains(&pan) && (0.0..=1.0).contains(&tilt));
            if p.next_keyframe_index() != before {
                let k = KEYFRAMES[before];
                assert!(
                    (pan - k.0).abs() < 0.1 && (tilt - k.1).abs() < 0.1,
                    "reached keyframe {before}"
                );
                visited.push(before);
            }
        }
        let expected: Vec<usize> = (1..=8).map(|i| i % 8).cycle().take(visited.len()).collect();
        assert_eq!(visited, expected);
        assert!(visited.len() >= 16, "two full cycles in 2000 steps");
    }

    #[test]
    fn finds_the_keyframe_nearest_the_head() {
        assert_eq!(nearest_keyframe((0.9, 0.45)), 2, "(1, 0.5)");
        assert_eq!(nearest_keyframe((0.1, 0.1)), 4, "the first of the two (0, 0)");
    }

    #[test]
    fn moves_003_per_step_along_the_larger_axis() {
        let mut p = StaticPatternBaseline::new();
        let a = p.next_target();
        let b = p.next_target();
        assert!((b.0 - a.0 - 0.03).abs() < 1e-12, "pan moves 0.03 towards (1, 1)");
        assert_eq!(a.1, b.1);
    }
}
