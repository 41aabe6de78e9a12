//! The multilayer perceptron of every actor and critic (reference §2.2), batched.
//!
//! ```text
//! h₁ = relu(W₁ x + b₁)      W₁: H × in
//! h₂ = relu(W₂ h₁ + b₂)     W₂: H × H
//! y  = W₃ h₂ + b₃           W₃: out × H      (no output activation)
//! ```
//!
//! A batch is a column-major matrix with one sample per column: `x` is `in × B`, `h₁`, `h₂` are `H × B`,
//! `y` is `out × B`. The forward pass keeps the post-ReLU activations `h₁`, `h₂`: the same pass serves
//! training and the probes.
//!
//! **Parameter layout.** All parameters of one network are one flat slice, in the order
//! `W₁, b₁, W₂, b₂, W₃, b₃`; each `W` is column-major `out × in`, so element (o, i) is at `o + i·out`.
//! That is the memory layout of TensorFlow's `[in, out]` row-major kernels, and the order in which
//! weights cross process boundaries. Gradients use the same layout.
//!
//! Weights are Glorot-uniform, `U(−√(6/(fan_in+fan_out)), +√(…))`, and biases are zero (TF defaults).

pub mod adam;
pub mod gemm;
pub mod gumbel;
pub mod kernel;
pub mod linear_head;
pub mod thread_pool;

use thread_pool::ColumnPart;

use std::ops::Range;

use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut, Dyn, Matrix, RawStorage};
use rand::Rng;
use serde::{Deserialize, Serialize};

pub use gemm::{Op, Real, gemm};

use rng::uniform_f64;

/// Widths of an `in → H → H → out` network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct MlpShape {
    /// Input width (the observation length for an actor; observations and actions of all agents for a
    /// critic).
    pub input: usize,
    /// Width H of both hidden layers (128 in the paper, reference §2.2).
    pub hidden: usize,
    /// Output width (5 action logits for an actor, 1 Q-value for a critic).
    pub output: usize,
}

/// Where one layer's weight matrix and bias live in the flat parameter slice.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LayerLayout {
    /// Rows of the weight matrix: the layer's output width.
    pub rows: usize,
    /// Columns of the weight matrix: the layer's input width.
    pub cols: usize,
    /// The weight matrix `rows × cols`, column-major, as a range of the flat parameter slice.
    pub weight: Range<usize>,
    /// The bias (`rows` entries), as a range of the flat parameter slice, right after the weights.
    pub bias: Range<usize>,
}

impl MlpShape {
    /// `(rows, cols)` = `(out, in)` of the three weight matrices.
    pub fn layer_dims(&self) -> [(usize, usize); 3] {
        [
            (self.hidden, self.input),
            (self.hidden, self.hidden),
            (self.output, self.hidden),
        ]
    }

    /// The three layers' places in the flat parameter slice.
    pub fn layers(&self) -> [LayerLayout; 3] {
        let mut offset = 0;
        self.layer_dims().map(|(rows, cols)| {
            let weight = offset..offset + rows * cols;
            let bias = weight.end..weight.end + rows;
            offset = bias.end;
            LayerLayout {
                rows,
                cols,
                weight,
                bias,
            }
        })
    }

    /// The six tensors (W₁, b₁, W₂, b₂, W₃, b₃) as ranges of the flat slice: the unit of gradient clipping.
    pub fn tensors(&self) -> [Range<usize>; 6] {
        let [l1, l2, l3] = self.layers();
        [l1.weight, l1.bias, l2.weight, l2.bias, l3.weight, l3.bias]
    }

    /// Length of the flat parameter slice: `H·in + H + H·H + H + out·H + out`.
    pub fn n_params(&self) -> usize {
        self.layers()[2].bias.end
    }

    /// Multiply–adds of one sample's forward pass.
    pub fn forward_macs(&self) -> usize {
        self.layer_dims().iter().map(|(r, c)| r * c).sum()
    }
}

/// The post-ReLU hidden layers and the output of one forward pass over a batch.
#[derive(Debug, Clone)]
pub struct Activations<T: Real> {
    /// First hidden layer after the ReLU, `H × B`.
    pub h1: DMatrix<T>,
    /// Second hidden layer after the ReLU, `H × B`.
    pub h2: DMatrix<T>,
    /// The output (logits or Q-values), `out × B`, no activation.
    pub out: DMatrix<T>,
}

