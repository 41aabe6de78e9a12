//! The inner loop of one mini-batch of the softmax regression, fused per sample:
//!
//! ```text
//! for each sample s of the batch (a row x of the training matrix, read in place):
//!     z_o = b_o + ⟨x, W_o⟩                    (W_o: column o of W, d values)
//!     P   = softmax(z) or σ(z);  loss += −log clip(P_y);  Δ = P − Y
//!     ∂W_o += Δ_o · x,   ∂b_o += Δ_o          (sums; the caller scales by 1/B)
//! ```
//!
//! Each row is read once, straight from the training matrix (no gather, no packing), which for
//! K' ≤ 3 outputs is several times faster than two gemm calls. On x86-64 CPUs with AVX2 and FMA
//! (detected at run time) the same code is compiled with those features; elsewhere it runs as plain
//! Rust. The two differ only in the rounding of fused multiply-adds.
#![allow(unsafe_code)]

/// Most outputs a fit can have (one per landmark).
pub const MAX_OUTPUTS: usize = common::config::MAX_LANDMARKS;
const CLIP: f64 = 1e-10;

/// One mini-batch's inputs and outputs.
#[derive(Debug)]
pub struct BatchPass<'a> {
    /// Training matrix, sample after sample (`dim` values each).
    pub x: &'a [f64],
    /// Features per sample d.
    pub dim: usize,
    /// Class index (0..K) of every training sample.
    pub class: &'a [usize],
    /// The samples of this batch.
    pub rows: &'a [usize],
    /// W, d × K' column-major.
    pub w: &'a [f64],
    /// b, K' values.
    pub b: &'a [f64],
    /// Written: Σ_s Δ_s x_sᵀ (d × K', column-major).
    pub grad_w: &'a mut [f64],
    /// Written: Σ_s Δ_s (K' values).
    pub grad_b: &'a mut [f64],
}

impl BatchPass<'_> {
    /// Runs the pass; returns the batch's summed data loss Σ_s −log clip(P_s,y).
    pub fn run(&mut self) -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports AVX2 and FMA, checked just above.
                return unsafe { run_avx2_fma(self) };
            }
        }
        pass::<false>(self)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_avx2_fma(p: &mut BatchPass<'_>) -> f64 {
    pass::<true>(p)
}

#[inline(always)]
fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
    if FMA { a.mul_add(b, c) } else { a * b + c }
}

#[inline(always)]
fn dot<const FMA: bool>(x: &[f64], w: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if FMA {
        // SAFETY: `FMA = true` is only instantiated by `run_avx2_fma`, after the CPU check.
        return unsafe { avx::dot(x, w) };
    }
    let mut sum = 0.0;
    for (&a, &b) in x.iter().zip(w) {
        sum = madd::<FMA>(a, b, sum);
    }
    sum
}

#[inline(always)]
fn axpy<const FMA: bool>(alpha: f64, x: &[f64], y: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if FMA {
        // SAFETY: as in `dot`.
        return unsafe { avx::axpy(alpha, x, y) };
    }
    for (y, &x) in y.iter_mut().zip(x) {
        *y = madd::<FMA>(alpha, x, *y);
    }
}

/// AVX2 + FMA versions of the two vector loops (4 lanes, two independent accumulators).
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::{
        _mm256_add_pd, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd,
        _mm256_storeu_pd,
    };

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub fn dot(x: &[f64], w: &[f64]) -> f64 {
        let n = x.len().min(w.len());
        let whole = n / 8 * 8;
        let (mut lo, mut hi) = (_mm256_setzero_pd(), _mm256_setzero_pd());
        let (xp, wp) = (x.as_ptr(), w.as_ptr());
        let mut k = 0;
        // Every load below reads 4 lanes at k + 4j with k + 16 ≤ whole (first loop) or k + 8 ≤ whole
        // (second loop), and whole ≤ n, the length of both slices.
        while k + 16 <= whole {
            let (mut lo2, mut hi2) = (_mm256_setzero_pd(), _mm256_setzero_pd());
            // SAFETY: k + 16 ≤ whole ≤ n: the 16 values read from each slice are inside it.
            unsafe {
                lo = _mm256_fmadd_pd(_mm256_loadu_pd(xp.add(k)), _mm256_loadu_pd(wp.add(k)), lo);
                hi = _mm256_fmadd_pd(
                    _mm256_loadu_pd(xp.add(k + 4)),
                    _mm256_loadu_pd(wp.add(k + 4)),
                    hi,
                );
                lo2 = _mm256_fmadd_pd(
                    _mm256_loadu_pd(xp.add(k + 8)),
                    _mm256_loadu_pd(wp.add(k + 8)),
                    lo2,
                );
                hi2 = _mm256_fmadd_pd(
                    _mm256_loadu_pd(xp.add(k + 12)),
                    _mm256_loadu_pd(wp.add(k + 12)),
                    hi2,
                );
            }
            lo = _mm256_add_pd(lo, lo2);
            hi = _mm256_add_pd(hi, hi2);
            k += 16;
        }
        while k < whole {
            // SAFETY: k + 8 ≤ whole ≤ n (whole is a multiple of 8): the 8 values read are inside.
            unsafe {
                lo = _mm256_fmadd_pd(_mm256_loadu_pd(xp.add(k)), _mm256_loadu_pd(wp.add(k)), lo);
                hi = _mm256_fmadd_pd(
                    _mm256_loadu_pd(xp.add(k + 4)),
                    _mm256_loadu_pd(wp.add(k + 4)),
                    hi,
                );
            }
            k += 8;
        }
        let mut lanes = [0.0f64; 4];
        // SAFETY: `lanes` holds 4 f64.
        unsafe { _mm256_storeu_pd(lanes.as_mut_ptr(), _mm256_add_pd(lo, hi)) };
        let mut sum = (lanes[0] + lanes[2]) + (lanes[1] + lanes[3]);
        for k in whole..n {
            sum = x[k].mul_add(w[k], sum);
        }
        sum
    }

    #[inline]
    #[target_feature(enable = "avx2,fma")]
    pub fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
        let n = x.len().min(y.len());
        let whole = n / 4 * 4;
        let a = _mm256_set1_pd(alpha);
        let (xp, yp) = (x.as_ptr(), y.as_mut_ptr());
        for k in (0..whole).step_by(4) {
            // SAFETY: k + 4 ≤ whole ≤ n, the length of both slices; `y` is borrowed mutably.
            unsafe {
                _mm256_storeu_pd(
                    yp.add(k),
                    _mm256_fmadd_pd(a, _mm256_loadu_pd(xp.add(k)), _mm256_loadu_pd(yp.add(k))),
                )
            };
        }
        for k in whole..n {
            y[k] = alpha.mul_add(x[k], y[k]);
        }
    }
}

