//! `C ← A·B + β·C` in f32, β ∈ {0, 1}, with exactly the bits of matrixmultiply 0.3.11 (its AVX-512
//! kernel, α = 1) on every machine, instruction set and thread count.
//!
//! matrixmultiply computes each output element as a fused-multiply-add chain over k, ascending,
//! starting from 0, cut into blocks of [`KC`] = 256 (its `S_KC`). With
//! `s_b = fma(a_{i,p}, b_{p,j}, …)` over the p of block b,
//!
//! ```text
//! c_ij ← s_1            (β = 0, C is not read)
//! c_ij ← c_ij + s_1     (β = 1)
//! c_ij ← c_ij + s_b     for every later block b = 2, 3, …     (k > 256 only)
//! ```
//!
//! each `+` one rounding. This module keeps that order and vectorises over the output only: the rows
//! of C go into the lanes (16 with AVX-512, 8 with AVX2 + FMA, 1 in the scalar path, which uses
//! `f32::mul_add`), so every path and every split of the output columns over threads gives the same
//! bits. Nothing is vectorised over k.
//!
//! **Paths** ([`Isa`]). On a CPU with AVX-512 the products go by default to the module's own
//! AVX-512 tiles ([`Isa::Avx512Tiles`]); matrixmultiply itself (its AVX-512 kernel defines the bits,
//! so they are right by construction), with the epilogue below as passes over C, is the floor they
//! were measured to beat ([`Isa::Avx512`]; docs/performance.md has each path's round). Elsewhere
//! the module's AVX2 + FMA tiles, or the scalar path. [`Isa::best`] picks the widest; [`force_isa`]
//! (for benchmarks) and [`Product::run`] (for tests) take any path the CPU supports. The tests check
//! both AVX-512 paths on every machine: natively where the CPU has AVX-512, on an emulated one
//! where it has none (docs/testing.md).
//!
//! **Layout.** A product is `m×k · k×n → m×n` on strided matrices (element (i, j) at `ptr + i·rs +
//! j·cs`). The lanes need contiguous columns of A: when A's row stride is not 1 the product is either
//! computed transposed (`Cᵀ = Bᵀ Aᵀ`, when Bᵀ has contiguous columns) or A is first copied into a
//! column-major buffer (on the vector paths, by 8 × 8 blocks transposed in AVX2 registers). B is
//! read in place, one broadcast per element, so the batch (the n = 1024 columns) is never packed.
//! A register tile is two vectors of rows × up to 14 columns with AVX-512 (28 of the 32 zmm
//! registers hold accumulators) or 6 with AVX2 (12 of the 16 ymm registers); a tile of one vector
//! of rows (the 5-logit and 1-value layers) is 28 columns wide with AVX-512 and 12 with AVX2.
//! With AVX2 (on the AVX2 path, and on the AVX-512 tiles' path), a product of at most 8 rows whose
//! B has contiguous columns (among them those layers' forward passes) runs the other way: the lanes
//! over 8 columns of C, each 8 × 8 block of B transposed in registers, so that 8 lanes are busy
//! rather than 1 or 5 of 8 or 16; the chain of each element is the same.
//!
//! **Epilogue.** As it stores a tile, the kernel can add a bias (`C ← b 1ᵀ + A·B`, one rounding, as a
//! bias-filled C with β = 1), apply a ReLU (`max(C, 0)`) and the ReLU's derivative read off an
//! activation h (`C ← C ⊙ [h > 0]`), so the layers of the networks need no pass over their outputs.
//!
//! **Threads.** [`Pool`] (`crate::thread_pool`) splits the output columns into contiguous, equal
//! ranges, one per thread; a range's elements are computed exactly as by one thread, so the result
//! does not depend on the thread count.
#![allow(unsafe_code)]

use std::cell::RefCell;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::Real;
use crate::thread_pool::{Pool, with_installed};

/// Length of the k blocks whose partial sums are added into C one at a time (matrixmultiply's `S_KC`).
pub const KC: usize = 256;
/// The unit of the threads' column ranges, and the width of the one-vector AVX2 and the scalar tiles
/// (a multiple of the AVX2 tiles' widths, so each range is whole tiles there; an AVX-512 range ends
/// in a narrower tile, which changes no bits).
pub const NR: usize = 12;

/// The path a product runs on: an instruction set, and whose code uses it. All give the same bits;
/// they differ only in speed. [`Isa::best`] picks the default; the others are for the tests (which
/// run every path the CPU supports) and for `intentions bench --isa` (which times each).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// `avx512f`: the products by matrixmultiply's own sgemm (its AVX-512 kernel, the one whose
    /// order defines the bits), the epilogue as passes over C ([`run_by_matrixmultiply`]): the
    /// floor that the module's own AVX-512 tiles were measured to beat (`intentions bench update
    /// --isa avx512`).
    Avx512,
    /// `avx512f`: the module's own tiles of two vectors of 16 rows × 14 columns (28 zmm
    /// accumulators, two of A and one broadcast of B: 31 of the 32 registers) or one vector × 28
    /// columns, the rows past m masked; a product of at most 8 rows by [`few_rows_avx2`]. The
    /// default on a CPU with AVX-512.
    Avx512Tiles,
    /// 8 lanes, `avx2` and `fma`: the module's tiles.
    Avx2,
    /// One lane, `f32::mul_add` (a hardware FMA where the target has one, a correctly rounded
    /// software fma otherwise).
    Scalar,
}

impl Isa {
    /// Every path, widest first.
    pub const ALL: [Isa; 4] = [Isa::Avx512, Isa::Avx512Tiles, Isa::Avx2, Isa::Scalar];

    /// The default path: the widest instruction set this CPU has (on AVX-512, the module's own
    /// tiles, measured faster than matrixmultiply's kernel: docs/performance.md).
    pub fn best() -> Self {
        if Isa::Avx512Tiles.supported() {
            Isa::Avx512Tiles
        } else if Isa::Avx2.supported() {
            Isa::Avx2
        } else {
            Isa::Scalar
        }
    }

    /// The path of this process's products: the one [`force_isa`] set, else [`Isa::best`].
    pub fn selected() -> Self {
        match FORCED.load(Ordering::Relaxed) {
            0 => Isa::best(),
            i => Isa::ALL[i - 1],
        }
    }

    /// The path's name, as `intentions bench --isa` takes it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx512Tiles => "avx512-tiles",
            Isa::Avx2 => "avx2",
            Isa::Scalar => "scalar",
        }
    }

    /// Whether the products go to matrixmultiply rather than to the module's tiles.
    fn by_matrixmultiply(self) -> bool {
        self == Isa::Avx512
    }

    /// Floats per vector.
    pub fn lanes(self) -> usize {
        match self {
            Isa::Avx512 | Isa::Avx512Tiles => 16,
            Isa::Avx2 => 8,
            Isa::Scalar => 1,
        }
    }

    /// Rows of a register tile, and of a panel of packed A: two vectors.
    fn panel(self) -> usize {
        2 * self.lanes()
    }

    /// Columns of a register tile of one or two vectors of rows: its accumulators, A's vectors and
    /// one broadcast must fit the vector registers (32 zmm with AVX-512: 28 + 2 + 1 for two vectors
    /// × 14 columns, 28 + 1 + 1 for one vector × 28; 16 ymm with AVX2: 12 + 3 for two vectors × 6
    /// columns, 12 + 2 for one vector × 12; a two-vector 12-column AVX2 tile would spill its
    /// accumulators to the stack on every step of k, at a quarter of the speed). A one-vector tile
    /// (the 5-logit and 1-value layers) needs one broadcast per fma, and with 12 columns it has the
    /// 8 independent chains two 4-cycle fma units need. The width changes only which elements
    /// share a tile, never an element's bits.
    fn tile_cols(self, two_vectors: bool) -> usize {
        match (self, two_vectors) {
            // (`Isa::Avx512` runs matrixmultiply's kernel, not these tiles)
            (Isa::Avx512 | Isa::Avx512Tiles, true) => AVX512_TILE_COLS,
            (Isa::Avx512 | Isa::Avx512Tiles, false) => 2 * AVX512_TILE_COLS,
            (Isa::Scalar, _) | (Isa::Avx2, false) => NR,
            (Isa::Avx2, true) => NR / 2,
        }
    }

    /// Columns of C (and B) per block of [`run_tiles`]: whole tiles of both heights.
    fn column_block(self) -> usize {
        match self {
            Isa::Avx512 | Isa::Avx512Tiles => 2 * AVX512_TILE_COLS,
            Isa::Avx2 | Isa::Scalar => COLUMN_BLOCK,
        }
    }

    /// Whether this CPU can run the path.
    pub fn supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 | Isa::Avx512Tiles => std::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => {
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
            }
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx512 | Isa::Avx512Tiles | Isa::Avx2 => false,
            Isa::Scalar => true,
        }
    }
}

/// Columns of a two-vector [`Isa::Avx512Tiles`] tile.
const AVX512_TILE_COLS: usize = 14;

/// The forced path: 0 for none ([`Isa::best`]), else 1 + its index in [`Isa::ALL`].
static FORCED: AtomicUsize = AtomicUsize::new(0);

/// A path this CPU cannot run.
#[derive(Debug, thiserror::Error)]
#[error("the {} path needs an instruction set this CPU does not have", .0.name())]
pub struct Unsupported(pub Isa);

/// Makes `isa` the path of every later product of this process ([`Isa::selected`]: the products
/// outside a pool and the pools built after the call), for benchmarks that time each path. The bits
/// are the same on every path, so no result changes.
pub fn force_isa(isa: Isa) -> Result<(), Unsupported> {
    if !isa.supported() {
        return Err(Unsupported(isa));
    }
    let index = Isa::ALL.iter().position(|&i| i == isa).unwrap_or(0);
    FORCED.store(index + 1, Ordering::Relaxed);
    Ok(())
}

