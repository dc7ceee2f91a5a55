//! Sines of the episode time: `(sin(2 pi t / period) + 1) / 2` at `t = k dt`, a function of
//! the step index k alone (the Pattern action's two scan waves). An env steps k through
//! `0..episode_steps` every episode, so the values are tabulated once per (period, dt, episode
//! length) in the process and shared by every env that asks for them: a step reads a table
//! instead of calling `sin`, and reads the very value `sin` gave.

use std::f64::consts::TAU;
use std::sync::{Arc, Mutex, Weak};

/// `(sin(2 pi t_s / period_s) + 1) / 2`, in [0, 1].
#[inline]
pub fn wave(period_s: f64, t_s: f64) -> f64 {
    ((TAU * t_s / period_s).sin() + 1.0) / 2.0
}

/// Longest table, steps (800 kB): longer episodes compute the steps beyond it.
const MAX_TABULATED_STEPS: u32 = 100_000;

/// [`wave`] at `t = k dt` for `k` in `0..=steps` (at most [`MAX_TABULATED_STEPS`]), and
/// computed directly beyond.
#[derive(Clone, Debug)]
pub struct WaveTable {
    period_s: f64,
    dt_s: f64,
    /// `values[k] == wave(period_s, f64::from(k) * dt_s)`, bit for bit.
    values: Arc<[f64]>,
}

/// (period bits, dt bits, steps) of a table.
type Key = (u64, u64, u32);

/// The tables alive in the process; an entry dies with the last env holding it.
static SHARED: Mutex<Vec<(Key, Weak<[f64]>)>> = Mutex::new(Vec::new());

impl WaveTable {
    /// The table of `period_s` at step `dt_s` for episodes of `steps` steps, shared with every
    /// other holder of the same one.
    pub fn shared(period_s: f64, dt_s: f64, steps: u32) -> Self {
        let steps = steps.min(MAX_TABULATED_STEPS);
        let key = (period_s.to_bits(), dt_s.to_bits(), steps);
        let mut shared = SHARED.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        shared.retain(|(_, table)| table.strong_count() > 0);
        let found = shared
            .iter()
            .find(|(k, _)| *k == key)
            .and_then(|(_, table)| table.upgrade());
        let values = found.unwrap_or_else(|| {
            let values: Arc<[f64]> = (0..=steps).map(|k| wave(period_s, f64::from(k) * dt_s)).collect();
            shared.push((key, Arc::downgrade(&values)));
            values
        });
        WaveTable {
            period_s,
            dt_s,
            values,
        }
    }

    /// The wave at step index `k`.
    #[inline]
    pub fn at(&self, k: u32) -> f64 {
        match self.values.get(k as usize) {
            Some(&value) => value,
            None => wave(self.period_s, f64::from(k) * self.dt_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_wave_bit_for_bit_inside_and_beyond_it() {
        let table = WaveTable::shared(4.0, 0.1, 4000);
        for k in [0, 1, 7, 39, 40, 3999, 4000, 4001, 10_000] {
            assert_eq!(
                table.at(k).to_bits(),
                wave(4.0, f64::from(k) * 0.1).to_bits(),
                "k = {k}"
            );
        }
    }

    #[test]
    fn holders_of_one_key_share_one_table_until_the_last_drops_it() {
        let (a, b) = (
            WaveTable::shared(8.0, 0.05, 123),
            WaveTable::shared(8.0, 0.05, 123),
        );
        assert!(Arc::ptr_eq(&a.values, &b.values));
        assert!(!Arc::ptr_eq(&a.values, &WaveTable::shared(8.0, 0.05, 124).values));
        assert_eq!(WaveTable::shared(8.0, 0.05, u32::MAX).values.len(), 100_001);
        let weak = Arc::downgrade(&a.values);
        drop((a, b));
        assert_eq!(weak.strong_count(), 0);
    }
}
