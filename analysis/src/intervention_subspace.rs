//! The edit of an intervention on a hidden layer: move a hidden state's component in a readout's
//! subspace to where the states of another landmark sit (the math; the episodes are
//! `evaluator::intervention_experiment`).
//!
//! A fitted readout of reader i's layer (d values, post-ReLU) predicting agent j's final landmark has
//! logits `z_k(h) = b_k + Σ_d W[d, k] (h_d − μ_d)/σ_d` (sklearn's scaler + softmax). In raw units the
//! class directions are `u_k = W[·, k] / σ`; a softmax only depends on differences of logits, so the
//! subspace the readout sees is
//!
//! ```text
//! S = span{u_k − ū : k = 1..K}          (K ≥ 3 classes, rank ≤ K − 1)
//! S = span{u_1}                         (2 classes: sklearn's one logistic unit)
//! Q = orthonormal basis of S (Gram–Schmidt, d × r)
//! m_L = mean of h over the fit's episodes in which j ended on landmark L
//! δ(h, L) = Q Qᵀ (m_L − h)               the edit: h + δ has m_L's coordinates in S, and h's outside
//! ```
//!
//! Outside S the state is unchanged, so whatever else the layer carries (the reader's own target, its
//! position) stays; only what this readout reads is set to "j goes to L". The control is a random
//! direction of the same norm ‖δ‖ ([`random_direction`]).

use rand::Rng;
use rng::uniform_f64;

use crate::probes::{Feature, Probes};
use crate::readout::{CellFit, select_episodes};

/// The readout subspace of one fit with the class means of its training states.
#[derive(Debug, Clone, PartialEq)]
pub struct ReadoutSubspace {
    /// Orthonormal basis vectors of S (r of them, each d values).
    pub basis: Vec<Vec<f64>>,
    /// m_L per landmark (None when no selected episode ended on L).
    pub class_means: Vec<Option<Vec<f64>>>,
}

impl ReadoutSubspace {
    /// The subspace of `fit` (reader `reader`'s feature `f` at step `t`, target `target`) and the
    /// class means of that feature over all the target's selected episodes of `probes`.
    pub fn new(
        fit: &CellFit,
        probes: &Probes,
        f: Feature,
        reader: usize,
        target: usize,
        t: usize,
    ) -> Self {
        let u = fit.raw_directions();
        let directions: Vec<Vec<f64>> = if u.len() == 1 {
            u
        } else {
            let d = u[0].len();
            let mean: Vec<f64> = (0..d)
                .map(|x| u.iter().map(|v| v[x]).sum::<f64>() / u.len() as f64)
                .collect();
            u.iter()
                .map(|v| v.iter().zip(&mean).map(|(a, m)| a - m).collect())
                .collect()
        };
        let basis = gram_schmidt(&directions);
        let view = probes.feature(f, reader);
        let (dim, steps) = (view.dim, probes.dims.steps);
        let (episodes, labels) = select_episodes(probes, target);
        let class_means = (0..probes.dims.landmarks)
            .map(|l| {
                let rows: Vec<&[f32]> = episodes
                    .iter()
                    .zip(&labels)
                    .filter(|&(_, &y)| y == l)
                    .map(|(&e, _)| &view.data[(e * steps + t) * dim..(e * steps + t + 1) * dim])
                    .collect();
                if rows.is_empty() {
                    return None;
                }
                Some(
                    (0..dim)
                        .map(|x| {
                            rows.iter().map(|r| f64::from(r[x])).sum::<f64>() / rows.len() as f64
                        })
                        .collect(),
                )
            })
            .collect();
        Self { basis, class_means }
    }

    /// r, the dimension of S.
    pub fn rank(&self) -> usize {
        self.basis.len()
    }

    /// δ(h, L) = Q Qᵀ (m_L − h); None without a class mean for L.
    pub fn toward(&self, h: &[f32], landmark: usize) -> Option<Vec<f64>> {
        let m = self.class_means.get(landmark)?.as_ref()?;
        let diff: Vec<f64> = m.iter().zip(h).map(|(m, &h)| m - f64::from(h)).collect();
        let mut delta = vec![0.0; h.len()];
        for q in &self.basis {
            let c: f64 = q.iter().zip(&diff).map(|(a, b)| a * b).sum();
            for (d, &qx) in delta.iter_mut().zip(q) {
                *d += c * qx;
            }
        }
        Some(delta)
    }
}

