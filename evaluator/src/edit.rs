//! The edit of an intervention, shared by `intentions evaluate --intervene` ([`crate::intervene`]) and
//! `intentions view --intervene` ([`crate::view`]): the per-step h1 readouts with their subspaces, and
//! what one edit does to one h1 (docs/intervention.md; the math is `analysis::intervention`).
//!
//! ```text
//! readouts  per (reader i, target j ≠ i, step s): the readout of j's final landmark from i's h1
//!           (the fit of readout.npz's cell) and its subspace S with the class means m_L
//! edit      at a step s ≥ t₀, on slot i only: h1 ← h1 + α · Q Qᵀ (m_L − h1), Q, m_L of step s's readout
//! control   at the same steps: h1 ← h1 + α · ‖Q Qᵀ (m_L − h1)‖ · r, r a uniformly random unit direction
//! ```
//!
//! A step whose readout was not fitted or has no class mean for L is left unedited; the evaluation
//! measures only the episodes where every edited step has one ([`H1Readouts::usable`]).

use analysis::intervention::{ReadoutSubspace, norm, random_direction};
use analysis::probes::{Feature, Probes};
use analysis::readout::{CellFit, ReadoutConfig, fit_cells};
use common::rng::ProjectRng;

/// The fitted readout of one (reader, target, step) with its subspace.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReadout {
    /// The readout's fit (scaler, classifier, accuracies).
    pub fit: CellFit,
    /// Its subspace of h1 and the class means of its training states.
    pub subspace: ReadoutSubspace,
}

/// The h1 readouts of every (reader, target, step) that was asked for and could be fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct H1Readouts {
    agents: usize,
    steps: usize,
    cells: Vec<Option<StepReadout>>,
}

impl H1Readouts {
    /// Fits the h1 cells `(reader, target, step)` that `wanted` keeps on `probes` (never i = j), with
    /// the readout grid's fits (`fit_cells`: the same selected episodes, split and random stream as
    /// `readout.npz`'s cell), and their subspaces and class means on the same probes.
    pub fn fit(
        probes: &Probes,
        config: &ReadoutConfig,
        wanted: impl Fn(usize, usize, usize) -> bool,
    ) -> Self {
        let (n, steps) = (probes.dims.agents, probes.dims.steps);
        let mut cells: Vec<Option<StepReadout>> = (0..n * n * steps).map(|_| None).collect();
        fit_cells(
            probes,
            config,
            |c| c.feature == Feature::H1 && c.reader != c.target && wanted(c.reader, c.target, c.t),
            |c, fit| {
                let subspace =
                    ReadoutSubspace::new(&fit, probes, Feature::H1, c.reader, c.target, c.t);
                cells[(c.reader * n + c.target) * steps + c.t] =
                    Some(StepReadout { fit, subspace });
            },
        );
        Self {
            agents: n,
            steps,
            cells,
        }
    }

    /// The readout of `target`'s final landmark from `reader`'s h1 at step `s`, if fitted.
    pub fn get(&self, reader: usize, target: usize, s: usize) -> Option<&StepReadout> {
        if reader >= self.agents || target >= self.agents || s >= self.steps {
            return None;
        }
        self.cells[(reader * self.agents + target) * self.steps + s].as_ref()
    }

    /// The readout of step `s` can move `reader`'s h1 toward `landmark` (fitted, with a class mean).
    pub fn can_edit(&self, reader: usize, target: usize, s: usize, landmark: usize) -> bool {
        self.get(reader, target, s).is_some_and(|r| {
            r.subspace
                .class_means
                .get(landmark)
                .is_some_and(Option::is_some)
        })
    }

    /// Every step from `onset` to the end can be edited toward `landmark` (the evaluation measures
    /// only such episodes).
    pub fn usable(&self, reader: usize, target: usize, onset: usize, landmark: usize) -> bool {
        onset < self.steps
            && (onset..self.steps).all(|s| self.can_edit(reader, target, s, landmark))
    }
}

/// One intervention: from step `onset` on, `reader`'s h1 is told that `target` goes to `landmark`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edit {
    /// Reader i, whose h1 is edited (0-based slot).
    pub reader: usize,
    /// Target j, whose readout's subspace is moved.
    pub target: usize,
    /// First edited step t₀.
    pub onset: usize,
    /// L, the landmark whose class mean the subspace is moved to.
    pub landmark: usize,
    /// α, the edit's scale.
    pub scale: f64,
}

/// What one edit did to one h1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Applied {
    /// ‖h1‖ before the edit.
    pub h1_norm: f64,
    /// ‖α δ‖, the size of the change.
    pub norm: f64,
    /// The step's readout reads `landmark` from the edited h1.
    pub reads_as_intended: bool,
}

