//! Softmax and the Gumbel-softmax ("SoftCategorical", temperature 1) of reference spec §2.3.
//!
//! ```text
//! sample(ℓ) = softmax(ℓ + g),  g_k = −log(−log u_k),  u_k ~ U(0, 1)     (acting, targets, actor loss)
//! mode(ℓ)   = softmax(ℓ)                                                 (deterministic evaluation)
//! ∂L/∂ℓ     = a ⊙ (∂L/∂a − ⟨a, ∂L/∂a⟩)                                   (softmax backward; g is a constant)
//! ```
//!
//! Matrices are `5 × B`, one sample per column.

use nalgebra::DMatrix;
use rand::Rng;

use super::Real;
use crate::rng::open_unit_f32;

/// Softmax of one column in place, shifted by its maximum for stability.
#[inline]
pub fn softmax_in_place<T: Real>(column: &mut [T]) {
    let max = column
        .iter()
        .copied()
        .fold(T::min_value().unwrap_or(T::zero()), |a, b| {
            if b > a { b } else { a }
        });
    let mut sum = T::zero();
    for v in column.iter_mut() {
        *v = (*v - max).exp();
        sum += *v;
    }
    for v in column.iter_mut() {
        *v /= sum;
    }
}

/// One Gumbel(0, 1) draw.
#[inline]
pub fn gumbel_noise<T: Real>(rng: &mut impl Rng) -> T {
    let u = T::of(f64::from(open_unit_f32(rng)));
    -(-(u.ln())).ln()
}

/// `out ← softmax(logits + g)` column by column, with fresh Gumbel noise from `rng`.
pub fn gumbel_softmax<T: Real>(logits: &DMatrix<T>, rng: &mut impl Rng, out: &mut DMatrix<T>) {
    assert_eq!(logits.shape(), out.shape());
    for (o, &l) in out.as_mut_slice().iter_mut().zip(logits.as_slice()) {
        *o = l + gumbel_noise::<T>(rng);
    }
    for column in out.as_mut_slice().chunks_exact_mut(logits.nrows()) {
        softmax_in_place(column);
    }
}

/// `out ← softmax(logits)` column by column (the deterministic "mode" action).
pub fn softmax<T: Real>(logits: &DMatrix<T>, out: &mut DMatrix<T>) {
    assert_eq!(logits.shape(), out.shape());
    out.copy_from(logits);
    for column in out.as_mut_slice().chunks_exact_mut(logits.nrows()) {
        softmax_in_place(column);
    }
}

/// `d_logits ← a ⊙ (d_a − ⟨a, d_a⟩)` column by column, where `a` is the softmax output.
pub fn softmax_backward<T: Real>(a: &DMatrix<T>, d_a: &DMatrix<T>, d_logits: &mut DMatrix<T>) {
    assert_eq!(a.shape(), d_a.shape());
    assert_eq!(a.shape(), d_logits.shape());
    let rows = a.nrows();
    for ((a, da), dl) in a
        .as_slice()
        .chunks_exact(rows)
        .zip(d_a.as_slice().chunks_exact(rows))
        .zip(d_logits.as_mut_slice().chunks_exact_mut(rows))
    {
        let dot = a
            .iter()
            .zip(da)
            .fold(T::zero(), |acc, (&x, &y)| acc + x * y);
        for k in 0..rows {
            dl[k] = a[k] * (da[k] - dot);
        }
    }
}