/// One product `C ← A·B + β·C` on raw strided matrices: A is `m×k`, B `k×n`, C `m×n`.
#[derive(Debug, Clone, Copy)]
pub struct Product {
    /// Rows of A and C.
    pub m: usize,
    /// Columns of A, rows of B: the length of each fused-multiply-add chain.
    pub k: usize,
    /// Columns of B and C.
    pub n: usize,
    /// Element (0, 0) of A.
    pub a: *const f32,
    /// Row stride of A, in floats.
    pub rsa: isize,
    /// Column stride of A, in floats.
    pub csa: isize,
    /// Element (0, 0) of B.
    pub b: *const f32,
    /// Row stride of B, in floats.
    pub rsb: isize,
    /// Column stride of B, in floats.
    pub csb: isize,
    /// β = 1 (add into C) when true, β = 0 (C is overwritten, not read) when false.
    pub accumulate: bool,
    /// The epilogue's bias, one per row of C (null: none): `C ← b 1ᵀ + A·B` with one rounding per
    /// element, exactly as C filled with b and then `C ← C + A·B`. Needs `accumulate == false`.
    pub bias: *const f32,
    /// The epilogue's ReLU: `C ← max(C, 0)` after the last k block (+0 for −0 and NaN, as
    /// `Real::relu`).
    pub relu: bool,
    /// The epilogue's ReLU mask (null: none): `C ← C ⊙ [h > 0]` after the last k block (and after
    /// `relu`), h an `m×n` matrix stored with C's strides: the backward pass of a ReLU read off its
    /// output, element by element `Real::relu_grad(c, h)` (+0 where `h ≤ 0` or h is NaN, c's own bits
    /// elsewhere).
    pub mask: *const f32,
    /// Element (0, 0) of C, written.
    pub c: *mut f32,
    /// Row stride of C, in floats.
    pub rsc: isize,
    /// Column stride of C, in floats.
    pub csc: isize,
}

// SAFETY: a `Product` is only a description; whoever builds one promises (see [`Product::run`]) that the
// pointers stay valid while it runs, and the pool writes disjoint column ranges of C from each thread.
unsafe impl Send for Product {}
// SAFETY: as above; shared references only read the description.
unsafe impl Sync for Product {}

impl Product {
    /// `Cᵀ = Bᵀ·Aᵀ`: the same product with the roles of rows and columns swapped (same bits: each
    /// element is still the chain over k of the same products, and `a·b = b·a` exactly).
    fn transposed(self) -> Self {
        Product {
            m: self.n,
            k: self.k,
            n: self.m,
            a: self.b,
            rsa: self.csb,
            csa: self.rsb,
            b: self.a,
            rsb: self.csa,
            csb: self.rsa,
            accumulate: self.accumulate,
            bias: self.bias,
            relu: self.relu,
            // h has C's strides, which swap with C's
            mask: self.mask,
            c: self.c,
            rsc: self.csc,
            csc: self.rsc,
        }
    }

    /// Columns `cols` of the product (the same A, the matching columns of B and C).
    pub(crate) fn columns(self, cols: std::ops::Range<usize>) -> Self {
        Product {
            n: cols.len(),
            // Inside B and C: `cols` lies within 0..n.
            b: self.b.wrapping_offset(cols.start as isize * self.csb),
            c: self.c.wrapping_offset(cols.start as isize * self.csc),
            // (null stays null: an offset null pointer would read as a mask)
            mask: if self.mask.is_null() {
                self.mask
            } else {
                self.mask.wrapping_offset(cols.start as isize * self.csc)
            },
            ..self
        }
    }

    /// The orientation the lanes run over: as given, unless C has fewer rows than a vector and more
    /// columns, and Bᵀ has contiguous columns (so computing `Cᵀ = Bᵀ Aᵀ` fills the lanes and its
    /// copy of A is a plain copy).
    fn oriented(self) -> Self {
        // (a bias runs along the rows of C, so a product with one is never flipped)
        let flip = self.m < 16 && self.n > self.m && self.csb == 1 && self.bias.is_null();
        if flip { self.transposed() } else { self }
    }

    /// Computes the product on the calling thread with [`Isa::selected`], or split over the threads
    /// of the [`Pool`] this thread is inside [`Pool::install`] of (with the pool's path).
    ///
    /// # Safety
    /// The pointers and strides must describe `m×k`, `k×n` and `m×n` matrices inside live
    /// allocations, and C must not overlap A or B.
    pub unsafe fn run_here(self) {
        with_installed(|pool| match pool {
            // SAFETY: forwarded; the selected path is supported (`best`, or checked by `force_isa`).
            None => unsafe { self.run(Isa::selected(), None) },
            // SAFETY: forwarded; the pool's instruction set is supported.
            Some(pool) => unsafe { self.run(pool.isa(), Some(pool)) },
        })
    }

    /// Computes the product with `isa`, on the calling thread or split over `pool`.
    ///
    /// # Safety
    /// As [`Product::run_here`], and `isa` must be [`Isa::supported`].
    pub unsafe fn run(self, isa: Isa, pool: Option<&Pool>) {
        if self.m == 0 || self.n == 0 {
            return;
        }
        debug_assert!(
            self.bias.is_null() || !self.accumulate,
            "a bias replaces β = 1"
        );
        if self.k == 0 {
            // SAFETY: forwarded from the caller's contract.
            unsafe { write_empty_sum(self) };
            return;
        }
        let p = self.oriented();
        let run = |a: *const f32| match pool {
            Some(pool) if pool.threads() > 1 && p.n >= 2 * NR => pool.split(isa, p, a),
            // SAFETY: forwarded; `a` is A packed for `isa` (unused by matrixmultiply's path).
            _ => unsafe { run_part(isa, p, a) },
        };
        if isa.by_matrixmultiply() {
            // (matrixmultiply packs A and B itself)
            return run(std::ptr::null());
        }
        PACKED_A.with(|buffer| {
            let mut buffer = buffer.borrow_mut();
            // SAFETY: forwarded; A is read inside its bounds.
            run(unsafe { pack_a(&mut buffer, p, isa) })
        });
    }
}

/// 64 bytes, aligned: the unit of the packed-A buffer (so that vector loads never split a line).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct Line([f32; 16]);

/// Copies A into panels of `isa.panel()` rows (the tile height): panel q holds rows `q·panel ..`,
/// column by column, `panel` floats per column, rows past m zero. A panel is contiguous, so the
/// tile's A stays in L1 whatever the leading dimension of the original (a power of two would alias
/// it into a few cache sets). Returns the packed A. A copy: the path changes no value.
///
/// # Safety
/// `p.a`, `p.rsa`, `p.csa` must describe an `m×k` matrix inside a live allocation, and `isa` must
/// be [`Isa::supported`].
unsafe fn pack_a(buffer: &mut Vec<Line>, p: Product, isa: Isa) -> *const f32 {
    let panel = isa.panel();
    let panels = p.m.div_ceil(panel);
    let floats = panels * panel * p.k;
    // Every element is written below (the copies, then zeros past m), so the buffer is not cleared;
    // nor is it ever shrunk: growing it again would fill the new part (a `memset` of up to 448 KiB
    // whenever a weight gradient's 128 × 1024 A followed a layer's 128 × 128, 1.5 % of a round).
    let lines = floats.div_ceil(16);
    if buffer.len() < lines {
        buffer.resize(lines, Line([0.0; 16]));
    }
    let out = buffer.as_mut_ptr().cast::<f32>();
    for q in 0..panels {
        let rows = panel.min(p.m - q * panel);
        // SAFETY: the panel lies inside the buffer, the source elements inside A.
        unsafe {
            let dst = out.add(q * panel * p.k);
            if rows < panel {
                for col in 0..p.k {
                    std::ptr::write_bytes(dst.add(col * panel + rows), 0, panel - rows);
                }
            }
            let src = p.a.offset((q * panel) as isize * p.rsa);
            if p.rsa == 1 {
                for col in 0..p.k {
                    std::ptr::copy_nonoverlapping(
                        src.offset(col as isize * p.csa),
                        dst.add(col * panel),
                        rows,
                    );
                }
            } else {
                let rows = Rows {
                    src,
                    rsa: p.rsa,
                    csa: p.csa,
                    rows,
                    k: p.k,
                };
                transpose_rows(isa, rows, dst, panel);
            }
        }
    }
    out
}

/// Rows of A whose row stride is not 1, for [`transpose_rows`]: `rows` rows of `k` elements from
/// `src`, element (i, p) at `src + i·rsa + p·csa`.
#[derive(Debug, Clone, Copy)]
struct Rows {
    src: *const f32,
    rsa: isize,
    csa: isize,
    rows: usize,
    k: usize,
}

/// `dst[p·panel + i] = A[i, p]` for the `rows.rows` rows (the part of a panel that A fills): with
/// AVX2 (on the vector paths, when A's rows are contiguous) by 8 × 8 blocks transposed in
/// registers, the rest element by element.
///
/// # Safety
/// `rows` must lie inside a live allocation, `dst` hold `k·panel` floats, and `isa` be supported.
unsafe fn transpose_rows(isa: Isa, rows: Rows, dst: *mut f32, panel: usize) {
    // the rows and columns of A that whole 8 × 8 blocks covered
    #[cfg(target_arch = "x86_64")]
    let (rows_done, k_done) =
        if matches!(isa, Isa::Avx2 | Isa::Avx512Tiles) && rows.csa == 1 && Isa::Avx2.supported() {
            // SAFETY: forwarded; AVX2 is supported (checked just above).
            unsafe { transpose_blocks_avx2(rows, dst, panel) };
            (rows.rows / 8 * 8, rows.k / 8 * 8)
        } else {
            (0, 0)
        };
    #[cfg(not(target_arch = "x86_64"))]
    let (rows_done, k_done) = {
        let _ = isa; // (no vector path off x86_64)
        (0, 0)
    };
    let element = |row: usize, col: usize| {
        // SAFETY: (row, col) lies inside A and `dst` (the caller's contract).
        unsafe {
            *dst.add(col * panel + row) = *rows
                .src
                .offset(row as isize * rows.rsa + col as isize * rows.csa);
        }
    };
    // row by row, reading each row in order: column by column instead (16 reads `rsa` apart, 4 KiB
    // for a transposed 1024-row A, all in one L1 set) measured slower on the Zen 3 EPYC
    for row in 0..rows.rows {
        // the columns the blocks left in their rows, all columns in the rows below them
        let from = if row < rows_done { k_done } else { 0 };
        for col in from..rows.k {
            element(row, col);
        }
    }
}

