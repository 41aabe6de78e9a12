//! `C ← α·A·B + β·C` on nalgebra matrices of any strides, always through matrixmultiply's kernels.
//!
//! nalgebra's own `gemm` reaches matrixmultiply (the crate it uses for large products) only when every
//! dimension exceeds 5, and otherwise falls back to one matrix–vector product per column, which is slow
//! for the 5-logit and 1-value output layers at batch 1024. This wrapper checks the shapes once and
//! calls the same kernels for every shape. Transposes are free (a stride swap, [`Op::T`]).
#![allow(unsafe_code)]

use nalgebra::{Dyn, Matrix, RawStorage, RawStorageMut};

use super::kernel::Product;

/// The float types the networks run in: `f32` for training, `f64` for gradient checks.
pub trait Real: nalgebra::RealField + Copy + Default + Send + Sync + 'static {
    /// `x` rounded to this type.
    fn of(x: f64) -> Self;
    /// The value as `f64` (exact for both types).
    fn as_f64(self) -> f64;
    /// `max(x, 0)`, branch-free (ReLU signs are random, so a branch mispredicts half the time).
    fn relu(self) -> Self;
    /// `g` where `h > 0`, else 0, branch-free: the ReLU's backward, read off its output `h`.
    fn relu_grad(g: Self, h: Self) -> Self;
    /// # Safety
    /// The pointers and strides must describe `m×k`, `k×n` and `m×n` matrices inside live allocations,
    /// and `c` must not alias `a` or `b`.
    #[allow(clippy::too_many_arguments)]
    unsafe fn raw_gemm(
        m: usize,
        k: usize,
        n: usize,
        alpha: Self,
        a: *const Self,
        rsa: isize,
        csa: isize,
        b: *const Self,
        rsb: isize,
        csb: isize,
        beta: Self,
        c: *mut Self,
        rsc: isize,
        csc: isize,
    );

    /// `C ← A·B + b 1ᵀ`, then `C ← max(C, 0)` if `relu`: each element `b_i + s` with one rounding, as
    /// C filled with b and then [`Real::raw_gemm`] with β = 1.
    ///
    /// # Safety
    /// As [`Real::raw_gemm`], and `bias` must point at `m` values.
    unsafe fn raw_affine(product: RawProduct<Self>, bias: *const Self, relu: bool);

    /// `C ← (A·B) ⊙ [h > 0]` (β = 0): each element `Real::relu_grad(s, h)` of its sum s, exactly as
    /// [`Real::raw_gemm`] with β = 0 and then the mask, h an `m×n` matrix with C's strides.
    ///
    /// # Safety
    /// As [`Real::raw_gemm`], and `mask` must describe an `m×n` matrix with C's strides inside a live
    /// allocation.
    unsafe fn raw_masked(product: RawProduct<Self>, mask: *const Self);
}

/// The operands of one `m×k · k×n → m×n` product on raw strided matrices (see [`Real::raw_gemm`]).
#[derive(Debug, Clone, Copy)]
pub struct RawProduct<T> {
    /// Rows of A and C.
    pub m: usize,
    /// Columns of A, rows of B.
    pub k: usize,
    /// Columns of B and C.
    pub n: usize,
    /// A and its (row, column) strides.
    pub a: (*const T, isize, isize),
    /// B and its strides.
    pub b: (*const T, isize, isize),
    /// C and its strides.
    pub c: (*mut T, isize, isize),
}

/// `C ← A·B + β·C` (α = 1) on raw operands.
///
/// # Safety
/// As [`Real::raw_gemm`].
unsafe fn raw_product<T: Real>(p: RawProduct<T>, beta: T) {
    let ((a, rsa, csa), (b, rsb, csb), (c, rsc, csc)) = (p.a, p.b, p.c);
    // SAFETY: forwarded from the caller's contract.
    unsafe {
        T::raw_gemm(
            p.m,
            p.k,
            p.n,
            T::one(),
            a,
            rsa,
            csa,
            b,
            rsb,
            csb,
            beta,
            c,
            rsc,
            csc,
        )
    }
}

