//! Finite-difference checks of every gradient of the MLP (weights, biases, inputs), alone and through a
//! Gumbel-softmax with its noise held fixed, in f64 so the check is tight; and of the intention
//! head (`nn::linear_head`, f32, so with a looser tolerance).

use nalgebra::DMatrix;
use nn::gumbel::{gumbel_noise, softmax, softmax_backward};
use nn::linear_head::{Labels, LinearHead, LinearHeadShape};
use nn::{Activations, Backward, BackwardScratch, InputGrad, Mlp, MlpShape};
use rng::{Stream, stream, uniform_f64};

const SHAPE: MlpShape = MlpShape {
    input: 7,
    hidden: 6,
    output: 5,
};
const BATCH: usize = 4;

fn random_matrix(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
    let mut rng = stream(seed, Stream::Init, 99);
    DMatrix::from_fn(rows, cols, |_, _| uniform_f64(&mut rng, -1.0, 1.0))
}

/// A loss whose gradient w.r.t. the network output is `c` (plain) or goes through softmax(y + g),
/// plus Σ h₁ ⊙ `h1_c` when given (a second loss read from h₁, as the intention head's).
struct Problem {
    x: DMatrix<f64>,
    c: DMatrix<f64>,
    noise: Option<DMatrix<f64>>,
    h1_c: Option<DMatrix<f64>>,
}

impl Problem {
    fn loss(&self, net: &Mlp<f64>, x: &DMatrix<f64>) -> f64 {
        let mut act = Activations::new(SHAPE, BATCH);
        net.forward(x, &mut act);
        let h1_loss = self
            .h1_c
            .as_ref()
            .map_or(0.0, |c| act.h1.component_mul(c).sum());
        h1_loss
            + match &self.noise {
                None => act.out.component_mul(&self.c).sum(),
                Some(g) => {
                    let mut a = DMatrix::zeros(SHAPE.output, BATCH);
                    softmax(&(&act.out + g), &mut a);
                    // the actor loss's regulariser 1e-3·mean(ℓ²) rides along
                    a.component_mul(&self.c).sum() + 1e-3 * act.out.map(|l| l * l).mean()
                }
            }
    }

    /// Analytic gradients: (parameters, inputs).
    fn gradients(&self, net: &Mlp<f64>) -> (Vec<f64>, DMatrix<f64>) {
        let mut act = Activations::new(SHAPE, BATCH);
        net.forward(&self.x, &mut act);
        let d_out = match &self.noise {
            None => self.c.clone(),
            Some(g) => {
                let mut a = DMatrix::zeros(SHAPE.output, BATCH);
                softmax(&(&act.out + g), &mut a);
                let mut d_logits = DMatrix::zeros(SHAPE.output, BATCH);
                softmax_backward(&a, &self.c, &mut d_logits);
                d_logits + act.out.map(|l| 2e-3 * l / (SHAPE.output * BATCH) as f64)
            }
        };
        let mut grads = vec![0.0; SHAPE.n_params()];
        let mut dx = DMatrix::zeros(SHAPE.input, BATCH);
        let mut scratch = BackwardScratch::new(SHAPE, BATCH);
        net.backward(
            Backward {
                x: &self.x,
                act: &act,
                d_out: &d_out,
                grads: Some(&mut grads),
                h1_grad: self.h1_c.as_ref(),
                input_grad: Some(InputGrad {
                    rows: 0..SHAPE.input,
                    out: &mut dx,
                }),
            },
            &mut scratch,
        );
        (grads, dx)
    }
}