#[inline(always)]
fn pass<const FMA: bool>(p: &mut BatchPass<'_>) -> f64 {
    let d = p.dim;
    let outputs = p.b.len();
    assert!(outputs <= MAX_OUTPUTS && p.w.len() == d * outputs && p.grad_w.len() == d * outputs);
    p.grad_w.fill(0.0);
    p.grad_b.fill(0.0);
    let mut z = [0.0f64; MAX_OUTPUTS];
    let mut loss = 0.0;
    for &s in p.rows {
        let x = &p.x[s * d..(s + 1) * d];
        for o in 0..outputs {
            z[o] = p.b[o] + dot::<FMA>(x, &p.w[o * d..(o + 1) * d]);
        }
        loss += activate_loss_delta(&mut z[..outputs], p.class[s]);
        for o in 0..outputs {
            axpy::<FMA>(z[o], x, &mut p.grad_w[o * d..(o + 1) * d]);
            p.grad_b[o] += z[o];
        }
    }
    loss
}

/// Turns one sample's logits into probabilities, returns −log of the clipped probability of class `y`
/// (sklearn's `log_loss` / `binary_log_loss` terms), and leaves Δ = P − Y in `z`.
#[inline(always)]
pub fn activate_loss_delta(z: &mut [f64], y: usize) -> f64 {
    if z.len() == 1 {
        // one logistic unit; the target is 1 for the second class
        let p = 1.0 / (1.0 + (-z[0]).exp());
        let target = y as f64;
        let pc = p.clamp(CLIP, 1.0 - CLIP);
        z[0] = p - target;
        // sklearn's −(y·log p + (1 − y)·log(1 − p)); the term with weight 0 is exactly 0 (p is clipped)
        if y == 1 { -pc.ln() } else { -(1.0 - pc).ln() }
    } else {
        // branch-free: which output is largest is random, so branching on it mispredicts
        let max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mut sum = 0.0;
        for v in z.iter_mut() {
            *v = (*v - max).exp();
            sum += *v;
        }
        for v in z.iter_mut() {
            *v /= sum;
        }
        let loss = -z[y].clamp(CLIP, 1.0 - CLIP).ln();
        z[y] -= 1.0;
        loss
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fused_pass_equals_the_plain_one_to_rounding() {
        let d = 37;
        let x: Vec<f64> = (0..5 * d)
            .map(|i| ((i * 7919) % 101) as f64 / 50.0 - 1.0)
            .collect();
        let w: Vec<f64> = (0..3 * d)
            .map(|i| ((i * 104729) % 89) as f64 / 44.0 - 1.0)
            .collect();
        let b = [0.1, -0.2, 0.3];
        let class = [0, 2, 1, 1, 0];
        let rows = [4, 0, 2];
        let mut g1 = vec![0.0; 3 * d];
        let mut gb1 = [0.0; 3];
        let mut g2 = g1.clone();
        let mut gb2 = gb1;
        let l1 = BatchPass {
            x: &x,
            dim: d,
            class: &class,
            rows: &rows,
            w: &w,
            b: &b,
            grad_w: &mut g1,
            grad_b: &mut gb1,
        }
        .run();
        let l2 = pass::<false>(&mut BatchPass {
            x: &x,
            dim: d,
            class: &class,
            rows: &rows,
            w: &w,
            b: &b,
            grad_w: &mut g2,
            grad_b: &mut gb2,
        });
        assert!((l1 - l2).abs() < 1e-12);
        assert!(g1.iter().zip(&g2).all(|(a, b)| (a - b).abs() < 1e-12));
        // and Σ Δ sums to zero over the outputs of a softmax (each sample's P sums to 1, Y too)
        assert!(gb1.iter().sum::<f64>().abs() < 1e-12);
    }
}