/// The 8 × 8 blocks of [`transpose_rows`]: rows `8r ..` and columns `8c ..` for every whole r and c,
/// each loaded as 8 vectors of one row and stored as 8 vectors of one column, transposed by
/// unpacks, shuffles and 128-bit permutes.
///
/// # Safety
/// As [`transpose_rows`], with `rows.csa == 1` and AVX2 supported.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn transpose_blocks_avx2(rows: Rows, dst: *mut f32, panel: usize) {
    for r0 in (0..rows.rows / 8 * 8).step_by(8) {
        for c0 in (0..rows.k / 8 * 8).step_by(8) {
            // SAFETY: rows r0..r0+8, columns c0..c0+8 lie inside A (csa = 1) and, transposed,
            // inside `dst`.
            unsafe {
                let row = |i: usize| {
                    _mm256_loadu_ps(rows.src.offset((r0 + i) as isize * rows.rsa + c0 as isize))
                };
                let columns = transpose_8x8(std::array::from_fn(row));
                for (c, column) in columns.into_iter().enumerate() {
                    _mm256_storeu_ps(dst.add((c0 + c) * panel + r0), column);
                }
            }
        }
    }
}

/// The transpose of an 8 × 8 block held as 8 row vectors: vector c of the result is
/// `(r₀[c], r₁[c], …, r₇[c])`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn transpose_8x8(r: [__m256; 8]) -> [__m256; 8] {
    // pairs of rows interleaved: (r0[0] r1[0] r0[1] r1[1] | r0[4] r1[4] r0[5] r1[5]), …
    let lo = |a: __m256, b: __m256| _mm256_unpacklo_ps(a, b);
    let hi = |a: __m256, b: __m256| _mm256_unpackhi_ps(a, b);
    let (t0, t1, t2, t3) = (
        lo(r[0], r[1]),
        hi(r[0], r[1]),
        lo(r[2], r[3]),
        hi(r[2], r[3]),
    );
    let (t4, t5, t6, t7) = (
        lo(r[4], r[5]),
        hi(r[4], r[5]),
        lo(r[6], r[7]),
        hi(r[6], r[7]),
    );
    // four rows of columns c and c + 4 in each 128-bit half
    let even = |a: __m256, b: __m256| _mm256_shuffle_ps::<0x44>(a, b);
    let odd = |a: __m256, b: __m256| _mm256_shuffle_ps::<0xEE>(a, b);
    let (q0, q1, q2, q3) = (even(t0, t2), odd(t0, t2), even(t1, t3), odd(t1, t3));
    let (q4, q5, q6, q7) = (even(t4, t6), odd(t4, t6), even(t5, t7), odd(t5, t7));
    // rows 0–3 and 4–7 of one column joined
    let low = |a: __m256, b: __m256| _mm256_permute2f128_ps::<0x20>(a, b);
    let high = |a: __m256, b: __m256| _mm256_permute2f128_ps::<0x31>(a, b);
    [
        low(q0, q4),
        low(q1, q5),
        low(q2, q6),
        low(q3, q7),
        high(q0, q4),
        high(q1, q5),
        high(q2, q6),
        high(q3, q7),
    ]
}

thread_local! {
    /// A, packed by [`pack_a`] (at most 128 × 1024 floats in the networks).
    static PACKED_A: RefCell<Vec<Line>> = const { RefCell::new(Vec::new()) };
}

/// k = 0: C ← 0 (β = 0) or C unchanged (β = 1), as matrixmultiply does.
///
/// # Safety
/// As [`Product::run`].
unsafe fn write_empty_sum(p: Product) {
    for j in 0..p.n {
        for i in 0..p.m {
            // SAFETY: (i, j) is inside C, i inside the bias.
            unsafe {
                let at = i as isize * p.rsc + j as isize * p.csc;
                let c = p.c.offset(at);
                let v = if !p.bias.is_null() {
                    *p.bias.add(i)
                } else if p.accumulate {
                    *c
                } else {
                    0.0
                };
                *c = epilogue(v, p.relu, p.mask, at);
            }
        }
    }
}

/// Computes the product (or the columns of it that a thread of the pool takes) on path `isa`.
///
/// # Safety
/// As [`Product::run`], with `a` A packed by [`pack_a`] in panels of `isa.panel()` rows (ignored,
/// and may be null, when [`Isa::by_matrixmultiply`]).
pub(crate) unsafe fn run_part(isa: Isa, p: Product, a: *const f32) {
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        if isa.by_matrixmultiply() {
            run_by_matrixmultiply(p)
        } else if takes_few_rows(isa, &p) {
            let wide = p.n / 8 * 8;
            run_few_rows(p.columns(0..wide), a, isa.panel());
            run_tiles(isa, p.columns(wide..p.n), a)
        } else {
            run_tiles(isa, p, a)
        }
    }
}

/// Rows of C up to which a product whose B has contiguous columns runs with the lanes over C's
/// columns ([`few_rows_avx2`]): the 1-value and 5-logit layers, whose rows would fill 1 or 5 of a
/// tile's 8 or 16 lanes.
const FEW_ROWS: usize = 8;

/// Whether the product's first `n − n mod 8` columns go to [`few_rows_avx2`] (the rest to the
/// tiles): the AVX2 path or the AVX-512 tiles' (on a CPU with AVX2, as every AVX-512 CPU has), at
/// most [`FEW_ROWS`] rows, B's columns contiguous, 8 columns or more. On a Zen 5 EPYC the 1-value
/// layer's forward product took 0.55 of its time in a one-vector AVX-512 tile, the 5-logit
/// layer's 0.95.
fn takes_few_rows(isa: Isa, p: &Product) -> bool {
    matches!(isa, Isa::Avx2 | Isa::Avx512Tiles)
        && Isa::Avx2.supported()
        && p.m <= FEW_ROWS
        && p.rsb == 1
        && p.n >= 8
}