fn check(problem: &Problem) {
    let mut rng = stream(5, Stream::Init, 0);
    let mut net = Mlp::<f64>::glorot(SHAPE, &mut rng);
    // non-zero biases, so that their gradients are exercised away from the initial point
    for layer in SHAPE.layers() {
        for b in &mut net.params_mut()[layer.bias] {
            *b = uniform_f64(&mut rng, -0.3, 0.3);
        }
    }
    let (grads, dx) = problem.gradients(&net);
    let h = 1e-6;
    for p in 0..SHAPE.n_params() {
        let mut plus = net.clone();
        plus.params_mut()[p] += h;
        let mut minus = net.clone();
        minus.params_mut()[p] -= h;
        let fd = (problem.loss(&plus, &problem.x) - problem.loss(&minus, &problem.x)) / (2.0 * h);
        assert!(
            (fd - grads[p]).abs() < 1e-6 * (1.0 + fd.abs()),
            "parameter {p}: fd {fd}, analytic {}",
            grads[p]
        );
    }
    for i in 0..SHAPE.input * BATCH {
        let mut plus = problem.x.clone();
        plus[i] += h;
        let mut minus = problem.x.clone();
        minus[i] -= h;
        let fd = (problem.loss(&net, &plus) - problem.loss(&net, &minus)) / (2.0 * h);
        assert!(
            (fd - dx[i]).abs() < 1e-6 * (1.0 + fd.abs()),
            "input {i}: fd {fd}, analytic {}",
            dx[i]
        );
    }
}

#[test]
fn mlp_weight_bias_and_input_gradients_match_finite_differences() {
    check(&Problem {
        x: random_matrix(SHAPE.input, BATCH, 1),
        c: random_matrix(SHAPE.output, BATCH, 2),
        noise: None,
        h1_c: None,
    });
}

#[test]
fn gradients_through_gumbel_softmax_with_fixed_noise_match_finite_differences() {
    let mut rng = stream(9, Stream::UpdateNoise, 0);
    let noise = DMatrix::from_fn(SHAPE.output, BATCH, |_, _| gumbel_noise::<f64>(&mut rng));
    check(&Problem {
        x: random_matrix(SHAPE.input, BATCH, 3),
        c: random_matrix(SHAPE.output, BATCH, 4),
        noise: Some(noise),
        h1_c: None,
    });
}

#[test]
fn a_partial_input_gradient_equals_the_same_rows_of_the_full_one() {
    let mut rng = stream(6, Stream::Init, 0);
    let net = Mlp::<f64>::glorot(SHAPE, &mut rng);
    let x = random_matrix(SHAPE.input, BATCH, 7);
    let mut act = Activations::new(SHAPE, BATCH);
    net.forward(&x, &mut act);
    let d_out = random_matrix(SHAPE.output, BATCH, 8);
    let mut scratch = BackwardScratch::new(SHAPE, BATCH);
    let mut full = DMatrix::zeros(SHAPE.input, BATCH);
    net.backward(
        Backward {
            x: &x,
            act: &act,
            d_out: &d_out,
            grads: None,
            h1_grad: None,
            input_grad: Some(InputGrad {
                rows: 0..SHAPE.input,
                out: &mut full,
            }),
        },
        &mut scratch,
    );
    let mut part = DMatrix::zeros(3, BATCH);
    net.backward(
        Backward {
            x: &x,
            act: &act,
            d_out: &d_out,
            grads: None,
            h1_grad: None,
            input_grad: Some(InputGrad {
                rows: 2..5,
                out: &mut part,
            }),
        },
        &mut scratch,
    );
    assert_eq!(part, full.rows(2, 3).into_owned());
}

#[test]
fn f32_batched_forward_equals_per_sample_forward() {
    let shape = MlpShape {
        input: 18,
        hidden: 128,
        output: 5,
    };
    let mut rng = stream(1, Stream::Init, 0);
    let net = Mlp::<f32>::glorot(shape, &mut rng);
    let x = random_matrix(18, 64, 11).map(|v| v as f32);
    let mut batched = Activations::new(shape, 64);
    net.forward(&x, &mut batched);
    let mut single = Activations::new(shape, 1);
    for b in 0..64 {
        net.forward(&x.columns(b, 1).into_owned(), &mut single);
        for k in 0..5 {
            let (s, m) = (single.out[k], batched.out[(k, b)]);
            assert!(
                (s - m).abs() <= 1e-5 * (1.0 + m.abs()),
                "sample {b} logit {k}: {s} vs {m}"
            );
        }
    }
}

