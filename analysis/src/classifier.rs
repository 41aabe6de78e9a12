//! Softmax regression as scikit-learn 0.19.1 fits it: `MLPClassifier(hidden_layer_sizes=(), solver='adam')`
//! (reference §3.8, step 5).
//!
//! Classes are those present in the training labels (K of them). With K ≥ 3 the model is a softmax over
//! K outputs; with K = 2 it is one logistic output (`LabelBinarizer` gives one column); with K = 1 it
//! always predicts that class, as sklearn's `inverse_transform` does. For a batch X (d × B, one sample
//! per column) and targets Y (one-hot, or 0/1 for the logistic unit):
//!
//! ```text
//! init      W (d × K'), b (K') ~ U(−s, s),  s = √(6 / (d + K'))     (activation 'relu' ⇒ factor 6; K' = 1 or K)
//! P         = softmax(Wᵀ X + b)  or  σ(Wᵀ X + b)
//! loss      = −(1/B) Σ log clip(P, 1e-10, 1 − 1e-10) at the targets  +  (α/2)·‖W‖² / B
//! Δ         = P − Y                                                    (unclipped)
//! ∂W        = (X Δᵀ + α W) / B,    ∂b = mean_batch Δ
//! Adam      m ← β₁m + (1−β₁)g,  v ← β₂v + (1−β₂)g²,  lr_t = lr·√(1−β₂ᵗ)/(1−β₁ᵗ),  θ ← θ − lr_t·m/(√v + ε)
//! batches   B = min(200, n); every epoch reshuffles the rows; the last batch holds the remainder
//! stopping  after epoch e with mean loss L_e: count ← count + 1 if L_e > best − tol else 0;
//!           best ← min(best, L_e); stop when count > 2 or after 200 epochs
//! predict   argmax_k P (K ≥ 3), P > 0.5 ⇒ the second class (K = 2)
//! ```
//!
//! Everything runs in f64 like NumPy. Buffers are allocated once per [`Classifier`] (sized for the
//! largest problem) and reused; the epoch loop does not allocate.

use rand::Rng;
use rng::{shuffle, uniform_f64};

use crate::softmax_minibatch::{BatchPass, MAX_OUTPUTS};

/// sklearn 0.19.1's defaults for `MLPClassifier(solver='adam')`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassifierConfig {
    /// L2 penalty α.
    pub alpha: f64,
    /// Adam's step size (sklearn `learning_rate_init`) [default: 1e-3].
    pub learning_rate: f64,
    /// Adam's first-moment decay [default: 0.9].
    pub beta1: f64,
    /// Adam's second-moment decay [default: 0.999].
    pub beta2: f64,
    /// Adam's ε [default: 1e-8].
    pub epsilon: f64,
    /// Mini-batch size (the batch is min(this, n_train)).
    pub batch_size: usize,
    /// Most epochs (sklearn `max_iter`) [default: 200].
    pub max_epochs: usize,
    /// Minimum improvement of the epoch loss over the best one.
    pub tol: f64,
    /// Stop once this many consecutive epochs are exceeded without improvement (`count > 2`).
    pub patience: usize,
}

impl Default for ClassifierConfig {
    fn default() -> Self {
        Self {
            alpha: 1e-4,
            learning_rate: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            epsilon: 1e-8,
            batch_size: 200,
            max_epochs: 200,
            tol: 1e-4,
            patience: 2,
        }
    }
}

/// sklearn's `_update_no_improvement_count` without a validation split.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoppingRule {
    tol: f64,
    patience: usize,
    best: f64,
    count: usize,
}

impl StoppingRule {
    /// A fresh rule: no epoch seen, best loss +∞.
    pub fn new(tol: f64, patience: usize) -> Self {
        Self {
            tol,
            patience,
            best: f64::INFINITY,
            count: 0,
        }
    }

    /// Records an epoch's mean loss; true when training should stop.
    pub fn should_stop(&mut self, loss: f64) -> bool {
        if loss > self.best - self.tol {
            self.count += 1;
        } else {
            self.count = 0;
        }
        if loss < self.best {
            self.best = loss;
        }
        self.count > self.patience
    }
}