impl<T: Real> Activations<T> {
    /// Zeroed buffers for a batch of `batch` samples through a network of `shape`.
    pub fn new(shape: MlpShape, batch: usize) -> Self {
        Self {
            h1: DMatrix::zeros(shape.hidden, batch),
            h2: DMatrix::zeros(shape.hidden, batch),
            out: DMatrix::zeros(shape.output, batch),
        }
    }

    /// The batch size B (columns of every buffer).
    pub fn batch(&self) -> usize {
        self.out.ncols()
    }
}

/// Buffers for the backward pass (the gradients w.r.t. the pre-activations of the hidden layers).
#[derive(Debug, Clone)]
pub struct BackwardScratch<T: Real> {
    d_z2: DMatrix<T>,
    d_z1: DMatrix<T>,
}

impl<T: Real> BackwardScratch<T> {
    /// Zeroed buffers for a batch of `batch` samples through a network of `shape`.
    pub fn new(shape: MlpShape, batch: usize) -> Self {
        Self {
            d_z2: DMatrix::zeros(shape.hidden, batch),
            d_z1: DMatrix::zeros(shape.hidden, batch),
        }
    }
}

/// Which input gradient a backward pass should produce: rows `rows` of `∂L/∂x`, written into `out`
/// (`rows.len() × B`). The critic needs only its action rows for the actor loss.
#[derive(Debug)]
pub struct InputGrad<'a, T: Real> {
    /// The rows of ∂L/∂x to compute (within `0..input`).
    pub rows: Range<usize>,
    /// Where they go, `rows.len() × B`, overwritten.
    pub out: &'a mut DMatrix<T>,
}

/// What one [`Mlp::backward`] differentiates and which gradients it writes.
pub struct Backward<'a, T: Real, S: RawStorage<T, Dyn, Dyn>> {
    /// The input of the forward pass (`input × B`).
    pub x: &'a Matrix<T, Dyn, Dyn, S>,
    /// The activations that forward pass filled.
    pub act: &'a Activations<T>,
    /// ∂L/∂y (`out × B`).
    pub d_out: &'a DMatrix<T>,
    /// Where the parameter gradients go (written, not added), if they are wanted.
    pub grads: Option<&'a mut [T]>,
    /// Which rows of the input gradient ∂L/∂x to compute, and where, if any.
    pub input_grad: Option<InputGrad<'a, T>>,
    /// ∂L/∂h₁ of a second loss read from the first hidden layer (`H × B`, post-ReLU; the intention
    /// head), added before the ReLU mask: ∂z₁ = (W₂ᵀ ∂z₂ + ∂h₁) ⊙ [h₁ > 0]. None: no such loss.
    pub h1_grad: Option<&'a DMatrix<T>>,
}

impl<T: Real, S: RawStorage<T, Dyn, Dyn>> std::fmt::Debug for Backward<'_, T, S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Backward")
            .field("x", &self.x.shape())
            .field("d_out", &self.d_out.shape())
            .field("grads", &self.grads.as_ref().map(|g| g.len()))
            .field(
                "input_rows",
                &self.input_grad.as_ref().map(|g| g.rows.clone()),
            )
            .field("h1_grad", &self.h1_grad.map(|g| g.shape()))
            .finish_non_exhaustive()
    }
}

/// A network: its shape and its flat parameters (layout in the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp<T: Real = f32> {
    shape: MlpShape,
    params: Vec<T>,
}

impl<T: Real> Mlp<T> {
    /// Glorot-uniform weights, zero biases, drawn layer by layer.
    pub fn glorot(shape: MlpShape, rng: &mut impl Rng) -> Self {
        let mut params = vec![T::zero(); shape.n_params()];
        for layer in shape.layers() {
            let limit = (6.0 / (layer.rows + layer.cols) as f64).sqrt();
            for w in &mut params[layer.weight] {
                *w = T::of(uniform_f64(rng, -limit, limit));
            }
        }
        Self { shape, params }
    }

    /// A network from a flat parameter slice in the documented layout.
    pub fn from_params(shape: MlpShape, params: Vec<T>) -> Self {
        assert_eq!(
            params.len(),
            shape.n_params(),
            "parameter count does not match the shape"
        );
        Self { shape, params }
    }