#[test]
fn a_second_loss_on_h1_enters_every_gradient_below_it() {
    check(&Problem {
        x: random_matrix(SHAPE.input, BATCH, 7),
        c: random_matrix(SHAPE.output, BATCH, 8),
        noise: None,
        h1_c: Some(random_matrix(SHAPE.hidden, BATCH, 9)),
    });
}

/// The intention head's loss, scale · Σ −log softmax(ℓ_g)[y], evaluated in f64 from f32 parameters.
fn head_loss(head: &LinearHead, h: &DMatrix<f32>, labels: &[i32], scale: f64) -> f64 {
    let shape = head.shape();
    let mut logits = vec![0.0f32; shape.outputs()];
    let mut loss = 0.0;
    for b in 0..h.ncols() {
        head.column_logits(h.column(b).as_slice(), &mut logits);
        for g in 0..shape.groups {
            let y = labels[b * shape.groups + g];
            if y < 0 {
                continue;
            }
            let l = &logits[g * shape.classes..(g + 1) * shape.classes];
            let log_sum = l.iter().map(|&v| f64::from(v).exp()).sum::<f64>().ln();
            loss += log_sum - f64::from(l[y as usize]);
        }
    }
    scale * loss
}

#[test]
fn the_linear_heads_parameter_and_hidden_gradients_match_finite_differences() {
    let shape = LinearHeadShape {
        input: 6,
        groups: 2,
        classes: 3,
    };
    let batch = 5;
    let mut head = LinearHead::zeros(shape);
    let mut rng = stream(12, Stream::Init, 0);
    for p in head.params_mut() {
        *p = uniform_f64(&mut rng, -1.0, 1.0) as f32;
    }
    let h = random_matrix(shape.input, batch, 13).map(|v| v.abs() as f32);
    // one unlabelled pair, which must take no part
    let labels: Vec<i32> = (0..shape.groups * batch)
        .map(|i| if i == 3 { -1 } else { (i % 3) as i32 })
        .collect();
    let scale = 0.25f32;
    let mut d = DMatrix::zeros(shape.outputs(), batch);
    head.logits(&h, &mut d);
    let loss = head.loss_gradient(&mut d, Labels { classes: &labels }, scale);
    assert_eq!(loss.labelled, shape.groups * batch - 1);
    let close = |a: f64, b: f64| (a - b).abs() < 2e-3 * (1.0 + a.abs());
    assert!(close(head_loss(&head, &h, &labels, 1.0), loss.sum));
    let mut grads = vec![0.0; shape.n_params()];
    let mut d_h = DMatrix::zeros(shape.input, batch);
    head.backward(&h, &d, &mut grads, &mut d_h);
    let step = 1e-2f32;
    for p in 0..shape.n_params() {
        let (mut plus, mut minus) = (head.clone(), head.clone());
        plus.params_mut()[p] += step;
        minus.params_mut()[p] -= step;
        let fd = (head_loss(&plus, &h, &labels, scale.into())
            - head_loss(&minus, &h, &labels, scale.into()))
            / (2.0 * f64::from(step));
        assert!(
            close(fd, f64::from(grads[p])),
            "parameter {p}: fd {fd}, analytic {}",
            grads[p]
        );
    }
    for i in 0..shape.input * batch {
        let (mut plus, mut minus) = (h.clone(), h.clone());
        plus[i] += step;
        minus[i] -= step;
        let fd = (head_loss(&head, &plus, &labels, scale.into())
            - head_loss(&head, &minus, &labels, scale.into()))
            / (2.0 * f64::from(step));
        assert!(
            close(fd, f64::from(d_h[i])),
            "h {i}: fd {fd}, analytic {}",
            d_h[i]
        );
    }
    let mut p = vec![0.0; shape.outputs()];
    head.probabilities(h.column(0).as_slice(), &mut p);
    for g in p.chunks(shape.classes) {
        assert!((g.iter().sum::<f32>() - 1.0).abs() < 1e-6, "{g:?}");
    }
}