/// [`Real::raw_affine`] by filling C with the bias, a β = 1 product and a ReLU pass.
///
/// # Safety
/// As [`Real::raw_affine`].
unsafe fn affine_in_steps<T: Real>(p: RawProduct<T>, bias: *const T, relu: bool) {
    let (c, rsc, csc) = p.c;
    let at = |i: usize, j: usize| c.wrapping_offset(i as isize * rsc + j as isize * csc);
    for j in 0..p.n {
        for i in 0..p.m {
            // SAFETY: (i, j) is inside C and i inside the bias (the caller's contract).
            unsafe { *at(i, j) = *bias.add(i) };
        }
    }
    // SAFETY: forwarded from the caller's contract.
    unsafe { raw_product(p, T::one()) };
    if relu {
        for j in 0..p.n {
            for i in 0..p.m {
                // SAFETY: (i, j) is inside C.
                unsafe { *at(i, j) = (*at(i, j)).relu() };
            }
        }
    }
}

/// [`Real::raw_masked`] by a β = 0 product and a pass over C.
///
/// # Safety
/// As [`Real::raw_masked`].
unsafe fn masked_in_steps<T: Real>(p: RawProduct<T>, mask: *const T) {
    // SAFETY: forwarded from the caller's contract.
    unsafe { raw_product(p, T::zero()) };
    let (c, rsc, csc) = p.c;
    for j in 0..p.n {
        for i in 0..p.m {
            let at = i as isize * rsc + j as isize * csc;
            // SAFETY: (i, j) is inside C, and inside h, which has C's strides.
            unsafe { *c.offset(at) = T::relu_grad(*c.offset(at), *mask.offset(at)) };
        }
    }
}

/// `C ← A·B` (β = 0, α = 1) with the kernel's epilogue: the bias (null: none), the ReLU, the mask
/// (null: none), applied as each tile is stored (the same operations as [`affine_in_steps`] and
/// [`masked_in_steps`], without the passes over C).
///
/// # Safety
/// As [`Real::raw_affine`] for a non-null bias, [`Real::raw_masked`] for a non-null mask.
unsafe fn sgemm_epilogue(p: RawProduct<f32>, bias: *const f32, relu: bool, mask: *const f32) {
    let ((a, rsa, csa), (b, rsb, csb), (c, rsc, csc)) = (p.a, p.b, p.c);
    let product = Product {
        m: p.m,
        k: p.k,
        n: p.n,
        a,
        rsa,
        csa,
        b,
        rsb,
        csb,
        accumulate: false,
        bias,
        relu,
        mask,
        c,
        rsc,
        csc,
    };
    // SAFETY: forwarded from the caller's contract.
    unsafe { product.run_here() }
}

/// [`Real::raw_masked`] in f32: the kernel's epilogue applies the mask as it stores each tile.
///
/// # Safety
/// As [`Real::raw_masked`].
unsafe fn sgemm_masked(p: RawProduct<f32>, mask: *const f32) {
    // SAFETY: forwarded from the caller's contract.
    unsafe { sgemm_epilogue(p, std::ptr::null(), false, mask) }
}

/// [`Real::raw_affine`] in f32: the kernel's epilogue adds the bias and applies the ReLU as it stores
/// each tile (the same operations as [`affine_in_steps`], without the passes over C).
///
/// # Safety
/// As [`Real::raw_affine`].
unsafe fn sgemm_affine(p: RawProduct<f32>, bias: *const f32, relu: bool) {
    // SAFETY: forwarded from the caller's contract.
    unsafe { sgemm_epilogue(p, bias, relu, std::ptr::null()) }
}

macro_rules! impl_real {
    ($t:ty, $kernel:path, $affine:path, $masked:path) => {
        impl Real for $t {
            #[inline]
            fn of(x: f64) -> Self {
                x as $t
            }
            #[inline]
            fn as_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn relu(self) -> Self {
                if self > 0.0 { self } else { 0.0 }
            }
            #[inline(always)]
            fn relu_grad(g: Self, h: Self) -> Self {
                if h > 0.0 { g } else { 0.0 }
            }
            #[inline]
            unsafe fn raw_gemm(
                m: usize,
                k: usize,
                n: usize,
                alpha: Self,
                a: *const Self,
                rsa: isize,
                csa: isize,
                b: *const Self,
                rsb: isize,
                csb: isize,
                beta: Self,
                c: *mut Self,
                rsc: isize,
                csc: isize,
            ) {
                // SAFETY: forwarded from the caller's contract.
                unsafe { $kernel(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc) }
            }
            #[inline]
            unsafe fn raw_affine(product: RawProduct<Self>, bias: *const Self, relu: bool) {
                // SAFETY: forwarded from the caller's contract.
                unsafe { $affine(product, bias, relu) }
            }
            #[inline]
            unsafe fn raw_masked(product: RawProduct<Self>, mask: *const Self) {
                // SAFETY: forwarded from the caller's contract.
                unsafe { $masked(product, mask) }
            }
        }
    };
}