/// A dense data set: `x` holds n samples of d features, sample after sample (column-major d × n).
#[derive(Debug, Clone, Copy)]
pub struct Samples<'a> {
    /// `n × dim` features, sample after sample.
    pub x: &'a [f64],
    /// Each sample's class label (n entries).
    pub labels: &'a [usize],
    /// Features per sample d.
    pub dim: usize,
}

impl Samples<'_> {
    /// Samples n.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether there is no sample.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    fn row(&self, s: usize) -> &[f64] {
        &self.x[s * self.dim..(s + 1) * self.dim]
    }
}

/// The outcome of one fit.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitted {
    /// The classes present in the training labels, increasing.
    pub classes: Vec<usize>,
    /// W, d × K' column-major (sklearn's `coefs_[0]`).
    pub weights: Vec<f64>,
    /// b, K' (sklearn's `intercepts_[0]`).
    pub bias: Vec<f64>,
    /// Epochs run (sklearn's `n_iter_`).
    pub epochs: usize,
    /// Mean training loss of each epoch (sklearn's `loss_curve_`).
    pub loss_curve: Vec<f64>,
}

/// The trainer with its reusable buffers.
#[derive(Debug, Clone)]
pub struct Classifier {
    config: ClassifierConfig,
    order: Vec<usize>,
    /// Class index (0..K) of every training sample.
    class: Vec<usize>,
    grad_w: Vec<f64>,
    grad_b: Vec<f64>,
    m: Vec<f64>,
    v: Vec<f64>,
}

impl Classifier {
    /// A trainer with `config`; its buffers grow on the first fit.
    pub fn new(config: ClassifierConfig) -> Self {
        Self {
            config,
            order: Vec::new(),
            class: Vec::new(),
            grad_w: Vec::new(),
            grad_b: Vec::new(),
            m: Vec::new(),
            v: Vec::new(),
        }
    }

    /// Fits on `train` with draws from `rng` (initialisation, then one shuffle per epoch).
    pub fn fit(&mut self, train: &Samples<'_>, rng: &mut impl Rng) -> Fitted {
        assert!(!train.is_empty(), "cannot fit on no samples");
        let d = train.dim;
        let classes = classes_of(train.labels);
        let k = classes.len();
        let outputs = if k <= 2 { 1 } else { k };
        assert!(outputs <= MAX_OUTPUTS, "at most {MAX_OUTPUTS} classes");
        let mut params = Parameters::init(rng, d, outputs);
        if k == 1 {
            return params.fitted(classes, Vec::new());
        }
        self.reset_buffers(train, &classes, outputs);
        let loss_curve = self.train_epochs(train, &mut params, rng);
        params.fitted(classes, loss_curve)
    }

    /// Readies the buffers for a fit on `train` with `classes` and `outputs` outputs: the sample
    /// order 0..n, every sample's class index, the gradients sized, Adam's moments zeroed.
    fn reset_buffers(&mut self, train: &Samples<'_>, classes: &[usize], outputs: usize) {
        let n = train.len();
        let d = train.dim;
        self.order.clear();
        self.order.extend(0..n);
        self.class.clear();
        self.class.extend(
            train
                .labels
                .iter()
                .map(|l| classes.binary_search(l).expect("a training label")),
        );
        self.grad_w.resize(d * outputs, 0.0);
        self.grad_b.resize(outputs, 0.0);
        self.m.clear();
        self.m.resize(d * outputs + outputs, 0.0);
        self.v.clear();
        self.v.resize(d * outputs + outputs, 0.0);
    }

    /// Trains `params` epoch after epoch until the stopping rule or the epoch limit ends it; the
    /// mean loss of each epoch run.
    fn train_epochs(
        &mut self,
        train: &Samples<'_>,
        params: &mut Parameters,
        rng: &mut impl Rng,
    ) -> Vec<f64> {
        let batch = self.config.batch_size.min(train.len());
        let mut stopping = StoppingRule::new(self.config.tol, self.config.patience);
        let mut loss_curve = Vec::with_capacity(self.config.max_epochs);
        let mut step = 0i32;
        for _ in 0..self.config.max_epochs {
            let loss = self.epoch(train, params, batch, &mut step, rng);
            loss_curve.push(loss);
            if stopping.should_stop(loss) {
                break;
            }
        }
        loss_curve
    }

