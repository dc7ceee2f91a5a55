//! Uniform random actions: the sanity floor every learned policy must beat.

use super::HeadPolicy;
use crate::env::EnvView;
use crate::rng::{uniform, SimRng};

/// Uniform actions in [-1, 1].
pub struct RandomBaseline {
    rng: SimRng,
}

impl RandomBaseline {
    /// A policy drawing from `rng`.
    pub fn new(rng: SimRng) -> Self {
        RandomBaseline { rng }
    }
}

impl HeadPolicy for RandomBaseline {
    fn reset(&mut self) {}

    fn act(&mut self, _env: &EnvView, action: &mut [f32]) {
        for a in action.iter_mut() {
            *a = uniform(&mut self.rng, -1.0, 1.0) as f32;
        }
    }
}