impl_real!(f32, sgemm, sgemm_affine, sgemm_masked);
impl_real!(
    f64,
    matrixmultiply::dgemm,
    affine_in_steps::<f64>,
    masked_in_steps::<f64>
);

/// `C ← α·A·B + β·C` in f32: [`kernel`](super::kernel) for α = 1, β ∈ {0, 1} (every product of the
/// networks), matrixmultiply otherwise. The kernel gives matrixmultiply's AVX-512 bits on every CPU;
/// matrixmultiply itself gives those bits only where it runs its AVX-512 kernel (its AVX2 kernel
/// differs in a few elements), so no product of the networks may take the second branch.
///
/// # Safety
/// As [`Real::raw_gemm`].
#[allow(clippy::too_many_arguments)]
unsafe fn sgemm(
    m: usize,
    k: usize,
    n: usize,
    alpha: f32,
    a: *const f32,
    rsa: isize,
    csa: isize,
    b: *const f32,
    rsb: isize,
    csb: isize,
    beta: f32,
    c: *mut f32,
    rsc: isize,
    csc: isize,
) {
    if alpha == 1.0 && (beta == 0.0 || beta == 1.0) {
        let product = Product {
            m,
            k,
            n,
            a,
            rsa,
            csa,
            b,
            rsb,
            csb,
            accumulate: beta == 1.0,
            bias: std::ptr::null(),
            relu: false,
            mask: std::ptr::null(),
            c,
            rsc,
            csc,
        };
        // SAFETY: forwarded from the caller's contract.
        unsafe { product.run_here() }
    } else {
        // SAFETY: forwarded from the caller's contract.
        unsafe {
            matrixmultiply::sgemm(m, k, n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc)
        }
    }
}

/// Whether [`gemm`] uses an operand as stored or transposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// As stored.
    N,
    /// Transposed (a stride swap, no copy).
    T,
}

impl Op {
    /// A (rows, columns) pair of the stored matrix (its shape, or its strides) as the operand sees it.
    fn shape_of(self, pair: (usize, usize)) -> (usize, usize) {
        match self {
            Op::N => pair,
            Op::T => (pair.1, pair.0),
        }
    }
}

/// `c ← alpha · op(a) · op(b) + beta · c`. Panics when the shapes do not chain (a bug, not an input error).
pub fn gemm<T, SA, SB, SC>(
    alpha: T,
    a: &Matrix<T, Dyn, Dyn, SA>,
    op_a: Op,
    b: &Matrix<T, Dyn, Dyn, SB>,
    op_b: Op,
    beta: T,
    c: &mut Matrix<T, Dyn, Dyn, SC>,
) where
    T: Real,
    SA: RawStorage<T, Dyn, Dyn>,
    SB: RawStorage<T, Dyn, Dyn>,
    SC: RawStorageMut<T, Dyn, Dyn>,
{
    let Some(p) = operands(a, op_a, b, op_b, c) else {
        return;
    };
    let ((a, rsa, csa), (b, rsb, csb), (c, rsc, csc)) = (p.a, p.b, p.c);
    // SAFETY: `operands` checked the shapes, the strides are those of nalgebra's own storage; `c` is
    // borrowed mutably, so it cannot alias `a` or `b`.
    unsafe {
        T::raw_gemm(
            p.m, p.k, p.n, alpha, a, rsa, csa, b, rsb, csb, beta, c, rsc, csc,
        )
    }
}

/// `c ← (op(a) · op(b)) ⊙ [h > 0]`: the product of a ReLU layer's backward pass with the ReLU's
/// derivative read off its output h (the layer's activation, `c`'s shape, stored column-major like
/// `c`). Each element is [`Real::relu_grad`] of the β = 0 product's element, exactly as [`gemm`] and
/// then a pass over `c`. Panics when the shapes do not chain (a bug, not an input error).
pub fn gemm_relu_grad<T, SA, SB>(
    a: &Matrix<T, Dyn, Dyn, SA>,
    op_a: Op,
    b: &Matrix<T, Dyn, Dyn, SB>,
    op_b: Op,
    h: &[T],
    c: &mut [T],
) where
    T: Real,
    SA: RawStorage<T, Dyn, Dyn>,
    SB: RawStorage<T, Dyn, Dyn>,
{
    let ((m, _), (_, n)) = (op_a.shape_of(a.shape()), op_b.shape_of(b.shape()));
    assert_eq!(
        c.len(),
        m * n,
        "gemm_relu_grad: output of {} for {m}×{n}",
        c.len()
    );
    assert_eq!(
        h.len(),
        c.len(),
        "gemm_relu_grad: activation and gradient shapes"
    );
    let mut c = nalgebra::DMatrixViewMut::from_slice(c, m, n);
    let Some(p) = operands(a, op_a, b, op_b, &mut c) else {
        return;
    };
    // SAFETY: `operands` checked the shapes; h has c's length and, like c, unit row stride and
    // column stride m; `c` is borrowed mutably, so it cannot alias `a`, `b` or `h`.
    unsafe { T::raw_masked(p, h.as_ptr()) }
}

