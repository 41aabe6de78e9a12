//! Softmax and the Gumbel-softmax ("SoftCategorical", temperature 1) of reference §2.3.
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
use crate::thread_pool::{ColumnPart, split_installed};
use rng::open_unit_f32;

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
    gumbel_of(T::of(f64::from(open_unit_f32(rng))))
}

/// `−log(−log u)`: the Gumbel(0, 1) value of a uniform draw u ∈ (0, 1).
#[inline]
fn gumbel_of<T: Real>(u: T) -> T {
    -(-(u.ln())).ln()
}

/// `out ← softmax(logits + g)` column by column, with fresh Gumbel noise from `rng`.
///
/// The uniform draws are taken from `rng` in order, element by element; inside a
/// [`Pool`](crate::thread_pool::Pool)'s `install`, the logarithms and the softmax then run on one
/// range of columns per thread (the same operations on every element, so the same bits).
pub fn gumbel_softmax<T: Real>(logits: &DMatrix<T>, rng: &mut impl Rng, out: &mut DMatrix<T>) {
    assert_eq!(logits.shape(), out.shape());
    for u in out.as_mut_slice() {
        *u = T::of(f64::from(open_unit_f32(rng)));
    }
    let rows = logits.nrows();
    let finish = |cols: std::ops::Range<usize>, out: &mut [T]| {
        let logits = &logits.as_slice()[rows * cols.start..rows * cols.end];
        for (o, &l) in out.iter_mut().zip(logits) {
            *o = l + gumbel_of(*o);
        }
        for column in out.chunks_exact_mut(rows) {
            softmax_in_place(column);
        }
    };
    let n = logits.ncols();
    split_installed(n, 0, [ColumnPart::whole(out)], |cols, [mut part]| {
        finish(cols, part.as_mut_slice())
    });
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