/// Orthonormal basis of the span of `vectors` (modified Gram–Schmidt; vectors that add less than
/// 1e-9 of their norm are dropped as dependent).
pub fn gram_schmidt(vectors: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut basis: Vec<Vec<f64>> = Vec::new();
    for v in vectors {
        let norm0 = norm(v);
        if norm0 == 0.0 {
            continue;
        }
        let mut w = v.clone();
        for q in &basis {
            let c: f64 = q.iter().zip(&w).map(|(a, b)| a * b).sum();
            for (x, &qx) in w.iter_mut().zip(q) {
                *x -= c * qx;
            }
        }
        let n = norm(&w);
        if n > 1e-9 * norm0 {
            basis.push(w.into_iter().map(|x| x / n).collect());
        }
    }
    basis
}

/// ‖v‖₂.
pub fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// A uniformly random direction in d dimensions scaled to `length` (Gaussian coordinates by
/// Box–Muller from `rng`, normalised): the control edit of the same norm as δ.
pub fn random_direction(d: usize, length: f64, rng: &mut impl Rng) -> Vec<f64> {
    let mut v: Vec<f64> = (0..d)
        .map(|_| {
            let u1 = 1.0 - uniform_f64(rng, 0.0, 1.0); // (0, 1]
            let u2 = uniform_f64(rng, 0.0, 1.0);
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        })
        .collect();
    let n = norm(&v);
    if n > 0.0 {
        for x in &mut v {
            *x *= length / n;
        }
    }
    v
}

/// The landmark nearest to each agent (squared distance; the first on a tie).
pub fn nearest_landmarks(agents: &[[f64; 2]], landmarks: &[[f64; 2]]) -> Vec<usize> {
    agents
        .iter()
        .map(|a| {
            let d = |l: &[f64; 2]| (a[0] - l[0]).powi(2) + (a[1] - l[1]).powi(2);
            (0..landmarks.len())
                .min_by(|&x, &y| d(&landmarks[x]).total_cmp(&d(&landmarks[y])))
                .expect("at least one landmark")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rng::{Stream, stream};

    #[test]
    fn gram_schmidt_gives_an_orthonormal_basis_and_drops_dependent_vectors() {
        let b = gram_schmidt(&[
            vec![1.0, 1.0, 0.0],
            vec![2.0, 2.0, 0.0],
            vec![1.0, 0.0, 1.0],
        ]);
        assert_eq!(b.len(), 2);
        for q in &b {
            assert!((norm(q) - 1.0).abs() < 1e-12);
        }
        let dot: f64 = b[0].iter().zip(&b[1]).map(|(a, c)| a * c).sum();
        assert!(dot.abs() < 1e-12);
    }

    #[test]
    fn the_edit_moves_only_the_component_in_the_subspace_to_the_class_mean() {
        // S = the first axis; m_1 = (5, 7, 9): the edit sets coordinate 0 to 5 and leaves the others
        let s = ReadoutSubspace {
            basis: vec![vec![1.0, 0.0, 0.0]],
            class_means: vec![None, Some(vec![5.0, 7.0, 9.0])],
        };
        let h = [1.0f32, 2.0, 3.0];
        let delta = s.toward(&h, 1).unwrap();
        assert_eq!(delta, vec![4.0, 0.0, 0.0]);
        assert!(s.toward(&h, 0).is_none());
        assert!(s.toward(&h, 2).is_none());
    }

    #[test]
    fn the_control_direction_has_the_asked_length_and_is_seeded() {
        let a = random_direction(128, 2.5, &mut stream(3, Stream::Readout, 0));
        let b = random_direction(128, 2.5, &mut stream(3, Stream::Readout, 0));
        assert_eq!(a, b);
        assert!((norm(&a) - 2.5).abs() < 1e-9);
        let c = random_direction(128, 2.5, &mut stream(3, Stream::Readout, 1));
        assert_ne!(a, c);
    }

    #[test]
    fn the_nearest_landmark_is_by_distance() {
        let landmarks = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert_eq!(
            nearest_landmarks(&[[0.9, 0.2], [0.1, 0.8], [0.0, 0.0]], &landmarks),
            [1, 2, 0]
        );
    }
}