/// The raw operands of `op(a) · op(b) → c`, checked to chain; `None` when C is empty.
fn operands<T, SA, SB, SC>(
    a: &Matrix<T, Dyn, Dyn, SA>,
    op_a: Op,
    b: &Matrix<T, Dyn, Dyn, SB>,
    op_b: Op,
    c: &mut Matrix<T, Dyn, Dyn, SC>,
) -> Option<RawProduct<T>>
where
    T: Real,
    SA: RawStorage<T, Dyn, Dyn>,
    SB: RawStorage<T, Dyn, Dyn>,
    SC: RawStorageMut<T, Dyn, Dyn>,
{
    let strides = |s: (usize, usize), op: Op| {
        let (r, c) = op.shape_of(s);
        (r as isize, c as isize)
    };
    let ((m, k), (rsa, csa)) = (op_a.shape_of(a.shape()), strides(a.strides(), op_a));
    let ((k2, n), (rsb, csb)) = (op_b.shape_of(b.shape()), strides(b.strides(), op_b));
    assert_eq!(k, k2, "gemm: inner dimensions differ ({m}×{k} · {k2}×{n})");
    assert_eq!(
        c.shape(),
        (m, n),
        "gemm: output is {:?}, product is {m}×{n}",
        c.shape()
    );
    if m == 0 || n == 0 {
        return None;
    }
    let (rsc, csc) = c.strides();
    Some(RawProduct {
        m,
        k,
        n,
        a: (a.as_ptr(), rsa, csa),
        b: (b.as_ptr(), rsb, csb),
        c: (c.as_mut_ptr(), rsc as isize, csc as isize),
    })
}

/// `out ← w · x + bias 1ᵀ`, then `max(out, 0)` element-wise if `relu`: a layer of the networks. Each
/// element is `bias_i + Σ` with one rounding, exactly as `out` filled with the bias and then
/// [`gemm`] with β = 1. Panics when the shapes do not chain (a bug, not an input error).
pub fn affine<T, SW, SX, SO>(
    w: &Matrix<T, Dyn, Dyn, SW>,
    x: &Matrix<T, Dyn, Dyn, SX>,
    bias: &[T],
    relu: bool,
    out: &mut Matrix<T, Dyn, Dyn, SO>,
) where
    T: Real,
    SW: RawStorage<T, Dyn, Dyn>,
    SX: RawStorage<T, Dyn, Dyn>,
    SO: RawStorageMut<T, Dyn, Dyn>,
{
    let ((m, k), (k2, n)) = (w.shape(), x.shape());
    assert_eq!(
        k, k2,
        "affine: inner dimensions differ ({m}×{k} · {k2}×{n})"
    );
    assert_eq!(
        out.shape(),
        (m, n),
        "affine: output is {:?}, product is {m}×{n}",
        out.shape()
    );
    assert_eq!(bias.len(), m, "affine: {} biases for {m} rows", bias.len());
    if m == 0 || n == 0 {
        return;
    }
    let strides = |s: (usize, usize)| (s.0 as isize, s.1 as isize);
    let ((rsw, csw), (rsx, csx), (rso, cso)) = (
        strides(w.strides()),
        strides(x.strides()),
        strides(out.strides()),
    );
    let product = RawProduct {
        m,
        k,
        n,
        a: (w.as_ptr(), rsw, csw),
        b: (x.as_ptr(), rsx, csx),
        c: (out.as_mut_ptr(), rso, cso),
    };
    // SAFETY: the shapes were checked above, the strides are nalgebra's own, the bias has m values,
    // and `out` is borrowed mutably, so it cannot alias `w`, `x` or the bias.
    unsafe { T::raw_affine(product, bias.as_ptr(), relu) }
}