    /// The network's widths.
    pub fn shape(&self) -> MlpShape {
        self.shape
    }

    /// The flat parameters, in the layout of the module docs.
    pub fn params(&self) -> &[T] {
        &self.params
    }

    /// The flat parameters, mutable (the optimizer and the soft target update write here).
    pub fn params_mut(&mut self) -> &mut [T] {
        &mut self.params
    }

    /// Weight matrix of layer `l` (0, 1, 2), `out × in`.
    pub fn weight(&self, l: usize) -> DMatrixView<'_, T> {
        let layer = &self.shape.layers()[l];
        DMatrixView::from_slice(&self.params[layer.weight.clone()], layer.rows, layer.cols)
    }

    /// Bias of layer `l`.
    pub fn bias(&self, l: usize) -> &[T] {
        &self.params[self.shape.layers()[l].bias.clone()]
    }

    /// Forward pass over the batch `x` (`in × B`), keeping `h₁`, `h₂` (post-ReLU) and the output in `act`.
    ///
    /// Inside a [`thread_pool::Pool`]'s `install`, the batch is cut into one column range per thread
    /// ([`thread_pool::thread_part`]) and each thread runs the whole pass on its range: every column is
    /// computed by the same operations as on one thread, so the bits do not depend on the split.
    pub fn forward<S: RawStorage<T, Dyn, Dyn> + Sync>(
        &self,
        x: &Matrix<T, Dyn, Dyn, S>,
        act: &mut Activations<T>,
    ) {
        let split = thread_pool::with_installed(|pool| {
            let pool = pool.filter(|p| p.threads() > 1 && x.ncols() >= 2 * kernel::NR)?;
            self.check_input(x, act);
            let [l1, l2, l3] = self.shape.layers();
            let Activations { h1, h2, out } = act;
            pool.split_columns(
                x.ncols(),
                [h1, h2, out],
                |cols, [mut h1, mut h2, mut out]| {
                    // always the batched product: a range of one column must not take `affine`'s
                    // matrix–vector path, whose rounding differs
                    let x = x.columns(cols.start, cols.len());
                    affine_batched(&self.params, &l1, &x, true, h1.as_mut_slice());
                    affine_batched(&self.params, &l2, &h1.view(), true, h2.as_mut_slice());
                    affine_batched(&self.params, &l3, &h2.view(), false, out.as_mut_slice());
                },
            );
            Some(())
        });
        if split.is_none() {
            self.forward_to_h1(x, act);
            self.forward_from_h1(act);
        }
    }

    /// Panics unless `x` is `input × B` for the batch size B of `act` (a bug, not an input error).
    fn check_input<S: RawStorage<T, Dyn, Dyn>>(
        &self,
        x: &Matrix<T, Dyn, Dyn, S>,
        act: &Activations<T>,
    ) {
        assert_eq!(x.nrows(), self.shape.input, "input width");
        assert_eq!(
            x.ncols(),
            act.batch(),
            "batch size of the activation buffers"
        );
    }

    /// The first half of [`Self::forward`]: `h₁ = relu(W₁ x + b₁)` into `act.h1`. With
    /// [`Self::forward_from_h1`] after it, this is exactly `forward` (the same operations in the same
    /// order); in between, `h₁` may be edited (an intervention on the hidden layer,
    /// `evaluator::intervention_experiment`).
    pub fn forward_to_h1<S: RawStorage<T, Dyn, Dyn>>(
        &self,
        x: &Matrix<T, Dyn, Dyn, S>,
        act: &mut Activations<T>,
    ) {
        self.check_input(x, act);
        let [l1, _, _] = self.shape.layers();
        affine(&self.params, &l1, x, true, act.h1.as_mut_slice());
    }

    /// The second half of [`Self::forward`]: `h₂ = relu(W₂ h₁ + b₂)`, `y = W₃ h₂ + b₃` from `act.h1`.
    pub fn forward_from_h1(&self, act: &mut Activations<T>) {
        let [_, l2, l3] = self.shape.layers();
        affine(&self.params, &l2, &act.h1, true, act.h2.as_mut_slice());
        affine(&self.params, &l3, &act.h2, false, act.out.as_mut_slice());
    }

    /// Backward pass of the forward pass that filled `act` from `x`, given `d_out` = ∂L/∂y (`out × B`).
    ///
    /// ```text
    /// ∂W₃ = ∂y h₂ᵀ    ∂b₃ = Σ_b ∂y    ∂z₂ = (W₃ᵀ ∂y) ⊙ [h₂ > 0]
    /// ∂W₂ = ∂z₂ h₁ᵀ   ∂b₂ = Σ_b ∂z₂   ∂z₁ = (W₂ᵀ ∂z₂) ⊙ [h₁ > 0]
    /// ∂W₁ = ∂z₁ xᵀ    ∂b₁ = Σ_b ∂z₁   ∂x  = W₁ᵀ ∂z₁
    /// ```
    ///
    /// Parameter gradients are written (not added) into `request.grads` when given; the input
    /// gradient only for the rows `request.input_grad` asks for.
    ///
    /// Inside a [`thread_pool::Pool`]'s `install`, the independent products run side by side: each
    /// layer's weight gradient on this thread and the gradient it passes down on a worker, or, with no
    /// parameter gradients wanted, the chain down to ∂x on one range of the batch per thread. Each
    /// element is computed by the same operations as on one thread (a bias gradient is summed over the
    /// whole batch by one thread), so the bits do not depend on the thread count.
    pub fn backward<S: RawStorage<T, Dyn, Dyn> + Sync>(
        &self,
        request: Backward<'_, T, S>,
        scratch: &mut BackwardScratch<T>,
    ) {
        let Backward {
            x,
            act,
            d_out,
            grads,
            input_grad,
            h1_grad,
        } = request;
        let [l1, ..] = self.shape.layers();
        assert_eq!(d_out.shape(), act.out.shape(), "output gradient shape");
        if let Some(g) = h1_grad {
            assert_eq!(g.shape(), act.h1.shape(), "h1 gradient shape");
        }
        if let Some(g) = grads.as_deref() {
            assert_eq!(g.len(), self.params.len(), "gradient buffer length");
        }
        let input_grad = input_grad.map(|InputGrad { rows, out }| {
            assert!(rows.end <= self.shape.input, "input rows out of range");
            // Columns `rows` of W₁ (column-major, so a contiguous block) give those rows of W₁ᵀ ∂z₁.
            let w1 = &self.params
                [l1.weight.start + rows.start * l1.rows..l1.weight.start + rows.end * l1.rows];
            (DMatrixView::from_slice(w1, l1.rows, rows.len()), out)
        });
        let batch = d_out.ncols();
        thread_pool::with_installed(|pool| {
            let threads = Threads(pool.filter(|p| p.threads() > 1 && batch >= 2 * kernel::NR));
            let pass = DownPass {
                threads,
                act,
                d_out,
                input_grad,
                h1_grad,
            };
            match grads {
                Some(g) => self.backward_with_grads(pass, x, g, scratch),
                None => self.backward_chain(pass, scratch),
            }
        });
    }

    /// [`Self::backward`] with parameter gradients: ∂W of each layer beside the ∂z it passes down
    /// (the next layer's ∂W needs that ∂z).
    fn backward_with_grads<S: RawStorage<T, Dyn, Dyn> + Sync>(
        &self,
        pass: DownPass<'_, '_, T>,
        x: &Matrix<T, Dyn, Dyn, S>,
        g: &mut [T],
        scratch: &mut BackwardScratch<T>,
    ) {
        let [l1, l2, l3] = self.shape.layers();
        let (w2, w3) = (self.weight(1), self.weight(2));
        let BackwardScratch { d_z2, d_z1 } = scratch;
        let DownPass {
            threads,
            act,
            d_out,
            input_grad,
            h1_grad,
        } = pass;
        let (g1, g2, g3) = split_layers(g, &l1, &l2, &l3);
        threads.join(
            || weight_grad(g3, &l3, d_out.as_slice(), &act.h2),
            || {
                down(
                    &w3,
                    &d_out.as_view(),
                    act.h2.as_slice(),
                    d_z2.as_mut_slice(),
                )
            },
        );
        threads.join(
            || weight_grad(g2, &l2, d_z2.as_slice(), &act.h1),
            || down(&w2, &d_z2.as_view(), act.h1.as_slice(), d_z1.as_mut_slice()),
        );
        if let Some(extra) = h1_grad {
            add_masked(extra.as_slice(), act.h1.as_slice(), d_z1.as_mut_slice());
        }
        match input_grad {
            Some((w1, out)) => threads.join(
                || weight_grad(g1, &l1, d_z1.as_slice(), x),
                || gemm(T::one(), &w1, Op::T, &*d_z1, Op::N, T::zero(), out),
            ),
            // alone: its product's columns split over the pool
            None => weight_grad(g1, &l1, d_z1.as_slice(), x),
        }
    }

    /// [`Self::backward`] without parameter gradients: only the chain ∂z₂ → ∂z₁ (→ the wanted rows
    /// of ∂x), one range of the batch per thread.
    fn backward_chain(&self, pass: DownPass<'_, '_, T>, scratch: &mut BackwardScratch<T>) {
        let (w2, w3) = (self.weight(1), self.weight(2));
        let BackwardScratch { d_z2, d_z1 } = scratch;
        let DownPass {
            threads,
            act,
            d_out,
            input_grad,
            h1_grad,
        } = pass;
        let (h1, h2) = (act.h1.as_slice(), act.h2.as_slice());
        let rows = self.shape.hidden;
        let batch = d_out.ncols();
        let chain = |cols: Range<usize>, z2: &mut ColumnPart<'_, T>, z1: &mut ColumnPart<'_, T>| {
            let own = rows * cols.start..rows * cols.end;
            down(
                &w3,
                &d_out.columns(cols.start, cols.len()),
                &h2[own.clone()],
                z2.as_mut_slice(),
            );
            down(&w2, &z2.view(), &h1[own.clone()], z1.as_mut_slice());
            if let Some(extra) = h1_grad {
                add_masked(&extra.as_slice()[own.clone()], &h1[own], z1.as_mut_slice());
            }
        };
        match input_grad {
            Some((w1, out)) => threads.split_columns(
                batch,
                [d_z2, d_z1, out],
                |cols, [mut z2, mut z1, mut out]| {
                    chain(cols, &mut z2, &mut z1);
                    gemm(
                        T::one(),
                        &w1,
                        Op::T,
                        &z1.view(),
                        Op::N,
                        T::zero(),
                        &mut out.view_mut(),
                    );
                },
            ),
            None => threads.split_columns(batch, [d_z2, d_z1], |cols, [mut z2, mut z1]| {
                chain(cols, &mut z2, &mut z1)
            }),
        }
    }
}