    /// One epoch: reshuffles the sample order, then one Adam step per batch of `batch` samples (the
    /// last holds the remainder), counting the steps in `step`; the epoch's mean loss.
    fn epoch(
        &mut self,
        train: &Samples<'_>,
        params: &mut Parameters,
        batch: usize,
        step: &mut i32,
        rng: &mut impl Rng,
    ) -> f64 {
        let n = train.len();
        shuffle(rng, &mut self.order);
        let mut accumulated = 0.0;
        for start in (0..n).step_by(batch) {
            let size = batch.min(n - start);
            let batch_loss = self.batch_pass(train, params, start, size);
            accumulated += batch_loss * size as f64;
            self.descend(params, size, step);
        }
        accumulated / n as f64
    }

    /// The forward and backward pass over the `size` samples from position `start` of the order:
    /// fills the gradient buffers with the batch's summed gradients and returns its loss with the L2
    /// penalty.
    fn batch_pass(
        &mut self,
        train: &Samples<'_>,
        params: &Parameters,
        start: usize,
        size: usize,
    ) -> f64 {
        let data_loss = BatchPass {
            x: train.x,
            dim: train.dim,
            class: &self.class,
            rows: &self.order[start..start + size],
            w: &params.w,
            b: &params.b,
            grad_w: &mut self.grad_w,
            grad_b: &mut self.grad_b,
        }
        .run();
        let w_sq: f64 = params.w.iter().map(|x| x * x).sum();
        data_loss / size as f64 + 0.5 * self.config.alpha * w_sq / size as f64
    }

    /// Turns the summed gradients of a batch of `size` into the mean gradients with the L2 term,
    /// then takes Adam step `step + 1` on `params` (and counts it in `step`).
    fn descend(&mut self, params: &mut Parameters, size: usize, step: &mut i32) {
        let c = &self.config;
        // ∂W = (X Δᵀ + α W) / B, ∂b = mean Δ
        let inv = 1.0 / size as f64;
        for (g, &wi) in self.grad_w.iter_mut().zip(&params.w) {
            *g = (*g + c.alpha * wi) * inv;
        }
        for g in &mut self.grad_b {
            *g *= inv;
        }
        // Adam with the bias correction folded into the step size.
        *step += 1;
        let lr = c.learning_rate * (1.0 - c.beta2.powi(*step)).sqrt() / (1.0 - c.beta1.powi(*step));
        let (mw, mb) = self.m.split_at_mut(params.w.len());
        let (vw, vb) = self.v.split_at_mut(params.w.len());
        adam(&mut params.w, &self.grad_w, mw, vw, lr, c);
        adam(&mut params.b, &self.grad_b, mb, vb, lr, c);
    }
}

/// The classes present in `labels`, increasing.
fn classes_of(labels: &[usize]) -> Vec<usize> {
    let mut classes: Vec<usize> = labels.to_vec();
    classes.sort_unstable();
    classes.dedup();
    classes
}

/// The parameters being fitted: W (d × K', column-major) and b (K').
#[derive(Debug)]
struct Parameters {
    /// The weights W.
    w: Vec<f64>,
    /// The biases b.
    b: Vec<f64>,
}

impl Parameters {
    /// sklearn's `_init_coef` for `d` features and `outputs` outputs: every weight, then every bias,
    /// drawn from U(−s, s) with s = √(6 / (d + outputs)).
    fn init(rng: &mut impl Rng, d: usize, outputs: usize) -> Self {
        let bound = (6.0 / (d + outputs) as f64).sqrt();
        let w: Vec<f64> = (0..d * outputs)
            .map(|_| uniform_f64(rng, -bound, bound))
            .collect();
        let b: Vec<f64> = (0..outputs)
            .map(|_| uniform_f64(rng, -bound, bound))
            .collect();
        Self { w, b }
    }

    /// The outcome of a fit to `classes` that ran one epoch per entry of `loss_curve`.
    fn fitted(self, classes: Vec<usize>, loss_curve: Vec<f64>) -> Fitted {
        Fitted {
            classes,
            weights: self.w,
            bias: self.b,
            epochs: loss_curve.len(),
            loss_curve,
        }
    }
}