impl Edit {
    /// The edited step's readout when the edit is on at (`step`, `slot`): the reader's slot, a step
    /// from the onset on, and a readout with a class mean for the landmark.
    fn readout<'r>(
        &self,
        readouts: &'r H1Readouts,
        step: usize,
        slot: usize,
    ) -> Option<&'r StepReadout> {
        if slot != self.reader || step < self.onset {
            return None;
        }
        readouts
            .get(self.reader, self.target, step)
            .filter(|_| readouts.can_edit(self.reader, self.target, step, self.landmark))
    }

    /// h1 ← h1 + α Q Qᵀ (m_L − h1) at (`step`, `slot`) when the edit is on there; None (h1 untouched)
    /// otherwise.
    pub fn apply(
        &self,
        readouts: &H1Readouts,
        step: usize,
        slot: usize,
        h1: &mut [f32],
    ) -> Option<Applied> {
        let r = self.readout(readouts, step, slot)?;
        let delta = r.subspace.toward(h1, self.landmark)?;
        let h1_norm = norm(&h1.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
        for (x, d) in h1.iter_mut().zip(&delta) {
            *x += (self.scale * d) as f32;
        }
        Some(Applied {
            h1_norm,
            norm: self.scale * norm(&delta),
            reads_as_intended: r.fit.predict_row(h1) == self.landmark,
        })
    }

    /// The control: h1 ← h1 + α ‖δ‖ r with r a uniformly random unit direction from `rng`, at the
    /// steps where [`Self::apply`] would edit; the change's norm, or None (h1 untouched).
    pub fn apply_control(
        &self,
        readouts: &H1Readouts,
        step: usize,
        slot: usize,
        h1: &mut [f32],
        rng: &mut ProjectRng,
    ) -> Option<f64> {
        let r = self.readout(readouts, step, slot)?;
        let length = self.scale * norm(&r.subspace.toward(h1, self.landmark)?);
        let delta = random_direction(h1.len(), length, rng);
        for (x, d) in h1.iter_mut().zip(&delta) {
            *x += *d as f32;
        }
        Some(length)
    }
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
    use crate::probes::{ProbeConfig, record};
    use analysis::readout::fit_readout;
    use common::env::EnvConfig;
    use common::rng::{Stream, stream};
    use common::seating::SeatingRule;
    use common::testing::{actor_shape, glorot_actors};

    fn probes() -> Probes {
        let actors = glorot_actors(3, actor_shape(16), &mut stream(5, Stream::Init, 0));
        record(
            &actors,
            &ProbeConfig {
                env: EnvConfig::default(),
                episodes: 200,
                episode_len: 25,
                seed: 7,
                seating: SeatingRule::vanilla(3),
            },
        )
    }

    #[test]
    fn the_readouts_are_the_single_fits_and_the_edit_is_off_outside_its_slot_and_steps() {
        let probes = probes();
        let config = ReadoutConfig {
            seed: 7,
            ..ReadoutConfig::default()
        };
        let readouts = H1Readouts::fit(&probes, &config, |i, j, s| (i, j) == (0, 1) && s >= 20);
        assert!(readouts.get(0, 1, 19).is_none() && readouts.get(1, 0, 22).is_none());
        let fitted = readouts.get(0, 1, 22).expect("a fitted cell");
        let single = fit_readout(&probes, Feature::H1, 0, 1, 22, &config).unwrap();
        assert_eq!(fitted.fit, single);
        let landmark = (0..3)
            .find(|&l| readouts.can_edit(0, 1, 22, l))
            .expect("a class mean");
        let edit = Edit {
            reader: 0,
            target: 1,
            onset: 21,
            landmark,
            scale: 1.0,
        };
        let h = probes.feature(Feature::H1, 0).data[(22) * 16..23 * 16].to_vec();
        for (step, slot) in [(22, 1), (20, 0)] {
            let mut h1 = h.clone();
            assert!(edit.apply(&readouts, step, slot, &mut h1).is_none());
            assert_eq!(h1, h);
        }
        let mut h1 = h.clone();
        let applied = edit.apply(&readouts, 22, 0, &mut h1).expect("on");
        assert!(applied.reads_as_intended, "{applied:?}");
        let changed: Vec<f64> = h1.iter().zip(&h).map(|(a, b)| f64::from(a - b)).collect();
        assert!((norm(&changed) - applied.norm).abs() < 1e-4);
        let mut c = h.clone();
        let length = edit
            .apply_control(
                &readouts,
                22,
                0,
                &mut c,
                &mut stream(1, Stream::Intervention, 1),
            )
            .unwrap();
        assert!(
            (length - applied.norm).abs() < 1e-12,
            "an equal-norm control"
        );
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