/// [`few_rows_avx2`] for the product's row count (a constant, so the accumulators stay in
/// registers).
///
/// # Safety
/// As [`run_tiles`]; `p.m ≤ FEW_ROWS`, `p.n` a multiple of 8, `p.rsb == 1`, and the CPU must have
/// `avx2` and `fma`.
unsafe fn run_few_rows(p: Product, a: *const f32, lda: usize) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: forwarded from the caller.
    unsafe {
        // G groups of 8 columns at once, G·M accumulators beside the 8 rows of a transposed block
        // and one broadcast (16 ymm registers): G independent chains hide the fma's latency
        macro_rules! groups {
            ($m:literal, $g:literal) => {{
                let wide = p.n / (8 * $g) * (8 * $g);
                few_rows_avx2::<$m, $g>(p.columns(0..wide), a, lda);
                few_rows_avx2::<$m, 1>(p.columns(wide..p.n), a, lda);
            }};
        }
        match p.m {
            1 => groups!(1, 4),
            2 => groups!(2, 3),
            3 => groups!(3, 2),
            4 => few_rows_avx2::<4, 1>(p, a, lda),
            5 => few_rows_avx2::<5, 1>(p, a, lda),
            6 => few_rows_avx2::<6, 1>(p, a, lda),
            7 => few_rows_avx2::<7, 1>(p, a, lda),
            _ => few_rows_avx2::<8, 1>(p, a, lda),
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (p, a, lda);
}

/// The product by matrixmultiply 0.3.11's sgemm, whose AVX-512 kernel defines the bits (module
/// doc), with the epilogue as passes over C:
///
/// ```text
/// C ← b 1ᵀ (bias)   then   C ← A·B + β·C   (β = 1 with a bias or `accumulate`, else 0)
/// then C ← max(C, 0) (relu)   then   C ← C ⊙ [h > 0] (mask)
/// ```
///
/// the same operations, element by element, as the tiles' epilogue. On a CPU without AVX-512
/// matrixmultiply runs another kernel, whose bits differ in a few elements, so [`Isa::Avx512`] is
/// only ever used where `avx512f` is detected (matrixmultiply's own test for its AVX-512 kernel;
/// the workspace builds it with its `avx512` feature on a Rust new enough for it, 1.89).
///
/// # Safety
/// As [`Product::run`]; k ≥ 1.
unsafe fn run_by_matrixmultiply(p: Product) {
    let at = |i: usize, j: usize| i as isize * p.rsc + j as isize * p.csc;
    if !p.bias.is_null() {
        for j in 0..p.n {
            for i in 0..p.m {
                // SAFETY: (i, j) is inside C, i inside the bias.
                unsafe { *p.c.offset(at(i, j)) = *p.bias.add(i) };
            }
        }
    }
    let beta = if p.accumulate || !p.bias.is_null() {
        1.0
    } else {
        0.0
    };
    // SAFETY: the caller's operands; C does not overlap A or B.
    unsafe {
        matrixmultiply::sgemm(
            p.m, p.k, p.n, 1.0, p.a, p.rsa, p.csa, p.b, p.rsb, p.csb, beta, p.c, p.rsc, p.csc,
        )
    };
    if p.relu || !p.mask.is_null() {
        for j in 0..p.n {
            for i in 0..p.m {
                // SAFETY: (i, j) is inside C, and inside h (C's strides) when there is a mask.
                unsafe {
                    let c = p.c.offset(at(i, j));
                    *c = epilogue(*c, p.relu, p.mask, at(i, j));
                }
            }
        }
    }
}

/// The epilogue of one element x of C at offset `at` (C's strides): `max(x, 0)` if `relu`
/// ([`Real::relu`]), then `x ⊙ [h > 0]` with h at `mask + at` if `mask` is not null
/// ([`Real::relu_grad`]).
///
/// # Safety
/// When `mask` is not null, `mask + at` must be inside h.
#[inline(always)]
unsafe fn epilogue(x: f32, relu: bool, mask: *const f32, at: isize) -> f32 {
    let x = if relu { x.relu() } else { x };
    if mask.is_null() {
        x
    } else {
        // SAFETY: the caller's contract.
        f32::relu_grad(x, unsafe { *mask.offset(at) })
    }
}

/// The register tiles of the whole product: k blocks of [`KC`] outermost (the order of the partial
/// sums into C), then blocks of [`COLUMN_BLOCK`] columns (so that the block of B stays in L1 while
/// every row panel passes over it), then row panels, then the block's tiles of `isa.tile_cols(…)`
/// columns. The order of the tiles never changes an element's bits.
/// `a` is A packed by [`pack_a`] in panels of `isa.panel()` rows.
///
/// # Safety
/// As [`Product::run`], with `a` the packed A.
unsafe fn run_tiles(isa: Isa, p: Product, a: *const f32) {
    let (lanes, panel) = (isa.lanes(), isa.panel());
    let mut k0 = 0;
    while k0 < p.k {
        let depth = KC.min(p.k - k0);
        for jb in (0..p.n).step_by(isa.column_block()) {
            let block_end = (jb + isa.column_block()).min(p.n);
            let mut i0 = 0;
            while i0 < p.m {
                let rows = panel.min(p.m - i0);
                let width = isa.tile_cols(rows > lanes);
                let mut j0 = jb;
                while j0 < block_end {
                    let cols = width.min(block_end - j0);
                    let tile = Tile {
                        k: depth,
                        a: a.wrapping_add(i0 * p.k + k0 * panel),
                        lda: panel as isize,
                        rows,
                        b: p.b
                            .wrapping_offset(k0 as isize * p.rsb + j0 as isize * p.csb),
                        rsb: p.rsb,
                        csb: p.csb,
                        start: match (k0 == 0, p.accumulate) {
                            (false, _) | (true, true) => Start::AddC,
                            (true, false) if p.bias.is_null() => Start::Overwrite,
                            (true, false) => Start::AddBias(p.bias.wrapping_add(i0)),
                        },
                        relu: p.relu && k0 + depth == p.k,
                        mask: if k0 + depth == p.k && !p.mask.is_null() {
                            p.mask
                                .wrapping_offset(i0 as isize * p.rsc + j0 as isize * p.csc)
                        } else {
                            std::ptr::null()
                        },
                        c: p.c
                            .wrapping_offset(i0 as isize * p.rsc + j0 as isize * p.csc),
                        rsc: p.rsc,
                        csc: p.csc,
                    };
                    // SAFETY: the tile lies inside the product, whose pointers the caller vouches
                    // for, and `isa` is supported.
                    unsafe { run_tile(isa, &tile, rows > lanes, cols) };
                    j0 += cols;
                }
                i0 += rows;
            }
        }
        k0 += depth;
    }
}

/// Columns of C (and B) per block of [`run_tiles`] on AVX2 and in the scalar path: whole tiles (a
/// multiple of 6 and 12). 24 columns of B at k = 128 are 12 KiB, which stay in L1 beside a 16- or 32-row panel of A;
/// measured on the Zen 3 EPYC, an update round took 26–27 ms with 24 or 36 against 28 ms unblocked.
const COLUMN_BLOCK: usize = 24;

/// What a tile's sum `s` over its k block is added to.
#[derive(Debug, Clone, Copy)]
enum Start {
    /// `C ← s` (β = 0, first block; C is not read).
    Overwrite,
    /// `C ← C + s`.
    AddC,
    /// `C ← b + s`, b the bias of the tile's rows (first block of a product with a bias).
    AddBias(*const f32),
}

/// One register tile: `rows` rows (at most two vectors) × `cols` columns (at most `isa.tile_cols(…)`) of C, over
/// one block of k (at most [`KC`]): `C ← start + s`, s the fma chain over the block, then
/// `C ← max(C, 0)` if `relu`, then `C ← C ⊙ [h > 0]` if `mask` is not null.
#[derive(Debug)]
struct Tile {
    k: usize,
    /// A at the tile's first row and column, in a packed panel (unit row stride, column stride
    /// `lda`, rows past `rows` zero).
    a: *const f32,
    lda: isize,
    rows: usize,
    /// B at the tile's first column.
    b: *const f32,
    rsb: isize,
    csb: isize,
    start: Start,
    relu: bool,
    /// h at the tile's first element, with C's strides (null: no mask, or not the last k block).
    mask: *const f32,
    /// C at the tile's first element.
    c: *mut f32,
    rsc: isize,
    csc: isize,
}

impl Tile {
    /// The epilogue of element (i, j) of the tile after its start is added: the ReLU, then the mask.
    ///
    /// # Safety
    /// (i, j) must lie inside the tile, and so inside h when there is a mask.
    #[inline(always)]
    unsafe fn finish(&self, x: f32, i: usize, j: usize) -> f32 {
        let at = i as isize * self.rsc + j as isize * self.csc;
        // SAFETY: h has C's strides and (i, j) lies inside the tile (the caller's contract).
        unsafe { epilogue(x, self.relu, self.mask, at) }
    }
}

/// Picks the compiled tile for the column count (a constant, so the accumulators stay in registers).
///
/// # Safety
/// As [`run_tiles`]; `two_vectors` must say whether `rows` exceeds one vector.
unsafe fn run_tile(isa: Isa, t: &Tile, two_vectors: bool, cols: usize) {
    macro_rules! dispatch {
        ($f:ident, $mv:literal, [$($c:literal),*], $widest:literal) => {
            match cols {
                $($c => $f::<$mv, $c>(t),)*
                _ => $f::<$mv, $widest>(t),
            }
        };
    }
    // SAFETY: forwarded from the caller (tile inside the product, instruction set supported).
    unsafe {
        match (isa, two_vectors) {
            // (`Isa::Avx512` runs matrixmultiply's kernel, never the tiles: `run_part`)
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512 | Isa::Avx512Tiles, false) => dispatch!(
                tile_avx512,
                1,
                [
                    1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22,
                    23, 24, 25, 26, 27
                ],
                28
            ),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx512 | Isa::Avx512Tiles, true) => dispatch!(
                tile_avx512,
                2,
                [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13],
                14
            ),
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2, false) => {
                dispatch!(tile_avx2, 1, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11], 12)
            }
            #[cfg(target_arch = "x86_64")]
            (Isa::Avx2, true) => dispatch!(tile_avx2, 2, [1, 2, 3, 4, 5], 6),
            #[cfg(not(target_arch = "x86_64"))]
            (Isa::Avx512 | Isa::Avx512Tiles | Isa::Avx2, _) => {
                unreachable!("no such instruction set on this target")
            }
            (Isa::Scalar, _) => tile_scalar(t, cols),
        }
    }
}

