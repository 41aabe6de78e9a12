//! A linear softmax classifier on a hidden layer: `groups` independent softmaxes of `classes`
//! logits each (the intention objective's head: one group per other agent, one class per landmark).
//!
//! ```text
//! ℓ = W h + b                       W: (G·C) × H, b: G·C, h: H × B, ℓ: (G·C) × B
//! p_g = softmax(ℓ_g)                ℓ_g: rows g·C .. (g+1)·C of ℓ
//! L = scale · Σ_{(b, g) labelled} −log p_g[y_{g,b}]
//! ∂ℓ_g = scale · (p_g − onehot(y_g))   (0 for an unlabelled pair)
//! ∂W = ∂ℓ hᵀ    ∂b = Σ_b ∂ℓ    ∂h = Wᵀ ∂ℓ
//! ```
//!
//! Parameters are `[W (column-major) | b]`. Every sum runs in a fixed order on one thread in plain
//! f32 arithmetic, so the bits do not depend on the instruction set or the thread count.

use std::ops::Range;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// The sizes of a head.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinearHeadShape {
    /// Width H of the hidden layer it reads.
    pub input: usize,
    /// Independent softmaxes G.
    pub groups: usize,
    /// Classes C of each softmax.
    pub classes: usize,
}

impl LinearHeadShape {
    /// Logits G·C.
    pub fn outputs(&self) -> usize {
        self.groups * self.classes
    }

    /// Parameters: (G·C)·H weights, then G·C biases.
    pub fn n_params(&self) -> usize {
        self.outputs() * (self.input + 1)
    }

    /// The weight and the bias tensor in the flat parameters (gradient clipping is per tensor).
    pub fn tensors(&self) -> [Range<usize>; 2] {
        let w = self.outputs() * self.input;
        [0..w, w..w + self.outputs()]
    }
}

/// The labels of a batch: `G × B` class indices, column after column; a negative entry is
/// unlabelled and takes no part in the loss.
#[derive(Debug, Clone, Copy)]
pub struct Labels<'a> {
    /// `labels[b·G + g]`: the class of group g in sample b, or negative.
    pub classes: &'a [i32],
}

/// What [`LinearHead::loss_gradient`] measured.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeadLoss {
    /// Σ over labelled (b, g) of −log p_g[y], unscaled.
    pub sum: f64,
    /// Labelled (b, g) pairs.
    pub labelled: usize,
    /// Labelled pairs whose most probable class is the label.
    pub correct: usize,
}

/// A head: its shape and its flat parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LinearHead {
    shape: LinearHeadShape,
    params: Vec<f32>,
}

impl LinearHead {
    /// A head of zero weights and biases (every class equally likely at first; no random stream).
    pub fn zeros(shape: LinearHeadShape) -> Self {
        Self {
            shape,
            params: vec![0.0; shape.n_params()],
        }
    }

    /// Its sizes.
    pub fn shape(&self) -> LinearHeadShape {
        self.shape
    }

    /// The flat parameters `[W | b]`.
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// The flat parameters, writable (the optimiser's step).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// ℓ = W h + b for every column of `h` (`H × B`) into `logits` (`G·C × B`).
    pub fn logits(&self, h: &DMatrix<f32>, logits: &mut DMatrix<f32>) {
        let (rows, cols) = (self.shape.outputs(), self.shape.input);
        assert_eq!(h.nrows(), cols, "hidden width");
        assert_eq!(logits.shape(), (rows, h.ncols()), "logit buffer shape");
        for (hb, lb) in h
            .as_slice()
            .chunks_exact(cols)
            .zip(logits.as_mut_slice().chunks_exact_mut(rows))
        {
            self.column_logits(hb, lb);
        }
    }

