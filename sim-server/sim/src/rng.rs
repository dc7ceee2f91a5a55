//! Deterministic random streams.
//!
//! Every random draw of env `i` in a run seeded `s` comes from one stream derived from
//! `(s, i, episode)` only, so an episode is reproducible bit for bit whichever worker hosts the
//! env and however many other envs exist.

use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The generator every simulation draw uses.
pub type SimRng = Xoshiro256PlusPlus;

/// SplitMix64 finaliser: a bijective 64-bit mixer.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The stream of episode `episode` of env `env_index` in a run seeded `run_seed`.
pub fn episode_rng(run_seed: u64, env_index: u64, episode: u64) -> SimRng {
    let key = mix64(mix64(mix64(run_seed) ^ env_index) ^ episode.wrapping_mul(0xD6E8_FEB8_6659_FD93));
    SimRng::seed_from_u64(key)
}

/// A Bernoulli draw: true with probability `p`.
#[inline]
pub fn chance(rng: &mut SimRng, p: f64) -> bool {
    rng.random::<f64>() < p
}

/// A standard normal draw, N(0, 1).
#[inline]
pub fn normal(rng: &mut SimRng) -> f64 {
    rng.sample(StandardNormal)
}

/// A uniform draw in [lo, hi).
#[inline]
pub fn uniform(rng: &mut SimRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_depend_on_every_key_part() {
        let first = |s, i, e| episode_rng(s, i, e).random::<u64>();
        let base = first(0, 0, 0);
        assert_eq!(base, first(0, 0, 0));
        assert_ne!(base, first(1, 0, 0));
        assert_ne!(base, first(0, 1, 0));
        assert_ne!(base, first(0, 0, 1));
        assert_ne!(first(0, 1, 0), first(0, 0, 1));
    }
}
