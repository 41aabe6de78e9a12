//! Adam with TensorFlow 1's bias correction folded into the step size, per-tensor gradient clipping and
//! Polyak averaging (reference §2.1, §2.6).
//!
//! ```text
//! clip:   g ← g · c / max(‖g‖₂, c)                 c = 0.5, each weight and bias tensor on its own
//! Adam:   m ← m + (g − m)(1 − β₁)                   (TF's ApplyAdam, = β₁m + (1 − β₁)g)
//!         v ← v + (g² − v)(1 − β₂)
//!         α_t = lr · √(1 − β₂ᵗ) / (1 − β₁ᵗ)         β powers kept as running products, as TF does
//!         θ ← θ − α_t · m / (√v + ε)
//! Polyak: θ' ← (1 − τ) θ' + τ θ                     τ = 0.01
//! ```
//!
//! Inside a [`crate::thread_pool::Pool`]'s `install`, Adam and Polyak split the parameters into one
//! range per thread; every element's operations are those of one thread.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::Real;
use crate::thread_pool::{ColumnPart, split_installed};

/// Adam's hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AdamConfig {
    /// Learning rate (default 1e-2, reference §2.1).
    pub lr: f64,
    /// Decay of the first moment (default 0.9).
    pub beta1: f64,
    /// Decay of the second moment (default 0.999).
    pub beta2: f64,
    /// ε added to `√v` in the denominator (default 1e-8).
    pub epsilon: f64,
}

impl Default for AdamConfig {
    /// TF1 defaults with the MADDPG learning rate 1e-2.
    fn default() -> Self {
        Self {
            lr: 1e-2,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
        }
    }
}

/// The optimiser state of one network: first and second moments and the β powers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam<T: Real = f32> {
    config: AdamConfig,
    m: Vec<T>,
    v: Vec<T>,
    beta1_power: T,
    beta2_power: T,
    steps: u64,
}

impl<T: Real> Adam<T> {
    /// A fresh state for `n_params` parameters: zero moments, no steps taken.
    pub fn new(config: AdamConfig, n_params: usize) -> Self {
        Self {
            config,
            m: vec![T::zero(); n_params],
            v: vec![T::zero(); n_params],
            beta1_power: T::of(config.beta1),
            beta2_power: T::of(config.beta2),
            steps: 0,
        }
    }

    /// Lengths of the first and second moment vectors (each the parameter count it optimises).
    pub fn moment_lens(&self) -> (usize, usize) {
        (self.m.len(), self.v.len())
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One Adam step of `params` along `grads`.
    pub fn step(&mut self, params: &mut [T], grads: &[T]) {
        assert_eq!(params.len(), self.m.len());
        assert_eq!(grads.len(), self.m.len());
        let one = T::one();
        let beta1 = T::of(self.config.beta1);
        let beta2 = T::of(self.config.beta2);
        let eps = T::of(self.config.epsilon);
        let lr = T::of(self.config.lr) * (one - self.beta2_power).sqrt() / (one - self.beta1_power);
        let buffers = [
            ColumnPart::flat(params),
            ColumnPart::flat(&mut self.m),
            ColumnPart::flat(&mut self.v),
        ];
        split_installed(
            grads.len(),
            SPLIT_FROM,
            buffers,
            |range, [mut p, mut m, mut v]| {
                let moments = m.as_mut_slice().iter_mut().zip(v.as_mut_slice());
                for ((p, &g), (m, v)) in p.as_mut_slice().iter_mut().zip(&grads[range]).zip(moments)
                {
                    *m += (g - *m) * (one - beta1);
                    *v += (g * g - *v) * (one - beta2);
                    *p -= *m * lr / (v.sqrt() + eps);
                }
            },
        );
        self.beta1_power *= beta1;
        self.beta2_power *= beta2;
        self.steps += 1;
    }
}

/// `g ← g · max_norm / max(‖g‖₂, max_norm)` for each tensor range separately (TF's `clip_by_norm`).
pub fn clip_per_tensor<T: Real>(grads: &mut [T], tensors: &[Range<usize>], max_norm: f64) {
    let c = T::of(max_norm);
    for range in tensors {
        let g = &mut grads[range.clone()];
        let norm = g.iter().fold(T::zero(), |acc, &x| acc + x * x).sqrt();
        let denom = if norm > c { norm } else { c };
        for x in g.iter_mut() {
            *x = *x * c / denom;
        }
    }
}

/// `target ← (1 − tau)·target + tau·online`, element by element.
pub fn polyak<T: Real>(target: &mut [T], online: &[T], tau: f64) {
    assert_eq!(target.len(), online.len());
    let keep = T::of(1.0 - tau);
    let take = T::of(tau);
    split_installed(
        online.len(),
        SPLIT_FROM,
        [ColumnPart::flat(target)],
        |range, [mut t]| {
            for (t, &o) in t.as_mut_slice().iter_mut().zip(&online[range]) {
                *t = keep * *t + take * o;
            }
        },
    );
}

/// The parameter count from which [`Adam::step`] and [`polyak`] split their elements over the
/// installed pool ([`split_installed`]); each element is computed alone, so the split changes no
/// bit. Adam takes about 0.8 ns an element on one Zen 3 core, so a shorter pass (about 3 µs) is
/// not worth waking the workers for.
const SPLIT_FROM: usize = 4096;

#[cfg(test)]
mod tests {
    use super::*;

