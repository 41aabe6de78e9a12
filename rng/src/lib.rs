//! Seeded, portable random streams.
//!
//! Every stochastic function takes `&mut impl Rng`. The generators are PCG-64 (`rand_pcg::Pcg64`,
//! whose output is fixed by its specification, unlike `StdRng`), and each purpose gets its own stream
//! derived from the run seed, so that adding a draw in one place never shifts another:
//! `stream(seed, Stream::Exploration, actor_id)`.

use rand::Rng;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// The generator used everywhere in the project.
pub type ProjectRng = Pcg64;

/// What a random stream is for. The discriminant is part of the derivation: never reorder.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stream {
    /// Environment resets of the training rollouts (index: actor id).
    Environment = 1,
    /// Gumbel noise for acting in the training rollouts (index: actor id).
    Exploration = 2,
    /// Network initialisation (index: network id).
    Init = 3,
    /// Replay index sampling in the learner.
    Replay = 4,
    /// Gumbel noise inside the MADDPG update (target actions and the actor loss).
    UpdateNoise = 5,
    /// Evaluation episodes (index: evaluation id).
    Evaluation = 6,
    /// Training-scheme draws: shuffle permutations, ensemble members (index: actor id).
    Scheme = 7,
    /// Readout splits and classifier initialisation.
    Readout = 8,
    /// The ensemble update's random member per agent for the target actions (learner).
    TargetMembers = 9,
    /// Interventions on the hidden layer (evaluator::intervention_experiment): index 0 the resets, 1 the control
    /// directions, 2 the ensemble members.
    Intervention = 11,
}

/// SplitMix64 finaliser, used to spread (seed, stream, index) over the 128-bit PCG state.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator for `purpose` number `index` of the run seeded with `seed`.
pub fn stream(seed: u64, purpose: Stream, index: u64) -> ProjectRng {
    let a = splitmix64(seed ^ splitmix64(purpose as u64));
    let b = splitmix64(a ^ splitmix64(index.wrapping_add(0xA5A5_A5A5)));
    let c = splitmix64(b);
    let d = splitmix64(c);
    let state = (u128::from(a) << 64) | u128::from(b);
    let increment = (u128::from(c) << 64) | u128::from(d);
    Pcg64::new(state, increment)
}

/// Uniform on [lo, hi) with 53 random bits, as NumPy's `uniform`.
#[inline]
pub fn uniform_f64(rng: &mut impl Rng, lo: f64, hi: f64) -> f64 {
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

/// Uniform on the open interval (0, 1): never 0 nor 1, so `−log(−log u)` stays finite.
#[inline]
pub fn open_unit_f32(rng: &mut impl Rng) -> f32 {
    open_unit_from_bits(rng.next_u32())
}

/// The top 23 bits of `bits` mapped to the midpoints `(k + ½)·2⁻²³`, all exact in f32: the largest is
/// `1 − 2⁻²⁴` (24 bits would round up to exactly 1.0, whose Gumbel noise is infinite).
#[inline]
pub fn open_unit_from_bits(bits: u32) -> f32 {
    ((bits >> 9) as f32 + 0.5) * (1.0 / (1u32 << 23) as f32)
}

/// Uniform integer in 0..n (Lemire's multiply-shift; the bias is below 2⁻³² for the n used here).
#[inline]
pub fn below(rng: &mut impl Rng, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}

/// Fisher–Yates shuffle, as Python's `random.shuffle` (different generator, same distribution).
pub fn shuffle<T>(rng: &mut impl Rng, items: &mut [T]) {
    for i in (1..items.len()).rev() {
        let j = below(rng, i + 1);
        items.swap(i, j);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_and_stream_give_the_same_numbers_and_others_differ() {
        let mut a = stream(1, Stream::Replay, 0);
        let mut b = stream(1, Stream::Replay, 0);
        let mut c = stream(1, Stream::Replay, 1);
        let mut d = stream(2, Stream::Replay, 0);
        let xa: Vec<u64> = (0..4).map(|_| a.next_u64()).collect();
        let xb: Vec<u64> = (0..4).map(|_| b.next_u64()).collect();
        let xc: Vec<u64> = (0..4).map(|_| c.next_u64()).collect();
        let xd: Vec<u64> = (0..4).map(|_| d.next_u64()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
        assert_ne!(xa, xd);
    }

    #[test]
    fn the_open_unit_interval_excludes_both_ends_even_at_the_extreme_bits() {
        let top = open_unit_from_bits(u32::MAX);
        assert!(top < 1.0, "{top}");
        assert!(-(-(top.ln())).ln() < f32::INFINITY);
        let bottom = open_unit_from_bits(0);
        assert!(bottom > 0.0 && (-(-(bottom.ln())).ln()).is_finite());
    }

    #[test]
    fn uniform_draws_stay_in_their_ranges() {
        let mut rng = stream(3, Stream::Environment, 0);
        for _ in 0..10_000 {
            let x = uniform_f64(&mut rng, -1.0, 1.0);
            assert!((-1.0..1.0).contains(&x));
            let u = open_unit_f32(&mut rng);
            assert!(u > 0.0 && u < 1.0);
            assert!(below(&mut rng, 3) < 3);
        }
    }
}
