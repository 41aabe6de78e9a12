//! What tests of every crate build their inputs from: random transition records and small actor
//! networks. Only in test builds (`cfg(test)`) and behind the `testing` feature, which the other
//! crates' dev-dependencies enable, so it is never in a release binary.

use rand::Rng;

use crate::env::ACTION_DIM;
use crate::nn::{Mlp, MlpShape};
use crate::rng::uniform_f64;
use crate::transition::TransitionLayout;

/// Fills `record` with uniform values in (−1, 1), turns each agent's action into a distribution
/// (|a| / Σ|a|) and clears the done flags. The seating blocks keep their random values: a caller
/// that needs valid trainer ids writes them after.
pub fn random_record(layout: &TransitionLayout, rng: &mut impl Rng, record: &mut [f32]) {
    for x in record.iter_mut() {
        *x = uniform_f64(rng, -1.0, 1.0) as f32;
    }
    for a in record[layout.actions()].chunks_exact_mut(ACTION_DIM) {
        let sum: f32 = a.iter().map(|v| v.abs()).sum();
        a.iter_mut().for_each(|v| *v = v.abs() / sum);
    }
    record[layout.done()].fill(0.0);
}

/// The actor shape of the default environment with `hidden` units: 18 → hidden → hidden → 5.
pub fn actor_shape(hidden: usize) -> MlpShape {
    MlpShape {
        input: crate::env::EnvConfig::default().obs_dim(),
        hidden,
        output: ACTION_DIM,
    }
}

/// `count` Glorot-initialised networks of `shape`, drawn one after the other from `rng`.
pub fn glorot_actors(count: usize, shape: MlpShape, rng: &mut impl Rng) -> Vec<Mlp> {
    (0..count).map(|_| Mlp::glorot(shape, rng)).collect()
}