/// What both halves of [`Mlp::backward`] read: where the work runs, the forward pass's activations,
/// ∂L/∂y, and the columns of W₁ and the buffer of the wanted rows of ∂x.
struct DownPass<'a, 'b, T: Real> {
    threads: Threads<'b>,
    act: &'a Activations<T>,
    d_out: &'a DMatrix<T>,
    input_grad: Option<(DMatrixView<'a, T>, &'a mut DMatrix<T>)>,
    h1_grad: Option<&'a DMatrix<T>>,
}

/// ∂z += ∂h ⊙ [h > 0]: a second loss's gradient at a hidden layer, through its ReLU. The mask is 0
/// or 1, so this equals masking the sum.
fn add_masked<T: Real>(extra: &[T], h: &[T], d_z: &mut [T]) {
    for ((d, &e), &x) in d_z.iter_mut().zip(extra).zip(h) {
        if x > T::zero() {
            *d += e;
        }
    }
}

/// ∂z = (Wᵀ ∂y) ⊙ [h > 0] on columns: one step down (the mask in the product's epilogue).
fn down<T: Real>(w: &DMatrixView<'_, T>, d: &DMatrixView<'_, T>, h: &[T], out: &mut [T]) {
    gemm::gemm_relu_grad(w, Op::T, d, Op::N, h, out);
}