fn adam(
    params: &mut [f64],
    grads: &[f64],
    m: &mut [f64],
    v: &mut [f64],
    lr: f64,
    c: &ClassifierConfig,
) {
    for (((p, &g), m), v) in params
        .iter_mut()
        .zip(grads)
        .zip(m.iter_mut())
        .zip(v.iter_mut())
    {
        *m = c.beta1 * *m + (1.0 - c.beta1) * g;
        *v = c.beta2 * *v + (1.0 - c.beta2) * g * g;
        *p -= lr * *m / (v.sqrt() + c.epsilon);
    }
}

impl Fitted {
    /// z_o = b_o + W_oᵀ x, the logit of output `o`.
    fn logit(&self, o: usize, x: &[f64]) -> f64 {
        let d = x.len();
        self.bias[o]
            + self.weights[o * d..(o + 1) * d]
                .iter()
                .zip(x)
                .map(|(w, x)| w * x)
                .sum::<f64>()
    }

    /// The predicted label of one sample.
    pub fn predict(&self, x: &[f64]) -> usize {
        let outputs = self.bias.len();
        if self.classes.len() == 1 {
            return self.classes[0];
        }
        if outputs == 1 {
            // σ(z) > 0.5 ⇔ z > 0
            return self.classes[usize::from(self.logit(0, x) > 0.0)];
        }
        let mut best = 0;
        let mut best_z = f64::NEG_INFINITY;
        for o in 0..outputs {
            let z = self.logit(o, x);
            if z > best_z {
                best = o;
                best_z = z;
            }
        }
        self.classes[best]
    }

    /// sklearn's `predict_proba` of one sample, by label: `out[label]` = P(label | x), 0 for the labels
    /// absent from the training set (`out` is as long as the label range, e.g. the landmarks). One
    /// class: probability 1; two: σ(z) for the second and 1 − σ(z) for the first; more: softmax(z).
    pub fn probabilities(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        match self.classes.len() {
            1 => out[self.classes[0]] = 1.0,
            2 => {
                let p = 1.0 / (1.0 + (-self.logit(0, x)).exp());
                out[self.classes[0]] = 1.0 - p;
                out[self.classes[1]] = p;
            }
            _ => {
                let z: Vec<f64> = (0..self.bias.len()).map(|o| self.logit(o, x)).collect();
                let max = z.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let total: f64 = z.iter().map(|z| (z - max).exp()).sum();
                for (&class, z) in self.classes.iter().zip(&z) {
                    out[class] = (z - max).exp() / total;
                }
            }
        }
    }