    /// ℓ = W h + b for one column `h` (H floats) into `out` (G·C floats).
    pub fn column_logits(&self, h: &[f32], out: &mut [f32]) {
        let rows = self.shape.outputs();
        let (w, bias) = self.params.split_at(rows * self.shape.input);
        out.copy_from_slice(bias);
        for (k, &x) in h.iter().enumerate() {
            for (o, &wk) in out.iter_mut().zip(&w[k * rows..(k + 1) * rows]) {
                *o += wk * x;
            }
        }
    }

    /// The class probabilities of one column `h`: softmax of each group, into `out` (G·C floats).
    pub fn probabilities(&self, h: &[f32], out: &mut [f32]) {
        self.column_logits(h, out);
        for group in out.chunks_exact_mut(self.shape.classes) {
            softmax_in_place(group);
        }
    }

    /// Turns `logits` (from [`Self::logits`]) into ∂L/∂ℓ in place, L = `scale` · Σ −log p[y] over
    /// the labelled pairs, and returns the unscaled loss and counts.
    pub fn loss_gradient(
        &self,
        logits: &mut DMatrix<f32>,
        labels: Labels<'_>,
        scale: f32,
    ) -> HeadLoss {
        let (groups, classes) = (self.shape.groups, self.shape.classes);
        assert_eq!(
            labels.classes.len(),
            groups * logits.ncols(),
            "one label per group and sample"
        );
        let mut loss = HeadLoss::default();
        for (group, &y) in logits
            .as_mut_slice()
            .chunks_exact_mut(classes)
            .zip(labels.classes)
        {
            if y < 0 {
                group.fill(0.0);
                continue;
            }
            let y = y as usize;
            let best = argmax(group);
            let logit_y = group[y];
            let max = group[best];
            let log_sum = softmax_in_place(group);
            loss.sum += f64::from(log_sum) - f64::from(logit_y - max);
            loss.labelled += 1;
            loss.correct += usize::from(best == y);
            group[y] -= 1.0;
            for d in group.iter_mut() {
                *d *= scale;
            }
        }
        loss
    }

    /// The parameter gradients `grads` (written) and ∂L/∂h (`H × B`, written) from ∂L/∂ℓ and the
    /// hidden layer `h` the logits came from.
    pub fn backward(
        &self,
        h: &DMatrix<f32>,
        d_logits: &DMatrix<f32>,
        grads: &mut [f32],
        d_h: &mut DMatrix<f32>,
    ) {
        let (rows, cols) = (self.shape.outputs(), self.shape.input);
        assert_eq!(grads.len(), self.params.len(), "gradient buffer length");
        assert_eq!(d_h.shape(), h.shape(), "hidden gradient shape");
        grads.fill(0.0);
        let (gw, gb) = grads.split_at_mut(rows * cols);
        let w = &self.params[..rows * cols];
        for ((hb, db), dhb) in h
            .as_slice()
            .chunks_exact(cols)
            .zip(d_logits.as_slice().chunks_exact(rows))
            .zip(d_h.as_mut_slice().chunks_exact_mut(cols))
        {
            for (g, &d) in gb.iter_mut().zip(db) {
                *g += d;
            }
            for (k, (&x, dx)) in hb.iter().zip(dhb.iter_mut()).enumerate() {
                let wk = &w[k * rows..(k + 1) * rows];
                let mut acc = 0.0f32;
                for ((g, &d), &wv) in gw[k * rows..(k + 1) * rows].iter_mut().zip(db).zip(wk) {
                    *g += d * x;
                    acc += wv * d;
                }
                *dx = acc;
            }
        }
    }
}

/// Softmax of `v` in place (max subtracted first); returns log Σ exp(v − max), so that
/// −log p[y] = log_sum − (v[y] − max).
fn softmax_in_place(v: &mut [f32]) -> f32 {
    let max = v.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let mut sum = 0.0f32;
    for x in v.iter_mut() {
        *x = (*x - max).exp();
        sum += *x;
    }
    for x in v.iter_mut() {
        *x /= sum;
    }
    sum.ln()
}

/// The index of the largest entry (the first of ties).
fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}
