//! Deterministic random streams.
//!
//! Every random draw of env `i` in a run seeded `s` comes from one stream derived from
//! `(s, i, episode)` only, so an episode is reproducible bit for bit whichever worker hosts the
//! env and however many other envs exist.

use rand::distr::Open01;
use rand::{Rng, RngCore, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

mod ziggurat_tables;

use ziggurat_tables::{ZIG_NORM_F, ZIG_NORM_R, ZIG_NORM_X};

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

/// A standard normal draw, N(0, 1): `rand_distr::StandardNormal`'s ziggurat, draw for draw
/// and bit for bit (its tables, its arithmetic, its consumption of the stream), with the common
/// case (one 64-bit draw inside a layer's rectangle, nearly every draw) inlined into the caller and
/// the rest out of line. The env draws 16 of these a step; as a call into `rand_distr` each
/// cost about 60 instructions.
#[inline(always)]
pub fn normal(rng: &mut SimRng) -> f64 {
    let bits = rng.next_u64();
    let i = bits as usize & 0xff;
    let x = ziggurat_u(bits) * ZIG_NORM_X[i];
    if x.abs() < ZIG_NORM_X[i + 1] {
        return x;
    }
    normal_outside_layer(rng, i, bits)
}

/// The uniform in [-1, 1) of a ziggurat draw: the 52 high bits as the mantissa of a number in
/// [2, 4), minus 3 (`rand`'s `into_float_with_exponent(1) - 3.0`).
#[inline(always)]
fn ziggurat_u(bits: u64) -> f64 {
    f64::from_bits((bits >> 12) | (1024 << 52)) - 3.0
}

/// The rest of `rand_distr`'s ziggurat loop for a draw `bits` that fell outside layer `i`'s
/// rectangle: the tail of the base layer, the wedge test, or a fresh draw.
#[cold]
#[inline(never)]
fn normal_outside_layer(rng: &mut SimRng, mut i: usize, mut bits: u64) -> f64 {
    loop {
        let u = ziggurat_u(bits);
        let x = u * ZIG_NORM_X[i];
        if x.abs() < ZIG_NORM_X[i + 1] {
            return x;
        }
        if i == 0 {
            return normal_tail(rng, u);
        }
        if ZIG_NORM_F[i + 1] + (ZIG_NORM_F[i] - ZIG_NORM_F[i + 1]) * rng.random::<f64>()
            < (-x * x / 2.0).exp()
        {
            return x;
        }
        bits = rng.next_u64();
        i = bits as usize & 0xff;
    }
}

/// A draw from the normal's tail beyond `ZIG_NORM_R`, on the side of `u` (Marsaglia's method,
/// as `rand_distr` has it).
fn normal_tail(rng: &mut SimRng, u: f64) -> f64 {
    let (mut x, mut y) = (1.0f64, 0.0f64);
    while -2.0 * y < x * x {
        let x_: f64 = rng.sample(Open01);
        let y_: f64 = rng.sample(Open01);
        x = x_.ln() / ZIG_NORM_R;
        y = y_.ln();
    }
    if u < 0.0 {
        x - ZIG_NORM_R
    } else {
        ZIG_NORM_R - x
    }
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

    /// Ten million draws (enough to reach the wedges and the tail many times) equal
    /// `rand_distr`'s bit for bit and leave the stream where it leaves it.
    #[test]
    fn normal_draws_what_rand_distr_draws() {
        let (mut ours, mut theirs) = (episode_rng(3, 1, 4), episode_rng(3, 1, 4));
        for n in 0..10_000_000 {
            let want: f64 = theirs.sample(rand_distr::StandardNormal);
            assert_eq!(normal(&mut ours).to_bits(), want.to_bits(), "draw {n}");
        }
        assert_eq!(ours, theirs);
    }
}