/// Where the independent work of a pass runs: on this thread alone, or over a pool.
#[derive(Clone, Copy)]
struct Threads<'p>(Option<&'p thread_pool::Pool>);

impl Threads<'_> {
    /// `a` and `b`, side by side over the pool, or one after the other.
    fn join(self, a: impl FnOnce() + Send, b: impl FnOnce() + Send) {
        match self.0 {
            Some(pool) => pool.join(a, b),
            None => {
                a();
                b();
            }
        }
    }

    /// `f` on one column range of `buffers` per thread of the pool, or once on all `n` columns.
    fn split_columns<T: Real, const N: usize>(
        self,
        n: usize,
        buffers: [&mut DMatrix<T>; N],
        f: impl Fn(Range<usize>, [ColumnPart<'_, T>; N]) + Sync,
    ) {
        match self.0 {
            Some(pool) => pool.split_columns(n, buffers, f),
            None => f(0..n, buffers.map(ColumnPart::whole)),
        }
    }
}

/// The gradient slices of the three layers (each its weights and bias, which follow each other).
fn split_layers<'g, T>(
    grads: &'g mut [T],
    l1: &LayerLayout,
    l2: &LayerLayout,
    l3: &LayerLayout,
) -> (&'g mut [T], &'g mut [T], &'g mut [T]) {
    debug_assert!(
        l1.weight.start == 0 && l1.bias.end == l2.weight.start && l2.bias.end == l3.weight.start
    );
    let (g1, rest) = grads.split_at_mut(l2.weight.start);
    let (g2, g3) = rest.split_at_mut(l3.weight.start - l2.weight.start);
    (g1, g2, g3)
}