/// The scalar path: the defining order, written out (also the reference of the tests).
///
/// # Safety
/// As [`run_tiles`].
unsafe fn tile_scalar(t: &Tile, cols: usize) {
    for j in 0..cols {
        for i in 0..t.rows {
            // SAFETY: (i, j) and every (i, p), (p, j) are inside the tile's product.
            unsafe {
                let c = t.c.offset(i as isize * t.rsc + j as isize * t.csc);
                let mut s = 0.0f32;
                for p in 0..t.k {
                    let a = *t.a.offset(i as isize + p as isize * t.lda);
                    let b = *t.b.offset(p as isize * t.rsb + j as isize * t.csb);
                    s = a.mul_add(b, s);
                }
                let v = match t.start {
                    Start::Overwrite => s,
                    Start::AddC => *c + s,
                    Start::AddBias(b) => *b.add(i) + s,
                };
                *c = t.finish(v, i, j);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// AVX-512 tile ([`Isa::Avx512Tiles`]): `MV` vectors of 16 rows × `C` columns of C, one zmm
/// accumulator per vector and column, `MV·C ≤ 28` of the 32 registers (two vectors × 14 columns,
/// or one × 28), beside A's `MV` vectors and one broadcast of B:
///
/// ```text
/// acc[v][j] ← fma(A[16v .. 16v+16, p], B[p, j], acc[v][j])   for p = 0 .. k, from +0
/// C[16v .., j] ← start + acc[v][j], then the epilogue (Tile)
/// ```
///
/// The tail, rows `rows ..` of the last vector, is masked (`__mmask16`) in every load of C, the
/// bias and h and in every store, so nothing past the tile is read or written; packed A is
/// zero past `rows`. Its bit tests run on every CPU, natively or emulated (docs/testing.md).
///
/// # Safety
/// As [`run_tiles`]; the CPU must have `avx512f`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tile_avx512<const MV: usize, const C: usize>(t: &Tile) {
    let tail = t.rows - 16 * (MV - 1);
    let tail_mask: __mmask16 = if tail >= 16 {
        0xffff
    } else {
        ((1u32 << tail) - 1) as __mmask16
    };
    let mask = |v: usize| if v + 1 == MV { tail_mask } else { 0xffff };
    let mut acc = [[_mm512_setzero_ps(); C]; MV];
    for p in 0..t.k {
        // SAFETY: column p of the tile's rows of A (masked past `rows`) and row p of its columns of B.
        unsafe {
            let ap = t.a.offset(p as isize * t.lda);
            let mut av = [_mm512_setzero_ps(); MV];
            for (v, a) in av.iter_mut().enumerate() {
                *a = _mm512_loadu_ps(ap.add(16 * v));
            }
            let bp = t.b.offset(p as isize * t.rsb);
            for j in 0..C {
                let b = _mm512_set1_ps(*bp.offset(j as isize * t.csb));
                for v in 0..MV {
                    acc[v][j] = _mm512_fmadd_ps(av[v], b, acc[v][j]);
                }
            }
        }
    }
    if t.rsc == 1 {
        let bias: [__m512; MV] = std::array::from_fn(|v| match t.start {
            Start::AddBias(b) => {
                // SAFETY: the bias of the tile's rows, masked past `rows`.
                unsafe { _mm512_maskz_loadu_ps(mask(v), b.add(16 * v)) }
            }
            _ => _mm512_setzero_ps(),
        });
        for j in 0..C {
            for v in 0..MV {
                // SAFETY: rows 16v.. of column j of the tile's C, masked past `rows`.
                unsafe {
                    let c = t.c.offset((16 * v) as isize + j as isize * t.csc);
                    let mut sum = match t.start {
                        Start::Overwrite => acc[v][j],
                        Start::AddC => _mm512_add_ps(_mm512_maskz_loadu_ps(mask(v), c), acc[v][j]),
                        Start::AddBias(_) => _mm512_add_ps(bias[v], acc[v][j]),
                    };
                    if t.relu {
                        // max(x, +0) returns its second operand for NaN and ±0: Real::relu
                        sum = _mm512_max_ps(sum, _mm512_setzero_ps());
                    }
                    if !t.mask.is_null() {
                        // h > 0 (ordered: false for NaN) keeps the sum, else +0: Real::relu_grad
                        let h = _mm512_maskz_loadu_ps(
                            mask(v),
                            t.mask.offset((16 * v) as isize + j as isize * t.csc),
                        );
                        let positive = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(h, _mm512_setzero_ps());
                        sum = _mm512_maskz_mov_ps(positive, sum);
                    }
                    _mm512_mask_storeu_ps(c, mask(v), sum);
                }
            }
        }
    } else {
        // Through memory, so that the accumulators are never indexed at run time (which would
        // keep them on the stack in the loop above).
        let mut sums = [[[0.0f32; 16]; C]; MV];
        for v in 0..MV {
            for j in 0..C {
                // SAFETY: a local array of 16 floats.
                unsafe { _mm512_storeu_ps(sums[v][j].as_mut_ptr(), acc[v][j]) };
            }
        }
        for (v, sums) in sums.iter().enumerate() {
            let n = if v + 1 == MV { tail } else { 16 };
            for (j, sums) in sums.iter().enumerate() {
                for (i, s) in sums.iter().take(n).enumerate() {
                    // SAFETY: element (16v + i, j) of the tile's C.
                    unsafe {
                        let ci =
                            t.c.offset((16 * v + i) as isize * t.rsc + j as isize * t.csc);
                        let x = match t.start {
                            Start::Overwrite => *s,
                            Start::AddC => *ci + *s,
                            Start::AddBias(b) => *b.add(16 * v + i) + *s,
                        };
                        *ci = t.finish(x, 16 * v + i, j);
                    }
                }
            }
        }
    }
}

/// AVX2 + FMA product of `M ≤ 8` rows with the lanes over 8 columns of C, B's columns contiguous,
/// `G` groups of 8 columns at a time (n a multiple of 8G). Per 8 columns j and 8 steps p of k, the
/// 8 × 8 block of B is loaded column by column and transposed in registers ([`transpose_8x8`]), so
/// that vector r holds `b_{p+r, j..j+8}`; then each row i takes `s_i ← fma(a_{i,p+r}, that vector,
/// s_i)` for r ascending. Each element's chain over k is the one of the tiles (module doc): the
/// same bits, with 8 useful lanes instead of M.
/// `a` is A packed in panels (`a_{i,p}` at `a + p·lda + i`).
///
/// # Safety
/// As [`run_few_rows`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn few_rows_avx2<const M: usize, const G: usize>(p: Product, a: *const f32, lda: usize) {
    // SAFETY: element (q, j) of B (rsb = 1), inside the product.
    let b_at = |q: usize, j: usize| unsafe { *p.b.offset(q as isize + j as isize * p.csb) };
    // SAFETY: element (i, q) of the packed A.
    let a_at = |i: usize, q: usize| unsafe { _mm256_set1_ps(*a.add(q * lda + i)) };
    for j0 in (0..p.n).step_by(8 * G) {
        let mut k0 = 0;
        while k0 < p.k {
            let end = k0 + KC.min(p.k - k0);
            let mut acc = [[_mm256_setzero_ps(); M]; G];
            let mut q = k0;
            while q + 8 <= end {
                for (g, acc) in acc.iter_mut().enumerate() {
                    let j = j0 + 8 * g;
                    // SAFETY: rows q..q+8 of columns j..j+8 of B (rsb = 1).
                    let columns = std::array::from_fn(|c| unsafe {
                        _mm256_loadu_ps(p.b.offset(q as isize + (j + c) as isize * p.csb))
                    });
                    for (r, row) in transpose_8x8(columns).into_iter().enumerate() {
                        for (i, s) in acc.iter_mut().enumerate() {
                            *s = _mm256_fmadd_ps(a_at(i, q + r), row, *s);
                        }
                    }
                }
                q += 8;
            }
            for q in q..end {
                for (g, acc) in acc.iter_mut().enumerate() {
                    let j = j0 + 8 * g;
                    let row = _mm256_setr_ps(
                        b_at(q, j),
                        b_at(q, j + 1),
                        b_at(q, j + 2),
                        b_at(q, j + 3),
                        b_at(q, j + 4),
                        b_at(q, j + 5),
                        b_at(q, j + 6),
                        b_at(q, j + 7),
                    );
                    for (i, s) in acc.iter_mut().enumerate() {
                        *s = _mm256_fmadd_ps(a_at(i, q), row, *s);
                    }
                }
            }
            for (g, acc) in acc.into_iter().enumerate() {
                // SAFETY: columns j0+8g.. of C's M rows (and of h) lie inside the product.
                unsafe { store_few_rows(&p, j0 + 8 * g, k0 == 0, end == p.k, acc) };
            }
            k0 = end;
        }
    }
}

/// Adds the sums `acc` (row i: columns j0..j0+8) of one k block into C as the tiles do: the first
/// block as the product's start (C not read, C, or the bias), every later block onto C; after the
/// last block the ReLU and the mask.
///
/// # Safety
/// Columns j0..j0+8 of C's rows (and of h when there is a mask) must lie inside the product.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn store_few_rows<const M: usize>(
    p: &Product,
    j0: usize,
    first: bool,
    last: bool,
    acc: [__m256; M],
) {
    let at = |i: usize, c: usize| i as isize * p.rsc + (j0 + c) as isize * p.csc;
    // SAFETY: element (i, j0 + c) of C or h (the caller's contract).
    let load = |m: *const f32, i: usize| unsafe {
        _mm256_setr_ps(
            *m.offset(at(i, 0)),
            *m.offset(at(i, 1)),
            *m.offset(at(i, 2)),
            *m.offset(at(i, 3)),
            *m.offset(at(i, 4)),
            *m.offset(at(i, 5)),
            *m.offset(at(i, 6)),
            *m.offset(at(i, 7)),
        )
    };
    for (i, s) in acc.into_iter().enumerate() {
        let mut x = if !first || p.accumulate {
            _mm256_add_ps(load(p.c, i), s)
        } else if !p.bias.is_null() {
            // SAFETY: the bias has one value per row of C.
            _mm256_add_ps(_mm256_set1_ps(unsafe { *p.bias.add(i) }), s)
        } else {
            s
        };
        if last && p.relu {
            // max(x, +0) returns its second operand for NaN and ±0: Real::relu
            x = _mm256_max_ps(x, _mm256_setzero_ps());
        }
        if last && !p.mask.is_null() {
            // h > 0 (ordered: false for NaN) keeps the sum's bits, else +0: Real::relu_grad
            let positive = _mm256_cmp_ps::<_CMP_GT_OQ>(load(p.mask, i), _mm256_setzero_ps());
            x = _mm256_and_ps(x, positive);
        }
        let mut lanes = [0.0f32; 8];
        // SAFETY: a local array of 8 floats.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), x) };
        for (c, v) in lanes.into_iter().enumerate() {
            // SAFETY: element (i, j0 + c) of C.
            unsafe { *p.c.offset(at(i, c)) = v };
        }
    }
}

/// AVX2 + FMA tile: `MV` vectors of 8 rows (the last one masked to `rows`) × `C` columns.
///
/// # Safety
/// As [`run_tiles`]; the CPU must have `avx2` and `fma`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile_avx2<const MV: usize, const C: usize>(t: &Tile) {
    let tail = t.rows - 8 * (MV - 1);
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let tail_mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(tail as i32), lane);
    // Whole vectors are loaded and stored plainly: a masked store costs several times a plain one
    // on Zen 3 (measured: the k = 5 product 128×5·5×1024 took 60 µs with masked stores, 20 µs in
    // matrixmultiply); only the last vector of a tile with fewer rows is masked. Same values.
    // SAFETY: `p` points at the 8 floats (`whole`) or at the unmasked lanes of the vector.
    let load = |whole: bool, p: *const f32| unsafe {
        if whole {
            _mm256_loadu_ps(p)
        } else {
            _mm256_maskload_ps(p, tail_mask)
        }
    };
    // SAFETY: as `load`, written.
    let store = |whole: bool, p: *mut f32, x: __m256| unsafe {
        if whole {
            _mm256_storeu_ps(p, x)
        } else {
            _mm256_maskstore_ps(p, tail_mask, x)
        }
    };
    let mut acc = [[_mm256_setzero_ps(); C]; MV];
    for p in 0..t.k {
        // SAFETY: column p of the tile's rows of A (masked past `rows`) and row p of its columns of B.
        unsafe {
            let ap = t.a.offset(p as isize * t.lda);
            let mut av = [_mm256_setzero_ps(); MV];
            for (v, a) in av.iter_mut().enumerate() {
                *a = _mm256_loadu_ps(ap.add(8 * v));
            }
            let bp = t.b.offset(p as isize * t.rsb);
            for j in 0..C {
                let b = _mm256_set1_ps(*bp.offset(j as isize * t.csb));
                for v in 0..MV {
                    acc[v][j] = _mm256_fmadd_ps(av[v], b, acc[v][j]);
                }
            }
        }
    }
    // The epilogue, one pass over the registers per step (start, ReLU, mask, store), each step's
    // branch taken once per tile, not once per vector: `$whole` says whether the last vector of
    // rows is full, a constant in each copy, so that no load or store tests it either.
    macro_rules! epilogue {
        ($whole:expr) => {{
            let whole = |v: usize| v + 1 < MV || $whole;
            let at = |v: usize, j: usize| (8 * v) as isize + j as isize * t.csc;
            // SAFETY: rows 8v.. of column j of the tile's C (and of h, which has C's strides) and
            // of the bias, masked past `rows`.
            unsafe {
                match t.start {
                    Start::Overwrite => {}
                    Start::AddC => {
                        for j in 0..C {
                            for v in 0..MV {
                                let c = load(whole(v), t.c.offset(at(v, j)));
                                acc[v][j] = _mm256_add_ps(c, acc[v][j]);
                            }
                        }
                    }
                    Start::AddBias(b) => {
                        for v in 0..MV {
                            let bias = load(whole(v), b.add(8 * v));
                            for j in 0..C {
                                acc[v][j] = _mm256_add_ps(bias, acc[v][j]);
                            }
                        }
                    }
                }
                if t.relu {
                    for j in 0..C {
                        for v in 0..MV {
                            // max(x, +0) returns its second operand for NaN and ±0: Real::relu
                            acc[v][j] = _mm256_max_ps(acc[v][j], _mm256_setzero_ps());
                        }
                    }
                }
                if !t.mask.is_null() {
                    for j in 0..C {
                        for v in 0..MV {
                            // h > 0 (ordered: false for NaN) keeps the sum's bits, else +0:
                            // Real::relu_grad
                            let h = load(whole(v), t.mask.offset(at(v, j)));
                            let positive = _mm256_cmp_ps::<_CMP_GT_OQ>(h, _mm256_setzero_ps());
                            acc[v][j] = _mm256_and_ps(acc[v][j], positive);
                        }
                    }
                }
                for j in 0..C {
                    for v in 0..MV {
                        store(whole(v), t.c.offset(at(v, j)), acc[v][j]);
                    }
                }
            }
        }};
    }
    if t.rsc == 1 {
        if tail == 8 {
            epilogue!(true)
        } else {
            epilogue!(false)
        }
    } else {
        // Through memory, so that the accumulators are never indexed at run time (which would
        // keep them on the stack in the loop above).
        let mut sums = [[[0.0f32; 8]; C]; MV];
        for v in 0..MV {
            for j in 0..C {
                // SAFETY: a local array of 8 floats.
                unsafe { _mm256_storeu_ps(sums[v][j].as_mut_ptr(), acc[v][j]) };
            }
        }
        for (v, sums) in sums.iter().enumerate() {
            let n = if v + 1 == MV { tail } else { 8 };
            for (j, sums) in sums.iter().enumerate() {
                for (i, s) in sums.iter().take(n).enumerate() {
                    // SAFETY: element (8v + i, j) of the tile's C.
                    unsafe {
                        let ci =
                            t.c.offset((8 * v + i) as isize * t.rsc + j as isize * t.csc);
                        let x = match t.start {
                            Start::Overwrite => *s,
                            Start::AddC => *ci + *s,
                            Start::AddBias(b) => *b.add(8 * v + i) + *s,
                        };
                        *ci = t.finish(x, 8 * v + i, j);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    /// A column-major buffer with `ld ≥ rows` and the strided view of one of its blocks, as the
    /// networks hand them over (row views of the critic input, transposes by stride swap).
    #[derive(Clone)]
    struct Operand {
        data: Vec<f32>,
        offset: usize,
        rs: isize,
        cs: isize,
    }

    impl Operand {
        /// A `rows×cols` operand, read transposed from storage when `transposed`, starting at row
        /// `skip` of a buffer with `extra` more rows than needed (a row view).
        fn new(
            rng: &mut Pcg64Mcg,
            rows: usize,
            cols: usize,
            transposed: bool,
            skip: usize,
        ) -> Self {
            let (sr, sc) = if transposed {
                (cols, rows)
            } else {
                (rows, cols)
            };
            let ld = sr + skip + 3 * usize::from(skip > 0);
            let data = (0..ld * sc).map(|_| sample(rng)).collect();
            let (rs, cs) = if transposed {
                (ld as isize, 1)
            } else {
                (1, ld as isize)
            };
            Self {
                data,
                offset: skip,
                rs,
                cs,
            }
        }

        fn ptr(&self) -> *const f32 {
            self.data[self.offset..].as_ptr()
        }
    }

    /// Mostly N(0,1)-like values, with exact zeros, negative zeros and subnormal-sized ones mixed in.
    fn sample(rng: &mut Pcg64Mcg) -> f32 {
        match rng.random_range(0..20) {
            0 => 0.0,
            1 => -0.0,
            2 => rng.random_range(-1e-30f32..1e-30),
            _ => rng.random_range(-2.0f32..2.0),
        }
    }

    /// `s = fma(a[q · sa], b[q · sb], s)` for q = 0, 1, … len − 1 in order, from s = 0: one
    /// rounding per term. With the CPU's FMA instruction where it has one: the same bits as libm's
    /// `fmaf`, which `mul_add` calls otherwise, without a library call per term.
    ///
    /// # Safety
    /// `a` and `b` hold `len` elements at strides `sa` and `sb`.
    unsafe fn fused_sum(a: *const f32, sa: isize, b: *const f32, sb: isize, len: usize) -> f32 {
        #[inline(always)]
        unsafe fn sum(a: *const f32, sa: isize, b: *const f32, sb: isize, len: usize) -> f32 {
            let mut s = 0.0f32;
            for q in 0..len as isize {
                // SAFETY: the caller's.
                s = unsafe { (*a.offset(q * sa)).mul_add(*b.offset(q * sb), s) };
            }
            s
        }
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "fma")]
        unsafe fn sum_fma(a: *const f32, sa: isize, b: *const f32, sb: isize, len: usize) -> f32 {
            // SAFETY: the caller's.
            unsafe { sum(a, sa, b, sb, len) }
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("fma") {
            // SAFETY: the caller's; the CPU has FMA.
            return unsafe { sum_fma(a, sa, b, sb, len) };
        }
        // SAFETY: the caller's.
        unsafe { sum(a, sa, b, sb, len) }
    }

    #[derive(Debug, Clone, Copy)]
    struct Shape {
        m: usize,
        k: usize,
        n: usize,
        a_transposed: bool,
        b_transposed: bool,
        /// Rows skipped above the B operand's block (a row view into a taller matrix).
        b_skip: usize,
        accumulate: bool,
        /// C stored transposed (row-major).
        c_transposed: bool,
    }

    /// Every product of an update round (actor 18 → 128 → 128 → 5, critic 69 → 128 → 128 → 1,
    /// batch 1024) in the orientation and strides the networks use, plus odd sizes around the tile
    /// and block edges.
    fn shapes() -> Vec<Shape> {
        let s = |m, k, n, a_transposed, b_transposed, b_skip, accumulate| Shape {
            m,
            k,
            n,
            a_transposed,
            b_transposed,
            b_skip,
            accumulate,
            c_transposed: false,
        };
        let mut all = vec![
            // forward W·x + b (β = 1), x a row view of the critic input for the actor
            s(128, 18, 1024, false, false, 23, true),
            s(128, 69, 1024, false, false, 0, true),
            s(128, 128, 1024, false, false, 0, true),
            s(5, 128, 1024, false, false, 0, true),
            s(1, 128, 1024, false, false, 0, true),
            // backward Wᵀ·∂z (β = 0), and the critic's action rows of W₁ᵀ·∂z₁
            s(128, 5, 1024, true, false, 0, false),
            s(128, 1, 1024, true, false, 0, false),
            s(128, 128, 1024, true, false, 0, false),
            s(5, 128, 1024, true, false, 0, false),
            // weight gradients ∂z·inᵀ (k = batch, four blocks of 256)
            s(128, 1024, 18, false, true, 23, false),
            s(128, 1024, 69, false, true, 0, false),
            s(128, 1024, 128, false, true, 0, false),
            s(5, 1024, 128, false, true, 0, false),
            s(1, 1024, 128, false, true, 0, false),
        ];
        for (m, k, n) in [
            (37, 300, 29),
            (17, 513, 3),
            (3, 7, 50),
            (33, 256, 25),
            (16, 257, 13),
            // few rows (the lanes over columns on AVX2): k blocks, k and n tails
            (5, 513, 50),
            (1, 300, 9),
            (2, 40, 52),
            (3, 260, 40),
            (8, 20, 16),
        ] {
            for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
                for accumulate in [false, true] {
                    all.push(s(m, k, n, a_t, b_t, 2, accumulate));
                }
            }
        }
        for shape in all.clone().into_iter().filter(|s| s.m < 64 && s.n < 64) {
            all.push(Shape {
                c_transposed: true,
                ..shape
            });
        }
        all
    }

    struct Case {
        a: Operand,
        b: Operand,
        c0: Vec<f32>,
        shape: Shape,
    }

    impl Case {
        fn new(shape: Shape, seed: u64) -> Self {
            let mut rng = Pcg64Mcg::seed_from_u64(seed);
            let a = Operand::new(&mut rng, shape.m, shape.k, shape.a_transposed, 0);
            let b = Operand::new(&mut rng, shape.k, shape.n, shape.b_transposed, shape.b_skip);
            let c0 = (0..shape.m * shape.n).map(|_| sample(&mut rng)).collect();
            Self { a, b, c0, shape }
        }

        fn product(&self, c: &mut [f32]) -> Product {
            let s = self.shape;
            let (rsc, csc) = if s.c_transposed {
                (s.n as isize, 1)
            } else {
                (1, s.m as isize)
            };
            Product {
                m: s.m,
                k: s.k,
                n: s.n,
                a: self.a.ptr(),
                rsa: self.a.rs,
                csa: self.a.cs,
                b: self.b.ptr(),
                rsb: self.b.rs,
                csb: self.b.cs,
                accumulate: s.accumulate,
                bias: std::ptr::null(),
                relu: false,
                mask: std::ptr::null(),
                c: c.as_mut_ptr(),
                rsc,
                csc,
            }
        }

        /// The defining order of the module doc, element by element, written independently of the
        /// kernel's packing and tiling: per block of [`KC`], `s = fma(a, b, s)` from 0 over ascending
        /// p, then `c = s` (first block, β = 0) or `c = c + s`.
        fn defining_order(&self) -> Vec<u32> {
            let mut c = self.c0.clone();
            let p = self.product(&mut c);
            for i in 0..p.m {
                for j in 0..p.n {
                    // SAFETY: (i, j) lies inside C.
                    let cij = unsafe { &mut *p.c.offset(i as isize * p.rsc + j as isize * p.csc) };
                    let mut k0 = 0;
                    while k0 < p.k {
                        let len = (k0 + KC).min(p.k) - k0;
                        // SAFETY: row i of A and column j of B from p = k0 on hold `len` elements.
                        let sum = unsafe {
                            fused_sum(
                                p.a.offset(i as isize * p.rsa + k0 as isize * p.csa),
                                p.csa,
                                p.b.offset(k0 as isize * p.rsb + j as isize * p.csb),
                                p.rsb,
                                len,
                            )
                        };
                        *cij = if k0 == 0 && !p.accumulate {
                            sum
                        } else {
                            *cij + sum
                        };
                        k0 += KC;
                    }
                    if p.k == 0 && !p.accumulate {
                        *cij = 0.0;
                    }
                }
            }
            c.iter().map(|x| x.to_bits()).collect()
        }

        fn matrixmultiply(&self) -> Vec<u32> {
            let mut c = self.c0.clone();
            let p = self.product(&mut c);
            let beta = if p.accumulate { 1.0 } else { 0.0 };
            // SAFETY: the operands are the case's own buffers, C a separate one.
            unsafe {
                matrixmultiply::sgemm(
                    p.m, p.k, p.n, 1.0, p.a, p.rsa, p.csa, p.b, p.rsb, p.csb, beta, p.c, p.rsc,
                    p.csc,
                )
            };
            c.iter().map(|x| x.to_bits()).collect()
        }

        fn ours(&self, isa: Isa, pool: Option<&Pool>) -> Vec<u32> {
            let mut c = self.c0.clone();
            // SAFETY: as above; `isa` is supported (checked by the callers).
            unsafe { self.product(&mut c).run(isa, pool) };
            c.iter().map(|x| x.to_bits()).collect()
        }
    }

    impl Case {
        /// Runs the case's product with the epilogue `set` puts in, on every path the CPU supports,
        /// alone and over a pool of two, and compares C's bits with `expected`.
        fn assert_epilogue(&self, expected: &[u32], what: &str, set: impl Fn(&mut Product)) {
            for isa in supported_paths() {
                let pool = Pool::new(2, &[], isa);
                for pool in [None, Some(&pool)] {
                    let mut c = self.c0.clone();
                    let mut p = self.product(&mut c);
                    set(&mut p);
                    // SAFETY: the case's buffers (and whatever `set` points at, which the caller
                    // sized); `isa` is supported.
                    unsafe { p.run(isa, pool) };
                    let got: Vec<u32> = c.iter().map(|x| x.to_bits()).collect();
                    assert_eq!(
                        got,
                        expected,
                        "{what}: {isa:?} pool {} at {:?}",
                        pool.is_some(),
                        self.shape
                    );
                }
            }
        }
    }

    /// The paths these tests run: every one the CPU supports or, where the variable
    /// `INTENTIONS_KERNEL_TEST_PATHS` lists names ([`Isa::name`], comma-separated), those of them
    /// (the emulated AVX-512 run below sets `avx512,avx512-tiles`: the others run natively). A name
    /// that is no path's fails the test, rather than letting it check nothing.
    fn supported_paths() -> Vec<Isa> {
        let named = std::env::var("INTENTIONS_KERNEL_TEST_PATHS").ok();
        for name in named.iter().flat_map(|list| list.split(',')) {
            assert!(
                Isa::ALL.iter().any(|isa| isa.name() == name),
                "INTENTIONS_KERNEL_TEST_PATHS names {name:?}, no path of the kernel"
            );
        }
        let wanted = |isa: &Isa| {
            named
                .as_deref()
                .is_none_or(|list| list.split(',').any(|name| name == isa.name()))
        };
        Isa::ALL
            .into_iter()
            .filter(|isa| isa.supported() && wanted(isa))
            .collect()
    }

    /// The slowest of this module's tests in emulation, which the first of the two emulated guests
    /// runs (the second runs all the others), so that the two take about as long.
    const FIRST_GUEST: [&str; 3] = [
        "kernel::tests::the_bias_and_relu_epilogue",
        "kernel::tests::the_avx512_tiles",
        "kernel::tests::every_instruction_set",
    ];

    /// Where the CPU has no AVX-512, the kernel tests of this module run again, for the AVX-512
    /// paths only, on an emulated AVX-512 CPU (Bochs's Skylake-X, `tests/avx512-emulator.sh`), in
    /// two guests at once: so that the paths the machine cannot run are tested all the same. Where
    /// it has AVX-512, the tests above ran them natively and this one does nothing (as in the
    /// guests themselves).
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx512_paths_pass_these_tests_on_an_emulated_avx512_cpu_where_this_one_has_none() {
        if Isa::Avx512.supported() {
            eprintln!("AVX-512 on this CPU: its paths ran natively");
            return;
        }
        let first = emulated_guest(FIRST_GUEST.map(String::from).to_vec());
        let skip_first = FIRST_GUEST
            .iter()
            .flat_map(|name| ["--skip".to_string(), name.to_string()]);
        let second = emulated_guest(
            std::iter::once("kernel::tests::".to_string())
                .chain(skip_first)
                .collect(),
        );
        // both to their end before any assertion, so that no guest outlives the test
        let ends = [first, second].map(|guest| guest.wait_with_output().expect("the script ends"));
        for end in ends {
            let console = String::from_utf8_lossy(&end.stdout);
            assert!(
                end.status.success(),
                "{} failed:\n{console}\n{}",
                emulator_script().display(),
                String::from_utf8_lossy(&end.stderr)
            );
            eprintln!("{console}");
            // the guest's own harness ran some of the module's tests and passed them all
            assert!(
                console.contains("test result: ok.") && !console.contains(" 0 passed;"),
                "{console}"
            );
        }
    }

    #[cfg(target_arch = "x86_64")]
    fn emulator_script() -> std::path::PathBuf {
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/avx512-emulator.sh")
    }

    /// This test binary, started on an emulated AVX-512 CPU with the tests `filters` select.
    #[cfg(target_arch = "x86_64")]
    fn emulated_guest(filters: Vec<String>) -> std::process::Child {
        use std::process::{Command, Stdio};
        let exe = std::env::current_exe().expect("the test binary's path");
        // target/<profile>/deps/nn-… → target/<profile>/avx512-emulator
        let work = exe
            .parent()
            .and_then(std::path::Path::parent)
            .expect("the test binary lies in target/<profile>/deps")
            .join("avx512-emulator");
        Command::new("bash")
            .arg(emulator_script())
            .arg(&work)
            .arg("INTENTIONS_KERNEL_TEST_PATHS=avx512,avx512-tiles")
            .arg(&exe)
            .args(["--test-threads", "1"])
            .args(filters)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("bash runs")
    }

    /// Whether matrixmultiply 0.3.11 runs its AVX-512 kernel here: the one whose bits the module
    /// reproduces. On a CPU without AVX-512 it runs its AVX2/FMA kernel, whose bits differ in a few
    /// elements (seen on an AMD EPYC of the Zen 3 family: 1 element of 131 072 at k = 5), so there
    /// the kernel is compared with the defining order only.
    fn matrixmultiply_runs_avx512() -> bool {
        Isa::Avx512.supported()
    }

    #[test]
    fn every_instruction_set_gives_the_defining_orders_bits_at_every_shape_of_the_round() {
        let paths = supported_paths();
        eprintln!("paths tested on this CPU: {paths:?}");
        for (i, shape) in shapes().into_iter().enumerate() {
            let case = Case::new(shape, i as u64);
            let expected = case.defining_order();
            for &isa in &paths {
                let got = case.ours(isa, None);
                let differ = got.iter().zip(&expected).filter(|(g, e)| g != e).count();
                assert_eq!(differ, 0, "{isa:?} at {shape:?}: {differ} elements differ");
            }
        }
    }

    #[test]
    fn the_defining_order_is_matrixmultiplys_avx512_kernel() {
        if !matrixmultiply_runs_avx512() {
            eprintln!(
                "no AVX-512 on this CPU: matrixmultiply runs another kernel; nothing to compare"
            );
            return;
        }
        for (i, shape) in shapes().into_iter().enumerate() {
            let case = Case::new(shape, i as u64);
            assert_eq!(case.defining_order(), case.matrixmultiply(), "{shape:?}");
        }
    }

    #[test]
    fn two_threads_give_the_bits_of_one_on_every_instruction_set() {
        for isa in supported_paths() {
            let pool = Pool::new(2, &[], isa);
            for (i, shape) in shapes().into_iter().enumerate() {
                let case = Case::new(shape, 1000 + i as u64);
                assert_eq!(
                    case.ours(isa, Some(&pool)),
                    case.ours(isa, None),
                    "{isa:?} at {shape:?}"
                );
            }
        }
    }

    /// The packed copy of a transposed A (row stride not 1) on every path (the vector paths' 8 × 8
    /// register transposes and their element-by-element tails, the scalar path's copy) holds A's
    /// floats column by column and writes nothing past its rows, for every row count of a panel and
    /// every k around whole blocks of 8, with row strides past k.
    #[test]
    fn transposing_a_into_a_panel_copies_the_same_floats_on_every_path() {
        let mut rng = Pcg64Mcg::seed_from_u64(44);
        let panel = 16;
        for rows in 1..=panel {
            for k in [1, 7, 8, 9, 15, 16, 17, 64, 69, 131] {
                let rsa = (k + rows % 3) as isize;
                let src: Vec<f32> = (0..rows * rsa as usize).map(|_| sample(&mut rng)).collect();
                let a = Rows {
                    src: src.as_ptr(),
                    rsa,
                    csa: 1,
                    rows,
                    k,
                };
                let copy = |isa: Isa| {
                    let mut dst = vec![f32::NAN; k * panel];
                    // SAFETY: `a` lies inside `src`, `dst` holds k · panel floats, `isa` is supported.
                    unsafe { transpose_rows(isa, a, dst.as_mut_ptr(), panel) };
                    dst.iter().map(|x| x.to_bits()).collect::<Vec<u32>>()
                };
                let expected: Vec<u32> = (0..k * panel)
                    .map(|at| {
                        let (col, row) = (at / panel, at % panel);
                        if row < rows {
                            src[row * rsa as usize + col].to_bits()
                        } else {
                            f32::NAN.to_bits()
                        }
                    })
                    .collect();
                for isa in supported_paths() {
                    assert_eq!(copy(isa), expected, "{isa:?}, {rows} rows, k = {k}");
                }
            }
        }
    }

    #[test]
    fn dispatch_picks_the_widest_path_the_cpu_has() {
        #[cfg(target_arch = "x86_64")]
        let widest = if std::is_x86_feature_detected!("avx512f") {
            Isa::Avx512Tiles
        } else if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            Isa::Avx2
        } else {
            Isa::Scalar
        };
        #[cfg(not(target_arch = "x86_64"))]
        let widest = Isa::Scalar;
        eprintln!("widest path on this CPU: {widest:?}");
        assert_eq!(Isa::best(), widest);
        // nothing in the tests forces a path
        assert_eq!(Isa::selected(), widest);
        assert!(
            Isa::ALL
                .iter()
                .all(|isa| isa.supported() == (isa.lanes() <= widest.lanes()))
        );
    }

    /// Shapes that reach every compiled tile width of every path (1 to 28 columns) and every row
    /// tail of one and two vectors (m around 8, 16 and 32), in both orientations of C.
    fn tile_edge_shapes() -> Vec<Shape> {
        let mut all = Vec::new();
        for (i, m) in [1, 5, 8, 9, 15, 16, 17, 24, 31, 32, 33, 47]
            .into_iter()
            .enumerate()
        {
            for n in 1..=30 {
                all.push(Shape {
                    m,
                    k: 3 + (n + i) % 9,
                    n,
                    a_transposed: n % 2 == 0,
                    b_transposed: n % 3 == 0,
                    b_skip: n % 2,
                    accumulate: n % 4 < 2,
                    c_transposed: n % 5 == 0,
                });
            }
        }
        all
    }

    /// Checks `isa` against the defining order at `shapes` (plain products) and at their β = 0
    /// versions with a bias, a ReLU and a mask in the epilogue.
    fn assert_defining_bits(isa: Isa, shapes: &[Shape], seed: u64) {
        for (i, &shape) in shapes.iter().enumerate() {
            let case = Case::new(shape, seed + i as u64);
            assert_eq!(
                case.ours(isa, None),
                case.defining_order(),
                "{isa:?} at {shape:?}"
            );
            let case = Case::new(
                Shape {
                    accumulate: false,
                    ..shape
                },
                seed + i as u64,
            );
            let mut rng = Pcg64Mcg::seed_from_u64(seed + 7 + i as u64);
            let h: Vec<f32> = (0..shape.m * shape.n).map(|_| sample(&mut rng)).collect();
            let expected: Vec<u32> = case
                .defining_order()
                .into_iter()
                .zip(&h)
                .map(|(b, &h)| {
                    let x = crate::Real::relu(f32::from_bits(b));
                    crate::Real::relu_grad(x, h).to_bits()
                })
                .collect();
            let mut c = case.c0.clone();
            let mut p = case.product(&mut c);
            p.relu = true;
            p.mask = h.as_ptr();
            // SAFETY: the case's buffers and h, of C's size; `isa` is supported (the callers').
            unsafe { p.run(isa, None) };
            let got: Vec<u32> = c.iter().map(|x| x.to_bits()).collect();
            assert_eq!(got, expected, "{isa:?}, relu and mask, at {shape:?}");
        }
    }

    #[test]
    fn every_tile_width_and_row_tail_gives_the_defining_orders_bits_on_every_path() {
        for isa in supported_paths() {
            assert_defining_bits(isa, &tile_edge_shapes(), 3000);
        }
    }

    #[test]
    fn the_avx512_tiles_give_the_defining_orders_bits_wherever_the_cpu_has_avx512() {
        if !Isa::Avx512Tiles.supported() {
            eprintln!("skipped: no AVX-512 on this CPU, the AVX-512 tiles cannot run here");
            return;
        }
        assert_defining_bits(Isa::Avx512Tiles, &shapes(), 4000);
        assert_defining_bits(Isa::Avx512Tiles, &tile_edge_shapes(), 5000);
        let pool = Pool::new(2, &[], Isa::Avx512Tiles);
        for (i, shape) in shapes().into_iter().enumerate() {
            let case = Case::new(shape, 6000 + i as u64);
            let one = case.ours(Isa::Avx512Tiles, None);
            assert_eq!(one, case.defining_order(), "{shape:?}");
            assert_eq!(case.ours(Isa::Avx512Tiles, Some(&pool)), one, "{shape:?}");
        }
    }

    #[test]
    fn matrixmultiplys_path_is_its_product_then_the_epilogue_on_one_thread_or_two() {
        // Runs on every CPU: matrixmultiply's own kernel here (AVX-512 or not) against itself with
        // the bias filled in first and the ReLU and mask applied after, as separate passes.
        let pool = Pool::new(2, &[], Isa::best());
        for (case, mut rng) in overwrite_cases(800, 1800) {
            let shape = case.shape;
            let bias: Vec<f32> = (0..shape.m).map(|_| sample(&mut rng)).collect();
            let h: Vec<f32> = (0..shape.m * shape.n).map(|_| sample(&mut rng)).collect();
            let row = |e: usize| {
                if shape.c_transposed {
                    e / shape.n
                } else {
                    e % shape.m
                }
            };
            let filled = Case {
                c0: (0..shape.m * shape.n).map(|e| bias[row(e)]).collect(),
                shape: Shape {
                    accumulate: true,
                    ..shape
                },
                a: case.a.clone(),
                b: case.b.clone(),
            };
            let expected: Vec<u32> = filled
                .matrixmultiply()
                .into_iter()
                .zip(&h)
                .map(|(b, &h)| {
                    let x = crate::Real::relu(f32::from_bits(b));
                    crate::Real::relu_grad(x, h).to_bits()
                })
                .collect();
            let bits = |c: &[f32]| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for two_threads in [false, true] {
                let mut c = case.c0.clone();
                let mut p = case.product(&mut c);
                p.bias = bias.as_ptr();
                p.relu = true;
                p.mask = h.as_ptr();
                let p = p.oriented();
                if two_threads && p.n >= 2 * NR {
                    // matrixmultiply's path runs on any CPU, whatever the pool was built for
                    pool.split(Isa::Avx512, p, std::ptr::null());
                } else {
                    // SAFETY: the case's buffers, h of C's size, the bias of its rows.
                    unsafe { run_by_matrixmultiply(p) };
                }
                assert_eq!(bits(&c), expected, "two threads {two_threads} at {shape:?}");
            }
        }
    }

    /// Every shape of [`shapes`] with β = 0 (the epilogues' products: a bias replaces β = 1), each a
    /// case seeded `case_seed + i` beside a generator seeded `rng_seed + i` for the epilogue's operand.
    fn overwrite_cases(case_seed: u64, rng_seed: u64) -> impl Iterator<Item = (Case, Pcg64Mcg)> {
        shapes().into_iter().enumerate().map(move |(i, shape)| {
            let shape = Shape {
                accumulate: false,
                ..shape
            };
            (
                Case::new(shape, case_seed + i as u64),
                Pcg64Mcg::seed_from_u64(rng_seed + i as u64),
            )
        })
    }

    #[test]
    fn the_bias_and_relu_epilogue_equals_a_bias_filled_c_then_the_product_then_relu() {
        // every β = 0 shape (the epilogue replaces β = 1 with C filled by the bias), k > 256 and tails
        for (case, mut rng) in overwrite_cases(500, 900) {
            let shape = case.shape;
            let bias: Vec<f32> = (0..shape.m).map(|_| sample(&mut rng)).collect();
            for relu in [false, true] {
                // the old way: C ← b 1ᵀ, C ← C + A·B (defining order), then relu
                let filled = Case {
                    c0: (0..shape.m * shape.n)
                        .map(|e| {
                            // the row of storage element e
                            bias[if shape.c_transposed {
                                e / shape.n
                            } else {
                                e % shape.m
                            }]
                        })
                        .collect(),
                    shape: Shape {
                        accumulate: true,
                        ..shape
                    },
                    a: case.a.clone(),
                    b: case.b.clone(),
                };
                let expected: Vec<u32> = filled
                    .defining_order()
                    .into_iter()
                    .map(|b| {
                        let x = f32::from_bits(b);
                        if relu {
                            crate::Real::relu(x).to_bits()
                        } else {
                            b
                        }
                    })
                    .collect();
                case.assert_epilogue(&expected, &format!("bias, relu {relu}"), |p| {
                    p.bias = bias.as_ptr();
                    p.relu = relu;
                });
            }
        }
    }

    #[test]
    fn the_mask_epilogue_equals_the_product_then_relu_grad() {
        // every β = 0 shape (k > 256, tails, C stored transposed: h has C's strides), with h holding
        // positives, negatives, ±0 and NaN, alone and after the ReLU
        for (case, mut rng) in overwrite_cases(700, 1700) {
            let h: Vec<f32> = (0..case.shape.m * case.shape.n)
                .map(|_| match rng.random_range(0..10) {
                    0 => f32::NAN,
                    _ => sample(&mut rng),
                })
                .collect();
            for relu in [false, true] {
                let expected: Vec<u32> = case
                    .defining_order()
                    .into_iter()
                    .zip(&h)
                    .map(|(b, &h)| {
                        let x = f32::from_bits(b);
                        let x = if relu { crate::Real::relu(x) } else { x };
                        crate::Real::relu_grad(x, h).to_bits()
                    })
                    .collect();
                // h has C's size and strides
                case.assert_epilogue(&expected, &format!("mask, relu {relu}"), |p| {
                    p.relu = relu;
                    p.mask = h.as_ptr();
                });
            }
        }
    }

    #[test]
    fn a_zero_sum_of_negative_zeros_keeps_its_sign_as_in_matrixmultiplys_avx512_kernel() {
        // Every product −1e−30 · 1e−30 rounds to −0, so each chain is −0 and −0 + (−0) = −0 in C.
        let shape = Shape {
            m: 21,
            k: 300,
            n: 19,
            a_transposed: false,
            b_transposed: false,
            b_skip: 0,
            accumulate: true,
            c_transposed: false,
        };
        let mut case = Case::new(shape, 7);
        case.a.data.fill(-1e-30);
        case.b.data.fill(1e-30);
        case.c0.fill(-0.0);
        let expected = case.defining_order();
        assert!(expected.iter().all(|&x| x == (-0.0f32).to_bits()));
        if matrixmultiply_runs_avx512() {
            assert_eq!(case.matrixmultiply(), expected);
        }
        for isa in supported_paths() {
            assert_eq!(case.ours(isa, None), expected, "{isa:?}");
        }
    }
}