    /// Fraction of `samples` predicted correctly.
    pub fn accuracy(&self, samples: &Samples<'_>) -> f64 {
        if samples.is_empty() {
            return f64::NAN;
        }
        let correct = (0..samples.len())
            .filter(|&s| self.predict(samples.row(s)) == samples.labels[s])
            .count();
        correct as f64 / samples.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rng::{Stream, stream};

    /// n samples of d standard-normal-ish features (sum of uniforms) with labels from `label`.
    fn data(
        n: usize,
        d: usize,
        seed: u64,
        label: impl Fn(&[f64]) -> usize,
    ) -> (Vec<f64>, Vec<usize>) {
        let mut rng = stream(seed, Stream::Readout, 999);
        let mut x = Vec::with_capacity(n * d);
        let mut y = Vec::with_capacity(n);
        for _ in 0..n {
            let row: Vec<f64> = (0..d)
                .map(|_| (0..3).map(|_| uniform_f64(&mut rng, -1.0, 1.0)).sum())
                .collect();
            y.push(label(&row));
            x.extend_from_slice(&row);
        }
        (x, y)
    }

    #[test]
    fn separable_three_class_data_is_classified_almost_perfectly() {
        // the argmax of three linear functions: exactly what a softmax regression represents
        let label = |r: &[f64]| {
            let z = [r[0] + 0.5 * r[3], r[1] - r[2], -r[0] - r[1]];
            (0..3).max_by(|&a, &b| z[a].total_cmp(&z[b])).unwrap()
        };
        // (sklearn's Adam takes steps of at most lr = 1e-3 from a U(±1) start: it needs a few thousand steps)
        let (x, y) = data(3000, 6, 1, label);
        let (xt, yt) = data(300, 6, 2, label);
        let mut rng = stream(1, Stream::Readout, 0);
        let fit = Classifier::new(ClassifierConfig::default()).fit(
            &Samples {
                x: &x,
                labels: &y,
                dim: 6,
            },
            &mut rng,
        );
        assert_eq!(fit.classes, [0, 1, 2]);
        assert_eq!(fit.bias.len(), 3);
        let test = fit.accuracy(&Samples {
            x: &xt,
            labels: &yt,
            dim: 6,
        });
        assert!(test > 0.93, "test accuracy {test}");
        assert!(
            fit.loss_curve.windows(2).take(10).all(|w| w[1] < w[0]),
            "the loss falls at first"
        );
    }

    #[test]
    fn noise_labels_give_chance_accuracy_on_held_out_data() {
        let mut rng = stream(3, Stream::Readout, 1);
        let (x, _) = data(1200, 8, 3, |_| 0);
        let y: Vec<usize> = (0..1200).map(|_| rng::below(&mut rng, 3)).collect();
        let (train, test) = (
            Samples {
                x: &x[..900 * 8],
                labels: &y[..900],
                dim: 8,
            },
            Samples {
                x: &x[900 * 8..],
                labels: &y[900..],
                dim: 8,
            },
        );
        let fit = Classifier::new(ClassifierConfig::default()).fit(&train, &mut rng);
        let acc = fit.accuracy(&test);
        assert!((acc - 1.0 / 3.0).abs() < 0.1, "test accuracy {acc}");
    }

    #[test]
    fn two_classes_use_one_logistic_output_and_predict_the_original_labels() {
        // labels 0 and 2 only (the classes present), separable by the sign of feature 1
        let label = |r: &[f64]| if r[1] > 0.0 { 2 } else { 0 };
        let (x, y) = data(3000, 4, 5, label);
        let mut rng = stream(5, Stream::Readout, 0);
        let fit = Classifier::new(ClassifierConfig::default()).fit(
            &Samples {
                x: &x,
                labels: &y,
                dim: 4,
            },
            &mut rng,
        );
        assert_eq!(fit.classes, [0, 2]);
        assert_eq!(
            (fit.weights.len(), fit.bias.len()),
            (4, 1),
            "one output unit"
        );
        let acc = fit.accuracy(&Samples {
            x: &x,
            labels: &y,
            dim: 4,
        });
        assert!(
            acc > 0.95,
            "accuracy {acc}, epochs {}, loss {:?}",
            fit.epochs,
            fit.loss_curve.last()
        );
        let one = Classifier::new(ClassifierConfig::default()).fit(
            &Samples {
                x: &x[..8],
                labels: &[1, 1],
                dim: 4,
            },
            &mut rng,
        );
        assert_eq!(
            (one.epochs, one.predict(&x[..4])),
            (0, 1),
            "one class: no training, always that class"
        );
    }

    #[test]
    fn probabilities_sum_to_one_over_the_labels_and_their_argmax_is_the_prediction() {
        let label = |r: &[f64]| (0..3).max_by(|&a, &b| r[a].total_cmp(&r[b])).unwrap();
        let (x, y) = data(600, 4, 8, label);
        let mut rng = stream(8, Stream::Readout, 0);
        let samples = Samples {
            x: &x,
            labels: &y,
            dim: 4,
        };
        let three = Classifier::new(ClassifierConfig::default()).fit(&samples, &mut rng);
        // labels 0 and 2 only: a logistic unit, and label 1 gets probability 0
        let y2: Vec<usize> = y.iter().map(|&l| if l == 1 { 2 } else { l }).collect();
        let two = Classifier::new(ClassifierConfig::default()).fit(
            &Samples {
                x: &x,
                labels: &y2,
                dim: 4,
            },
            &mut rng,
        );
        let mut p = [0.0; 4];
        for fit in [&three, &two] {
            for s in 0..50 {
                let row = &x[s * 4..(s + 1) * 4];
                fit.probabilities(row, &mut p);
                assert!((p.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{p:?}");
                assert_eq!(p[3], 0.0, "a label beyond the classes");
                let best = (0..4).max_by(|&a, &b| p[a].total_cmp(&p[b])).unwrap();
                assert_eq!(best, fit.predict(row));
            }
        }
        two.probabilities(&x[..4], &mut p);
        assert_eq!(p[1], 0.0, "a label absent from the training set");
        let one = Fitted {
            classes: vec![2],
            weights: vec![0.0; 4],
            bias: vec![0.0],
            epochs: 0,
            loss_curve: Vec::new(),
        };
        one.probabilities(&x[..4], &mut p);
        assert_eq!(p, [0.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn the_first_step_matches_a_hand_computed_sklearn_update() {
        // One sample, one epoch, two features, binary: Adam's first step moves every parameter by
        // −lr·sign(g) (m/√v = g/|g| at t = 1, lr_1 = lr·√(1−β₂)/(1−β₁)·… folded in).
        let x = [1.0, -2.0, 0.5, 0.5];
        let y = [0, 1];
        let config = ClassifierConfig {
            max_epochs: 1,
            batch_size: 2,
            ..ClassifierConfig::default()
        };
        let mut rng = stream(7, Stream::Readout, 0);
        let fit = Classifier::new(config).fit(
            &Samples {
                x: &x,
                labels: &y,
                dim: 2,
            },
            &mut rng,
        );
        let mut rng = stream(7, Stream::Readout, 0);
        let bound = (6.0f64 / 3.0).sqrt();
        let w0: Vec<f64> = (0..2)
            .map(|_| uniform_f64(&mut rng, -bound, bound))
            .collect();
        let b0 = uniform_f64(&mut rng, -bound, bound);
        let sig = |z: f64| 1.0 / (1.0 + (-z).exp());
        let p = [
            sig(w0[0] * 1.0 + w0[1] * -2.0 + b0),
            sig(w0[0] * 0.5 + w0[1] * 0.5 + b0),
        ];
        let delta = [p[0] - 0.0, p[1] - 1.0];
        let gw = [
            (1.0 * delta[0] + 0.5 * delta[1] + 1e-4 * w0[0]) / 2.0,
            (-2.0 * delta[0] + 0.5 * delta[1] + 1e-4 * w0[1]) / 2.0,
        ];
        let gb = (delta[0] + delta[1]) / 2.0;
        let lr1 = 1e-3 * (1.0f64 - 0.999).sqrt() / (1.0 - 0.9);
        let step = |g: f64| lr1 * (0.1 * g) / ((0.001 * g * g).sqrt() + 1e-8);
        assert!((fit.weights[0] - (w0[0] - step(gw[0]))).abs() < 1e-12);
        assert!((fit.weights[1] - (w0[1] - step(gw[1]))).abs() < 1e-12);
        assert!((fit.bias[0] - (b0 - step(gb))).abs() < 1e-12);
        let w_sq = w0[0] * w0[0] + w0[1] * w0[1];
        let loss = -((1.0 - p[0]).ln() + p[1].ln()) / 2.0 + 0.5 * 1e-4 * w_sq / 2.0;
        assert!((fit.loss_curve[0] - loss).abs() < 1e-12);
    }

    #[test]
    fn training_stops_once_the_loss_has_not_improved_by_tol_for_more_than_two_epochs() {
        let mut rule = StoppingRule::new(1e-4, 2);
        // improving, then three epochs within tol of the best: stop on the third
        assert!(!rule.should_stop(1.0));
        assert!(!rule.should_stop(0.5));
        assert!(!rule.should_stop(0.49995)); // improves the best but by less than tol: count 1
        assert!(!rule.should_stop(0.4999)); // 0.4999 > 0.49995 − 1e-4: count 2
        assert!(rule.should_stop(0.49989)); // count 3 > 2
        let mut rule = StoppingRule::new(1e-4, 2);
        for loss in [1.0, 1.0, 1.0] {
            assert!(!rule.should_stop(loss));
        }
        // a real improvement resets the counter
        let mut rule = StoppingRule::new(1e-4, 2);
        for loss in [1.0, 1.0, 1.0, 0.5, 0.5, 0.5] {
            assert!(!rule.should_stop(loss));
        }
        assert!(rule.should_stop(0.5));
    }
}