/// `out ← W x + b 1ᵀ` for one layer, then the ReLU if `relu`.
fn affine<T: Real, S: RawStorage<T, Dyn, Dyn>>(
    params: &[T],
    layer: &LayerLayout,
    x: &Matrix<T, Dyn, Dyn, S>,
    relu: bool,
    out: &mut [T],
) {
    let w_data = &params[layer.weight.clone()];
    let b = &params[layer.bias.clone()];
    assert_eq!(out.len(), layer.rows * x.ncols(), "output shape");
    if x.ncols() == 1 {
        // One sample (acting): a matrix-vector product, column by column of W, without gemm's packing.
        out.copy_from_slice(b);
        for (i, w_col) in w_data.chunks_exact(layer.rows).enumerate() {
            let xi = x[(i, 0)];
            for (o, &w) in out.iter_mut().zip(w_col) {
                *o += w * xi;
            }
        }
        if relu {
            relu_in_place(out);
        }
        return;
    }
    affine_batched(params, layer, x, relu, out);
}

/// `out ← W x + b 1ᵀ` through the matrix product, whatever the batch size, then the ReLU if `relu`
/// (fused into the product's epilogue: the same operations as a separate pass).
fn affine_batched<T: Real, S: RawStorage<T, Dyn, Dyn>>(
    params: &[T],
    layer: &LayerLayout,
    x: &Matrix<T, Dyn, Dyn, S>,
    relu: bool,
    out: &mut [T],
) {
    let w = DMatrixView::from_slice(&params[layer.weight.clone()], layer.rows, layer.cols);
    let mut out = DMatrixViewMut::from_slice(out, layer.rows, x.ncols());
    gemm::affine(&w, x, &params[layer.bias.clone()], relu, &mut out);
}

fn relu_in_place<T: Real>(m: &mut [T]) {
    for v in m {
        *v = v.relu();
    }
}

/// `∂W = ∂z inᵀ` and `∂b = Σ_b ∂z` for one layer, written into the layer's gradient slice (its weights,
/// then its bias: `layer`'s ranges shifted to start at 0).
fn weight_grad<T: Real, S: RawStorage<T, Dyn, Dyn>>(
    grads: &mut [T],
    layer: &LayerLayout,
    d_z: &[T],
    input: &Matrix<T, Dyn, Dyn, S>,
) {
    let (d_w, d_b) = grads.split_at_mut(layer.rows * layer.cols);
    {
        let d_z = DMatrixView::from_slice(d_z, layer.rows, input.ncols());
        let mut d_w = DMatrixViewMut::from_slice(d_w, layer.rows, layer.cols);
        gemm(T::one(), &d_z, Op::N, input, Op::T, T::zero(), &mut d_w);
    }
    assert_eq!(
        d_b.len(),
        layer.rows,
        "a layer's slice is its weights and bias"
    );
    d_b.fill(T::zero());
    for column in d_z.chunks_exact(layer.rows) {
        for (acc, &g) in d_b.iter_mut().zip(column) {
            *acc += g;
        }
    }
}
