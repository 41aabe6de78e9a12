//! The core's fused-multiply-add ceiling for `intentions bench peak`: independent fma chains in
//! vector registers, with no loads or stores, on one path of `nn::kernel`.
#![allow(unsafe_code)]

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

use nn::kernel::Isa;

/// What [`fma_chains`] did: the sum of its accumulators' lanes and the flops it took.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FmaChains {
    /// Σ over every lane of every accumulator (`chains · lanes · steps · x · y` when exact).
    pub sum: f64,
    /// `2 · chains · lanes · steps`: one multiply and one add per lane per fma.
    pub flops: f64,
    /// Independent accumulators (vector registers).
    pub chains: usize,
}

/// Independent fused-multiply-add chains in registers, with no loads or stores: the core's ceiling for
/// any product of `nn::kernel` (`intentions bench peak`). Each of the accumulators, one vector register
/// each (12 ymm with AVX2, as many as the two-vector tile's; 24 zmm with AVX-512, as the tile's; 12
/// floats in the scalar path), every lane starting at +0, runs `acc ← fma(x, y, acc)` `steps` times;
/// with 4-cycle fma latency and two fma units, 8 or more chains keep both units busy.
///
/// Panics if `isa` is not supported (a bug: callers pass [`Isa::best`] or a checked one).
pub fn fma_chains(isa: Isa, x: f32, y: f32, steps: u64) -> FmaChains {
    assert!(isa.supported(), "{isa:?} is not supported by this CPU");
    // opaque operands, so that the chains cannot be folded
    let (x, y) = std::hint::black_box((x, y));
    let (sum, chains) = match isa {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: avx512f is supported (asserted above).
        Isa::Avx512 | Isa::Avx512Tiles => (unsafe { fma_chains_avx512(x, y, steps) }, 24),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: avx2 and fma are supported (asserted above).
        Isa::Avx2 => (unsafe { fma_chains_avx2(x, y, steps) }, 12),
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx512 | Isa::Avx512Tiles | Isa::Avx2 => {
            unreachable!("no such instruction set on this target")
        }
        Isa::Scalar => {
            let mut acc = [0.0f32; 12];
            for _ in 0..steps {
                for a in acc.iter_mut() {
                    *a = x.mul_add(y, *a);
                }
            }
            (lane_sum(&acc), 12)
        }
    };
    FmaChains {
        sum,
        flops: 2.0 * (chains * isa.lanes()) as f64 * steps as f64,
        chains,
    }
}

/// The sum, in f64, of the accumulators' lanes (vector registers stored to `lanes`).
fn lane_sum(lanes: &[f32]) -> f64 {
    lanes.iter().map(|&a| f64::from(a)).sum()
}

/// [`fma_chains`] on 12 ymm accumulators.
///
/// # Safety
/// The CPU must have `avx2` and `fma`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_chains_avx2(x: f32, y: f32, steps: u64) -> f64 {
    let (x, y) = (_mm256_set1_ps(x), _mm256_set1_ps(y));
    let mut acc = [_mm256_setzero_ps(); 12];
    for _ in 0..steps {
        for a in acc.iter_mut() {
            *a = _mm256_fmadd_ps(x, y, *a);
        }
    }
    let mut lanes = [0.0f32; 12 * 8];
    for (a, out) in acc.iter().zip(lanes.chunks_exact_mut(8)) {
        // SAFETY: 8 floats of a local array.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), *a) };
    }
    lane_sum(&lanes)
}

/// [`fma_chains`] on 24 zmm accumulators.
///
/// # Safety
/// The CPU must have `avx512f`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn fma_chains_avx512(x: f32, y: f32, steps: u64) -> f64 {
    let (x, y) = (_mm512_set1_ps(x), _mm512_set1_ps(y));
    let mut acc = [_mm512_setzero_ps(); 24];
    for _ in 0..steps {
        for a in acc.iter_mut() {
            *a = _mm512_fmadd_ps(x, y, *a);
        }
    }
    let mut lanes = [0.0f32; 24 * 16];
    for (a, out) in acc.iter().zip(lanes.chunks_exact_mut(16)) {
        // SAFETY: 16 floats of a local array.
        unsafe { _mm512_storeu_ps(out.as_mut_ptr(), *a) };
    }
    lane_sum(&lanes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fma_chains_run_every_step_on_every_lane() {
        for isa in Isa::ALL.into_iter().filter(|i| i.supported()) {
            // x·y = 0.25 exactly, and every partial sum up to 250 is exact in f32
            let steps = 1000;
            let run = fma_chains(isa, 0.5, 0.5, steps);
            let lanes = (run.chains * isa.lanes()) as f64;
            assert_eq!(run.sum, lanes * 0.25 * steps as f64, "{isa:?}");
            assert_eq!(run.flops, 2.0 * lanes * steps as f64, "{isa:?}");
            assert!(
                run.chains >= 8,
                "{isa:?}: too few chains to fill two 4-cycle fma units"
            );
            assert_eq!(fma_chains(isa, 1.5, -2.0, 0).sum, 0.0, "{isa:?}");
        }
    }
}