    /// Two Adam steps on one parameter, computed by hand from the TF1 update rule:
    /// step 1: g = 0.5, m = 0.05, v = 0.00025, α₁ = 1e-2·√0.001/0.1, θ = 1 − α₁·0.05/(√0.00025 + 1e-8).
    /// step 2: g = −0.25, m = 0.045 − 0.025 = 0.02, v = 0.000249750 + 0.0000625 = 0.00031225,
    ///         α₂ = 1e-2·√(1 − 0.999²)/(1 − 0.81).
    #[test]
    fn adam_matches_two_hand_computed_tf1_steps() {
        let mut adam = Adam::<f64>::new(AdamConfig::default(), 1);
        let mut theta = [1.0f64];
        adam.step(&mut theta, &[0.5]);
        let a1 = 1e-2 * 0.001f64.sqrt() / 0.1;
        let expected1 = 1.0 - a1 * 0.05 / (0.00025f64.sqrt() + 1e-8);
        assert!(
            (theta[0] - expected1).abs() < 1e-12,
            "{} vs {}",
            theta[0],
            expected1
        );
        // With g = 0.5 the first step moves θ by almost exactly lr (Adam's unit step).
        assert!((1.0 - theta[0] - 0.01).abs() < 1e-6);
        adam.step(&mut theta, &[-0.25]);
        let m2 = 0.9 * 0.05 + 0.1 * -0.25;
        let v2 = 0.999 * 0.00025 + 0.001 * 0.0625;
        let a2 = 1e-2 * (1.0f64 - 0.999 * 0.999).sqrt() / (1.0 - 0.81);
        let expected2 = expected1 - a2 * m2 / (f64::sqrt(v2) + 1e-8);
        assert!(
            (theta[0] - expected2).abs() < 1e-12,
            "{} vs {}",
            theta[0],
            expected2
        );
        assert_eq!(adam.steps(), 2);
    }

    #[test]
    fn clipping_scales_each_tensor_to_at_most_the_norm_on_its_own() {
        let mut g = vec![3.0f64, 4.0, 0.1, 0.2];
        clip_per_tensor(&mut g, &[0..2, 2..4], 0.5);
        assert!((g[0] - 0.3).abs() < 1e-12 && (g[1] - 0.4).abs() < 1e-12);
        assert_eq!(&g[2..], &[0.1, 0.2]);
    }

    #[test]
    fn polyak_moves_one_percent_towards_the_online_network() {
        let mut target = vec![1.0f64, 0.0];
        polyak(&mut target, &[0.0, 1.0], 0.01);
        assert!((target[0] - 0.99).abs() < 1e-12 && (target[1] - 0.01).abs() < 1e-12);
    }
}
